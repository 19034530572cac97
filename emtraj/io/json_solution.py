"""A plan as JSON, and reading it back.

The JSON holds the plan as the paper stores it (sec. V): spline kind, knot fractions, waypoints and
transfer time, with everything needed to trust and re-evaluate it later: the robot it was made for
(source and SHA-256 fingerprint of URDF and motor table), the limits used, the solver statistics,
the dense audit and the metadata. :func:`load_solution` rebuilds a :class:`~emtraj.Solution` that
evaluates to exactly the same numbers, bit for bit. The file is written atomically
(:mod:`emtraj.support.files`); failures raise :class:`~emtraj.errors.SolutionFileError` naming the
file.

The keys of the plan's facts are those of :mod:`emtraj.io.keys`, shared with the
``--summary-json`` of ``emtraj plan`` and ``emtraj audit``; files of format 3 and older spell
some of them otherwise (:data:`emtraj.io.keys.LEGACY`) and are read too. Every number is read
strictly (:func:`emtraj.support.parsing.check_number`): a boolean, an integer too large for a
float (400 digits), a JSON ``NaN`` or ``Infinity`` is refused naming the file and the key; the
non-finite values emtraj writes are the strings ``"inf"``, ``"-inf"`` and ``"nan"``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from ..audit.binding import BindingSpan
from ..audit.dense import FEASIBILITY_TOLERANCE, Audit, FrictionFlip, LimitCheck, audit_trajectory
from ..constraints import DEFAULT_CONSTRAINTS
from ..errors import EmtrajError, SolutionFileError
from ..model.friction import FrictionModel
from ..model.motors import MotorParameters
from ..model.robot import Robot, load_robot
from ..model.sources import ERD_PREFIX
from ..planning.solution import Solution, SolverStats
from ..splines.bspline import MIN_CONTINUITY, BSplineFamily
from ..splines.grids import audit_grid
from ..splines.polynomial import Spline, make_spline
from ..support.files import atomic_write
from ..support.inputs import load_json
from ..support.parsing import check_integer, check_number
from ..version import __version__
from . import keys
from .solution_checks import (
    FRICTION_SMOOTHING_RANGE,
    MAX_AUDIT_POINTS,
    check_certificate,
    check_solution_numbers,
)

#: The ``format`` entry of a solution file.
FORMAT_NAME = "emtraj-solution"
#: The version of the solution file layout written by :func:`write_json`; files of this version
#: or older are read. 3: the B-spline family of the adaptive planner (``trajectory.family``)
#: and every audit check's tolerance; 4: the keys of :mod:`emtraj.io.keys` (SI-unit suffixes,
#: those of ``--summary-json``), and an audit whose peaks between samples are refined
#: (:mod:`emtraj.audit.peaks`).
FORMAT_VERSION = 4

#: The first format whose stored audit refines the peaks between its samples: an older file's
#: audit is checked against a re-audit of the samples alone, then replaced by the refined one.
REFINED_AUDIT_FORMAT = 4

#: The largest magnitude of an integer in a solution file (a count, a degree, a version).
MAX_FILE_INTEGER = 10**15


def _number(x: Any) -> float | str:
    """A float for JSON: itself when finite (Python writes it exactly), else "inf"/"-inf"/"nan"."""
    x = float(x)
    return x if math.isfinite(x) else repr(x)


def _numbers(array: Any) -> list:
    """An array as nested lists of :func:`_number` (through ``tolist``: exact Python floats)."""
    values = np.asarray(array, dtype=float).tolist()

    def convert(v):
        return [convert(u) for u in v] if isinstance(v, list) else _number(v)

    return convert(values)


def _jsonable(value: Any, where: str) -> Any:
    """Metadata made JSON-safe: NumPy scalars and arrays become Python numbers and lists,
    tuples become lists, non-finite floats "inf"/"-inf"/"nan".
    """
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)) and not isinstance(value, np.bool_):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (float, np.floating)):
        return _number(value)
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist(), where)
    if isinstance(value, dict):
        return {str(k): _jsonable(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v, f"{where}[{i}]") for i, v in enumerate(value)]
    raise TypeError(f"'{where}' holds a {type(value).__name__}, which cannot be written to JSON")


def _per_joint(values: Any, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(values, dtype=float), (n,))


def solution_to_dict(solution: Solution) -> dict[str, Any]:
    """The JSON document of a solution (see :func:`write_json`)."""
    robot = solution.robot
    n = robot.dof
    motors = solution.motors
    table = robot.motors
    return {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "written_by": f"emtraj {__version__}",
        "robot": {
            "name": robot.name,
            "source": robot.source,
            "urdf_path": str(robot.urdf_path),
            "motor_table": table.source if table is not None else None,
            "fingerprint": robot.fingerprint(),
            "joint_names": list(robot.joint_names),
            "joint_kinds": list(robot.joint_kinds),
            "friction_smoothing": _number(robot.friction_smoothing),
            "friction": {
                "model": robot.friction.kind,
                "smoothing": _number(robot.friction.smoothing),
                "rest_band": _number(robot.friction.rest_band),
                "flip": robot.friction.flip,
            },
        },
        "limits": {
            "lower": _numbers(robot.lower),
            "upper": _numbers(robot.upper),
            "coulomb_friction": _numbers(robot.coulomb_friction),
            "viscous_friction": _numbers(robot.viscous_friction),
            "armature": _numbers(_armature(robot)),
        },
        "motors": {
            f.name: _numbers(_per_joint(getattr(motors, f.name), n))
            for f in dataclasses.fields(motors)
        },
        "trajectory": {
            keys.SPLINE: solution.spline_kind,
            keys.SEGMENTS: solution.segments,
            "knot_fractions": _numbers(solution.knot_fractions),
            "waypoints": _numbers(solution.waypoints),
            keys.DURATION: _number(solution.duration),
            keys.COST: _number(solution.cost),
            keys.ENERGY: _number(solution.energy),
            keys.MU: _number(solution.mu),
            "family": _family_to_dict(solution),
        },
        "stats": {
            keys.STATS_KEYS.get(f.name, f.name):
                _jsonable(getattr(solution.stats, f.name), f"stats.{f.name}")
            for f in dataclasses.fields(solution.stats)
        },
        "audit": {
            keys.FEASIBLE: bool(solution.audit.feasible),
            "n_points": int(solution.audit.n_points),
            keys.COST: _number(solution.audit.cost),
            keys.ENERGY: _number(solution.audit.energy),
            "checks": [_record(c, keys.CHECK_KEYS) for c in solution.audit.checks],
            "friction_flips": [_record(f, keys.FLIP_KEYS) for f in solution.audit.flips],
        },
        "binding": [_record(b, keys.BINDING_KEYS) for b in solution.binding],
        "metadata": _jsonable(dict(solution.metadata), "metadata"),
    }


def _record(item: Any, names: Mapping[str, str]) -> dict[str, Any]:
    """A dataclass's fields under their keys (:mod:`emtraj.io.keys`): strings and booleans as
    they are, numbers by :func:`_number`.
    """
    record: dict[str, Any] = {}
    for field, key in names.items():
        value = getattr(item, field)
        if isinstance(value, (bool, np.bool_)):
            record[key] = bool(value)
        else:
            record[key] = value if isinstance(value, str) else _number(value)
    return record


def _family_to_dict(solution: Solution) -> dict[str, Any] | None:
    """The B-spline family of an adaptive plan (None for the paper's families, which the kind
    and knot fractions determine): degree, continuity at every interior breakpoint, the full
    knot vector and the B-spline control points (n_control, n_joints) [rad or m], so that any
    B-spline evaluator (e.g. scipy.interpolate.BSpline) can read the plan without emtraj.
    """
    family = solution.spline
    if not isinstance(family, BSplineFamily):
        return None
    return {
        "degree": family.degree,
        "continuity": [int(r) for r in family.continuity],
        "knot_vector": _numbers(family.knot_vector),
        "control_points": _numbers(family.bspline_control_points(solution.waypoints)),
    }


def _armature(robot: Robot) -> np.ndarray:
    """J_m·N² [kg·m²] per planned joint, as Pinocchio's model holds it."""
    model = robot.model
    return np.array(
        [model.armature[model.joints[model.getJointId(name)].idx_v] for name in robot.joint_names]
    )


