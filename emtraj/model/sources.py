"""Where a robot's files are: a robot folder, a URDF path, ``example-robot-data:NAME`` or the
name of a robot folder shipped with emtraj.

A robot source is one of

- a robot folder holding ``robot.urdf`` and ``motors.toml`` (or only ``motors.toml`` whose
  ``[robot] urdf = "..."`` names the URDF, e.g. ``"example-robot-data:ur5"``);
- a path to a ``.urdf`` file, with the motor table given by ``motors=`` or none at all;
- ``example-robot-data:NAME``, a URDF shipped by the example-robot-data package
  (``ur5`` finds ``ur5.urdf`` or ``ur5_robot.urdf`` among the package's files);
- the name of a robot folder shipped with emtraj (``scara_irccyn``, ``ur5``, ``panda``).
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import xml.etree.ElementTree as ET
from pathlib import Path

from ..errors import RobotDescriptionError
from .motors import MotorTable, motor_table_from_dict, read_toml, robot_urdf

ERD_PREFIX = "example-robot-data:"


def example_robot_data_urdfs() -> dict[str, Path]:
    """The URDFs example-robot-data ships, by file stem, found through the installed files."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        raise RobotDescriptionError(
            "example-robot-data is not installed; `pip install example-robot-data`"
        ) from None
    found = {}
    for file in dist.files or ():
        if str(file).endswith(".urdf") and "/robots/" in str(file):
            found[Path(str(file)).stem] = Path(str(dist.locate_file(file)))
    return found


def resolve_source(source: str) -> tuple[Path, MotorTable | None]:
    """The URDF path and the motor table (if the source has one) of a robot source."""
    if source.startswith(ERD_PREFIX):
        return _resolve_erd(source[len(ERD_PREFIX):]), None
    path = Path(source)
    if path.is_dir():
        urdf = path / "robot.urdf"
        motors_file = path / "motors.toml"
        if not motors_file.is_file():
            if urdf.is_file():
                return urdf.resolve(), None
            raise RobotDescriptionError(
                f"{path}: a robot folder needs robot.urdf and motors.toml; neither is there"
            )
        data = read_toml(motors_file)
        table = motor_table_from_dict(data, source=str(motors_file))
        named = robot_urdf(data, str(motors_file))
        if urdf.is_file() and named is not None and (
            named.startswith(ERD_PREFIX) or (path / named).resolve() != urdf.resolve()
        ):
            raise RobotDescriptionError(
                f"{path}: two URDFs for one robot: {urdf} and [robot] urdf = \"{named}\" in "
                f"{motors_file}; remove one of them"
            )
        if urdf.is_file():
            return urdf.resolve(), table
        if named is not None:
            if named.startswith(ERD_PREFIX):
                return _resolve_erd(named[len(ERD_PREFIX):]), table
            named_path = (path / named).resolve()
            if not named_path.is_file():
                raise RobotDescriptionError(
                    f"{motors_file}: [robot] urdf = \"{named}\": no such file ({named_path}); "
                    f"expected a URDF path relative to {path}, or {ERD_PREFIX}NAME"
                )
            return named_path, table
        raise RobotDescriptionError(
            f"{path}: no robot.urdf, and {motors_file} has no [robot] urdf = \"...\" naming one"
        )
    if not path.exists() and shipped_robot(source) is not None:
        return resolve_source(str(shipped_robot(source)))
    if not path.exists():
        raise RobotDescriptionError(
            f"{source}: no such file or folder; give a robot folder, a .urdf file or "
            f"{ERD_PREFIX}NAME"
        )
    return path.resolve(), None


def shipped_robot(name: str) -> Path | None:
    """The folder of a robot shipped with emtraj (``robots/NAME``), or None."""
    if not name.isidentifier():
        return None
    folder = _shipped_robots() / name
    return folder if (folder / "motors.toml").is_file() else None


def _shipped_robots() -> Path:
    """Where the shipped robot folders are: the installed ``emtraj.robots`` package, or the
    ``robots/`` folder beside the ``emtraj/`` sources in a checkout.
    """
    spec = importlib.util.find_spec("emtraj.robots")
    if spec is None or not spec.submodule_search_locations:
        return Path(__file__).resolve().parent.parent.parent / "robots"
    return Path(next(iter(spec.submodule_search_locations)))


def _resolve_erd(name: str) -> Path:
    """``NAME.urdf`` or ``NAME_robot.urdf``, the first that describes a robot (ur3.urdf is an
    empty ``<robot>``; ur3_robot.urdf is the arm); the message lists the names that do.
    """
    urdfs = example_robot_data_urdfs()
    for stem in (name, f"{name}_robot"):
        if stem in urdfs and _has_links(urdfs[stem]):
            return urdfs[stem]
    empty = [f"{s}.urdf" for s in (name, f"{name}_robot") if s in urdfs]
    why = f"{' and '.join(empty)} has no <link>" if empty else "example-robot-data has no such URDF"
    raise RobotDescriptionError(
        f"{ERD_PREFIX}{name}: {why}; the URDFs that describe a robot are "
        + ", ".join(sorted(s for s, path in urdfs.items() if _has_links(path)))
    )


def _has_links(path: Path) -> bool:
    """Whether the file is well-formed XML with at least one ``<link>``."""
    try:
        return next(ET.parse(path).getroot().iter("link"), None) is not None
    except (OSError, ET.ParseError):
        return False