def write_json(solution: Solution, path: str | os.PathLike) -> Path:
    """Write the plan as JSON (format version :data:`FORMAT_VERSION`); returns the path written.

    The file holds ``format``, ``format_version``, ``written_by``; ``robot`` (name, ``source``,
    URDF path, motor table, SHA-256 ``fingerprint``, joint names and kinds, the friction model
    (``friction``: model, smoothing ε, rest band δ, flip; and ``friction_smoothing`` ε));
    ``limits`` (joint ``lower``/``upper`` [rad or m], the friction and reflected inertia the
    dynamics used); ``motors`` (every :class:`~emtraj.model.motors.MotorParameters` field, per
    joint);
    ``trajectory`` (``spline`` kind, ``segments``, knot fractions, waypoints, ``duration_s`` T_f
    [s], ``cost`` J [s], ``energy`` [s], ``mu``); ``stats`` (``solve_s``, ``build_s`` [s], ...);
    ``audit`` (every limit check, the friction flips); ``binding`` (the limits that set the plan:
    constraint, joint, ``t_start_s``/``t_end_s`` [s], ``multiplier`` and ``total``; an optional
    key, absent in older files); ``metadata``. The keys are those of :mod:`emtraj.io.keys`.
    Floats are written exactly; infinite limits as the strings ``"inf"`` and ``"-inf"``.
    """
    return atomic_write(path, json_writer(solution, path))


def json_writer(solution: Solution, path: str | os.PathLike) -> Callable[[IO[str]], None]:
    """What :func:`write_json` writes, as a function of a text file: the document is made now,
    the text when the function is called (for :mod:`emtraj.support.outputs`); ``path`` is for
    messages.
    """
    try:
        document = solution_to_dict(solution)
    except TypeError as exc:
        raise SolutionFileError(f"{Path(path)}: cannot write the solution: {exc}") from None
    except OSError as exc:  # the robot's URDF or motor table, read for the fingerprint
        raise SolutionFileError(
            f"{Path(path)}: cannot fingerprint the robot's files ({exc.filename}: "
            f"{exc.strerror or exc})"
        ) from None
    return lambda file: _dump_json(file, document)


def _dump_json(file: IO[str], document: dict[str, Any]) -> None:
    json.dump(document, file, indent=1, allow_nan=False, ensure_ascii=False)
    file.write("\n")


# -- JSON: reading --------------------------------------------------------------------------------


class _Reader:
    """Typed access to the keys of a solution document; errors name the file and the key.

    A key of :data:`emtraj.io.keys.LEGACY` is also found under its old spelling (files of format
    3 and older); every number is read strictly.
    """

    def __init__(self, path: Path):
        self.path = path

    def fail(self, message: str) -> SolutionFileError:
        return SolutionFileError(f"{self.path}: {message}")

    @staticmethod
    def spelling(node: dict, part: str) -> str:
        """``part`` as ``node`` spells it: the key itself, else its old spelling if present."""
        if part not in node:
            old = keys.LEGACY.get(part)
            if old is not None and old in node:
                return old
        return part

    def has(self, node: Any, part: str) -> bool:
        """Whether the object ``node`` holds ``part`` (in either spelling)."""
        return isinstance(node, dict) and self.spelling(node, part) in node

    def get(self, node: Any, key: str) -> Any:
        """``node[key]`` for a dotted ``key`` such as ``"trajectory.waypoints"``."""
        for i, part in enumerate(parts := key.split(".")):
            if not isinstance(node, dict):
                where = ".".join(parts[:i]) or "the document"
                raise self.fail(f"key '{where}' must be an object, got {type(node).__name__}")
            part = self.spelling(node, part)
            if part not in node:
                raise self.fail(f"missing key '{key}'")
            node = node[part]
        return node

    def string(self, node: Any, key: str) -> str:
        value = self.get(node, key)
        if not isinstance(value, str):
            raise self.fail(f"key '{key}' must be a string, got {_shown(value)}")
        return value

    def integer(self, node: Any, key: str, low: int = -MAX_FILE_INTEGER,
                high: int = MAX_FILE_INTEGER) -> int:
        return check_integer(self.get(node, key), f"key '{key}'", self.fail, low=low, high=high)

    def boolean(self, node: Any, key: str) -> bool:
        value = self.get(node, key)
        if not isinstance(value, bool):
            raise self.fail(f"key '{key}' must be true or false, got {_shown(value)}")
        return value

    def number(self, node: Any, key: str) -> float:
        return self.value(self.get(node, key), key)

    def value(self, value: Any, key: str) -> float:
        """A number as written: finite, or one of the strings "inf", "-inf", "nan"."""
        if isinstance(value, str) and value in ("inf", "-inf", "nan"):
            return float(value)
        return check_number(value, f"key '{key}'", self.fail,
                            expected='a number (or the strings "inf", "-inf", "nan")')

    def array(self, node: Any, key: str, shape: tuple[int | None, ...]) -> np.ndarray:
        """A float array of the given shape (None: any length on that axis)."""
        value = self.get(node, key)

        def convert(v: Any, where: str, depth: int) -> Any:
            if depth < len(shape):
                if not isinstance(v, list):
                    raise self.fail(f"key '{key}' must be a {len(shape)}-d array of numbers")
                return [convert(u, f"{where}[{i}]", depth + 1) for i, u in enumerate(v)]
            return self.value(v, where)

        values = convert(value, key, 0)
        array = np.array(values, dtype=float)
        if array.ndim != len(shape) or any(
            want is not None and got != want for got, want in zip(array.shape, shape, strict=True)
        ):
            expected = " x ".join("any" if s is None else str(s) for s in shape)
            raise self.fail(f"key '{key}' must have shape ({expected}), got {array.shape}")
        return array

    def names(self, node: Any, key: str) -> tuple[str, ...]:
        value = self.get(node, key)
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise self.fail(f"key '{key}' must be a list of strings")
        return tuple(value)

    def free_numbers(self, node: Any, key: str) -> None:
        """Every number under ``node`` (free-form metadata) one a float can hold: no integer
        beyond :data:`~emtraj.support.parsing.LARGEST`, no JSON ``NaN`` or ``Infinity``.
        """
        if isinstance(node, dict):
            for name, item in node.items():
                self.free_numbers(item, f"{key}.{name}")
        elif isinstance(node, list):
            for i, item in enumerate(node):
                self.free_numbers(item, f"{key}[{i}]")
        elif isinstance(node, (int, float)) and not isinstance(node, bool):
            check_number(node, f"key '{key}'", self.fail)


def _shown(value: Any) -> str:
    """A value for a message: its repr, or its type and size when that would be long."""
    text = repr(value)
    if len(text) <= 60:
        return text
    if isinstance(value, int):
        return f"an integer of {len(str(abs(value)))} digits"
    return f"a {type(value).__name__} ({text[:40]}…)"


def load_solution(path: str | os.PathLike, robot: Robot | None = None) -> Solution:
    """Read a solution written by :func:`write_json`.

    Without ``robot``, the robot is loaded from the source recorded in the file (a relative path
    is tried from the current folder, then from the file's folder). The robot's fingerprint (its
    URDF and motor table files) and joint names must match the file's, else
    :class:`SolutionFileError` says what differs. The motor data are those of the file (a plan
    made for other motors, e.g. in a sizing study, is restored as planned), and so is the
    friction smoothing ε; the reloaded solution evaluates to the saved plan bit for bit.
    """
    path = Path(path)
    read = _Reader(path)
    document = load_json(path, "the solution file", read.fail)
    if not isinstance(document, dict):
        raise read.fail("not a solution file: expected a JSON object")
    file_format = read.string(document, "format")
    if file_format != FORMAT_NAME:
        raise read.fail(f"key 'format' is {file_format!r}, expected {FORMAT_NAME!r}")
    version = read.integer(document, "format_version", low=0)
    if not 1 <= version <= FORMAT_VERSION:
        raise read.fail(
            f"format version {version} is not one this emtraj reads (1 to {FORMAT_VERSION}); "
            "it was written by " + str(document.get("written_by", "another program"))
        )

    names = read.names(document, "robot.joint_names")
    n = len(names)
    source = read.string(document, "robot.source")
    fingerprint = read.string(document, "robot.fingerprint")
    motor_table = read.get(document, "robot.motor_table")
    if motor_table is not None and not isinstance(motor_table, str):
        raise read.fail(f"key 'robot.motor_table' must be a string or null, got {motor_table!r}")
    friction = _read_friction(read, document)

    # What the plan is.
    kind = read.string(document, f"trajectory.{keys.SPLINE}")
    segments = read.integer(document, f"trajectory.{keys.SEGMENTS}", low=1)
    fractions = read.array(document, "trajectory.knot_fractions", (segments + 1,))
    spline = _read_family(read, document, kind, segments, fractions)
    waypoints = read.array(document, "trajectory.waypoints", (spline.n_waypoints, n))
    _check_control_points(read, document, spline, waypoints)
    motors = _read_motors(read, document, n)
    stats = _read_dataclass(read, document, "stats", SolverStats)
    checks = read.get(document, "audit.checks")
    if not isinstance(checks, list):
        raise read.fail("key 'audit.checks' must be a list")
    audit = Audit(
        checks=tuple(_read_check(read, c, i) for i, c in enumerate(checks)),
        n_points=read.integer(document, "audit.n_points"),
        cost=read.number(document, f"audit.{keys.COST}"),
        energy=read.number(document, f"audit.{keys.ENERGY}"),
        flips=_read_flips(read, document),
    )
    metadata = read.get(document, "metadata")
    if not isinstance(metadata, dict):
        raise read.fail("key 'metadata' must be an object")
    read.free_numbers(metadata, "metadata")

    # The robot it was made for.
    if robot is None:
        robot = _load_recorded_robot(read, source, motor_table)
    if tuple(robot.joint_names) != names:
        raise read.fail(
            f"the solution is for the joints ({', '.join(names)}), but robot '{robot.source}' "
            f"has the joints ({', '.join(robot.joint_names)})"
        )
    found = robot.fingerprint()
    if found != fingerprint:
        raise read.fail(
            f"the solution was planned for robot '{source}' with fingerprint {fingerprint[:12]}…, "
            f"but robot '{robot.source}' has fingerprint {found[:12]}…: its URDF "
            f"({robot.urdf_path}) or motor table "
            f"({robot.motors.source if robot.motors else 'none'}) differs from the one the plan "
            "was made with; re-plan, or pass the robot it was planned for"
        )
    _check_model(read, document, robot, n)
    if robot.friction != friction:
        robot = robot.with_friction(friction)
    if robot.motors is not None:
        motors = motors.completed(robot.motor_parameters)

    solution = Solution(
        robot=robot, spline_kind=kind, knot_fractions=spline.knot_fractions, waypoints=waypoints,
        duration=read.number(document, f"trajectory.{keys.DURATION}"),
        cost=read.number(document, f"trajectory.{keys.COST}"),
        mu=read.number(document, f"trajectory.{keys.MU}"),
        motors=motors, audit=audit, stats=stats,
        energy=read.number(document, f"trajectory.{keys.ENERGY}"), metadata=metadata,
        binding=_read_binding(read, document, names),
        family=spline if isinstance(spline, BSplineFamily) else None,
    )
    # Trust nothing the file says about the plan: every number in range, and the audit it
    # carries recomputed from its trajectory on this robot.
    check_solution_numbers(solution, str(path))
    if not 2 <= stats.grid_points <= MAX_AUDIT_POINTS:
        raise read.fail(f"key 'stats.grid_points': got {stats.grid_points}, expected an integer "
                        f"in [2, {MAX_AUDIT_POINTS}]")
    return _certified(solution, version, path)


def _certified(solution: Solution, version: int, path: Path) -> Solution:
    """The loaded plan with the audit of every instant, its stored certificate checked: against
    the refined re-audit (format :data:`REFINED_AUDIT_FORMAT` on), or (older files, audited on
    their samples) against a re-audit of those samples (the audit grid of their day), and then
    the refined audit must pass.

    Raises:
        SolutionFileError: The stored audit is not what the trajectory gives, or the trajectory
            exceeds a limit (between its samples, for an older file).
    """
    robot = solution.robot
    refined = audit_trajectory(robot, solution)
    if version >= REFINED_AUDIT_FORMAT:
        check_certificate(solution.audit, refined, str(path))
        return solution
    samples = audit_grid(solution.spline, solution.waypoints, solution.stats.grid_points,
                         legacy=True) * solution.duration
    check_certificate(solution.audit, audit_trajectory(robot, solution, times=samples,
                                                       refine=False), str(path))
    if not refined.feasible:
        worst = refined.violations[0]
        raise SolutionFileError(
            f"{path}: the plan (format {version}, audited on its samples only) exceeds the "
            f"{worst.constraint} limit of joint '{worst.joint}' between its samples (ratio "
            f"{worst.ratio:.6g} at t = {worst.time:.6g} s); re-plan")
    return dataclasses.replace(solution, audit=refined, cost=refined.cost,
                               energy=refined.energy)


def _read_family(read: _Reader, document: dict, kind: str, segments: int,
                 fractions: np.ndarray) -> Spline:
    """The spline family of the plan: a paper's family from its kind and knot fractions, a
    B-spline (format 3) from ``trajectory.family`` too, its knot vector checked.
    """
    try:
        if kind != BSplineFamily.kind:
            return make_spline(kind, segments, fractions)
        degree = read.integer(document, "trajectory.family.degree")
        continuity = read.get(document, "trajectory.family.continuity")
        if not isinstance(continuity, list):
            raise read.fail("key 'trajectory.family.continuity' must be a list of integers")
        continuity = [check_integer(r, f"key 'trajectory.family.continuity[{i}]'", read.fail,
                                    low=-MAX_FILE_INTEGER, high=MAX_FILE_INTEGER)
                      for i, r in enumerate(continuity)]
        family = BSplineFamily(degree, fractions, continuity if continuity else MIN_CONTINUITY)
    except ValueError as exc:
        raise read.fail(f"key 'trajectory': {exc}") from None
    knots = read.array(document, "trajectory.family.knot_vector", (None,))
    if not np.array_equal(knots, family.knot_vector):
        raise read.fail("key 'trajectory.family.knot_vector' is not the clamped knot vector of "
                        "its degree, breakpoints and continuity; the file was altered")
    return family


def _check_control_points(read: _Reader, document: dict, spline: Spline,
                          waypoints: np.ndarray) -> None:
    """A B-spline's stored control points must be those of its waypoints, bit for bit."""
    if not isinstance(spline, BSplineFamily):
        return
    stored = read.array(document, "trajectory.family.control_points",
                        (spline.n_control, waypoints.shape[1]))
    if not np.array_equal(stored, spline.bspline_control_points(waypoints)):
        raise read.fail("key 'trajectory.family.control_points' disagrees with "
                        "'trajectory.waypoints'; the file was altered")


def _tolerance_of(constraint: str) -> float:
    """The audit tolerance of a constraint named in a file without tolerances (format <= 2)."""
    for c in DEFAULT_CONSTRAINTS:
        if c.name == constraint:
            return float(c.tolerance)
    return FEASIBILITY_TOLERANCE


def _read_friction(read: _Reader, document: dict) -> FrictionModel:
    """The friction model of the plan; a file of format 1 (no ``robot.friction``) was planned
    with the smooth model tanh(q̇/ε), ε = ``robot.friction_smoothing``.
    """
    low, high = FRICTION_SMOOTHING_RANGE
    epsilon = check_number(read.number(document, "robot.friction_smoothing"),
                           "key 'robot.friction_smoothing'", read.fail, low=low, high=high,
                           unit="rad/s", expected="ε")
    robot = document.get("robot")
    if not isinstance(robot, dict) or "friction" not in robot:
        return FrictionModel("smooth", smoothing=epsilon)
    kind = read.string(document, "robot.friction.model")
    try:
        return FrictionModel(
            kind, smoothing=read.number(document, "robot.friction.smoothing"),
            rest_band=read.number(document, "robot.friction.rest_band"),
            flip=read.string(document, "robot.friction.flip"),
        )
    except EmtrajError as exc:
        raise read.fail(f"key 'robot.friction': {exc}") from None


def _read_flips(read: _Reader, document: dict) -> tuple[FrictionFlip, ...]:
    """The audit's friction flips (none in a file of format 1)."""
    audit = document.get("audit")
    if not isinstance(audit, dict) or "friction_flips" not in audit:
        return ()
    entries = audit["friction_flips"]
    if not isinstance(entries, list):
        raise read.fail("key 'audit.friction_flips' must be a list")
    flips = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict):
            raise read.fail(f"key 'audit.friction_flips[{i}]' must be an object")
        where = f"audit.friction_flips[{i}]"

        def number(key: str, entry: dict = entry, where: str = where) -> float:
            return _entry_number(read, entry, key, where)

        flips.append(FrictionFlip(
            joint=read.string(entry, keys.JOINT), time=number(keys.TIME),
            delta_current=number(keys.DELTA_CURRENT), flip_time=number(keys.FLIP_TIME),
            voltage_headroom=number(keys.VOLTAGE_HEADROOM),
        ))
    return tuple(flips)


def _entry_number(read: _Reader, entry: dict, key: str, where: str) -> float:
    """The number ``entry[key]``, named ``where.key`` in messages."""
    if not read.has(entry, key):
        raise read.fail(f"missing key '{where}.{key}'")
    return read.value(entry[read.spelling(entry, key)], f"{where}.{key}")


def _read_binding(read: _Reader, document: dict, names: tuple[str, ...]
                  ) -> tuple[BindingSpan, ...]:
    """The limits that set the plan (none in a file written before they were stored)."""
    if "binding" not in document:
        return ()
    entries = document["binding"]
    if not isinstance(entries, list):
        raise read.fail("key 'binding' must be a list")
    spans = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict):
            raise read.fail(f"key 'binding[{i}]' must be an object")
        where = f"binding[{i}]"
        span = BindingSpan(
            constraint=read.string(entry, keys.CONSTRAINT), joint=read.string(entry, keys.JOINT),
            t_start=_entry_number(read, entry, keys.T_START, where),
            t_end=_entry_number(read, entry, keys.T_END, where),
            multiplier=_entry_number(read, entry, keys.MULTIPLIER, where),
            total=_entry_number(read, entry, keys.TOTAL, where),
        )
        if span.joint not in names:
            raise read.fail(f"key 'binding[{i}].joint': {span.joint!r} is not one of the "
                            f"joints ({', '.join(names)})")
        spans.append(span)
    return tuple(spans)


def _read_check(read: _Reader, entry: Any, index: int) -> LimitCheck:
    """One limit check of the stored audit (without a tolerance in files of format <= 2)."""
    where = f"audit.checks[{index}]"
    if not isinstance(entry, dict):
        raise read.fail(f"key '{where}' must be an object")
    names = keys.CHECK_KEYS
    missing = [key for field, key in names.items()
               if field != "tolerance" and not read.has(entry, key)]
    if missing:
        raise read.fail(f"missing key '{where}.{missing[0]}'")
    constraint = read.string(entry, names["constraint"])
    tolerance = names["tolerance"]
    return LimitCheck(
        constraint=constraint, equation=read.string(entry, names["equation"]),
        joint=read.string(entry, names["joint"]),
        ratio=_entry_number(read, entry, names["ratio"], where),
        time=_entry_number(read, entry, names["time"], where),
        over_the_move=read.boolean(entry, names["over_the_move"]),
        tolerance=(_entry_number(read, entry, tolerance, where) if read.has(entry, tolerance)
                   else _tolerance_of(constraint)),
    )


def _read_motors(read: _Reader, document: dict, n: int):
    """The motors planned with; a file without ``motors.rotor_inertia`` (written before the
    rotor inertia was a field of the motor data) planned with the robot's own.
    """
    stored = read.get(document, "motors")
    return MotorParameters(**{
        f.name: read.array(document, f"motors.{f.name}", (n,))
        for f in dataclasses.fields(MotorParameters)
        if f.default is dataclasses.MISSING or (isinstance(stored, dict) and f.name in stored)
    })


def _read_dataclass(read: _Reader, document: dict, key: str, cls: type) -> Any:
    node = read.get(document, key)
    if not isinstance(node, dict):
        raise read.fail(f"key '{key}' must be an object")
    values: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        name = keys.STATS_KEYS.get(f.name, f.name)
        if not read.has(node, name) and f.default is not dataclasses.MISSING:
            continue
        full = f"{key}.{name}"
        kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
        if kind == "int":
            values[f.name] = read.integer(document, full)
        elif kind == "float":
            values[f.name] = read.number(document, full)
        elif kind == "str":
            values[f.name] = read.string(document, full)
        else:
            values[f.name] = read.get(document, full)
    return cls(**values)


def _load_recorded_robot(read: _Reader, source: str, motor_table: str | None) -> Robot:
    """The robot named by the file, its relative paths tried from here, then from the file."""
    def locate(name: str) -> str:
        if name.startswith(ERD_PREFIX) or Path(name).is_absolute() or Path(name).exists():
            return name
        beside = read.path.parent / name
        return str(beside) if beside.exists() else name

    robot_source = locate(source)
    table = locate(motor_table) if motor_table is not None else None
    if table is not None and not Path(table).is_file():
        table = None  # a table given in memory, not as a file: the fingerprint check decides
    try:
        return load_robot(robot_source, motors=table)
    except EmtrajError as exc:
        raise read.fail(
            f"cannot load the robot '{source}' the solution was planned for ({exc}); pass "
            "robot= to load_solution"
        ) from None


def _check_model(read: _Reader, document: dict, robot: Robot, n: int) -> None:
    """The joint limits and the dynamics the motor table sets must be those of the plan."""
    current = {
        "lower": robot.lower, "upper": robot.upper, "coulomb_friction": robot.coulomb_friction,
        "viscous_friction": robot.viscous_friction, "armature": _armature(robot),
    }
    for key, values in current.items():
        saved = read.array(document, f"limits.{key}", (n,))
        values = np.asarray(values, dtype=float)
        if not np.array_equal(saved, values):
            j = int(np.flatnonzero(saved != values)[0])
            raise read.fail(
                f"limits.{key} of joint '{robot.joint_names[j]}' is {saved[j]!r} in the file but "
                f"{values[j]!r} for robot '{robot.source}'; re-plan, or pass the robot it was "
                "planned for"
            )
