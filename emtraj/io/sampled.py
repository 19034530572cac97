"""Reading a sampled joint trajectory from a CSV file: the one reader behind ``emtraj audit`` and
``emtraj simulate``.

A trajectory CSV is a plain table: a header row, then one row per sample; a ``t`` column [s] and,
for every planned joint, ``<joint>.q`` [rad or m], optionally ``<joint>.qd`` [rad/s or m/s] and
``<joint>.qdd`` [rad/s² or m/s²]. Every cell is read strictly; a file that is not of this shape
raises :class:`~emtraj.errors.TrajectoryFileError` naming the file, row and column.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import TrajectoryFileError

if TYPE_CHECKING:
    from ..model.robot import Robot

__all__ = ["CSV_COLUMNS", "read_trajectory_columns"]

#: The CSV quantities read per joint, in derivative order.
CSV_COLUMNS = ("q", "qd", "qdd")


def read_trajectory_columns(
    path: str | Path, robot: Robot
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A trajectory CSV: a header row, then one row per sample; a ``t`` column [s] and, for every
    joint of ``robot``, ``<joint>.q`` [rad or m], optionally ``<joint>.qd`` and ``<joint>.qdd``
    (for every joint or for none). Other ``<joint>.*`` columns of the robot's joints (emtraj's
    own CSV has ``torque``, ``current``, ``voltage``) are ignored; a column naming another joint
    is an error.

    Returns the ``t`` column [s] (n_samples,) as read (not yet checked to increase) and the
    given quantities among ``q``, ``qd``, ``qdd``, each (n_samples, n_joints) in the robot's
    joint order.
    """
    path = Path(path)
    try:
        with path.open(encoding="utf-8", newline="") as file:
            rows = list(csv.reader(file))
    except OSError as exc:
        raise TrajectoryFileError(
            f"{path}: cannot read the trajectory ({exc.strerror or exc})"
        ) from None
    except UnicodeDecodeError as exc:
        raise TrajectoryFileError(f"{path}: not a CSV text file ({exc.reason})") from None
    rows = [row for row in rows if row and any(cell.strip() for cell in row)]
    if not rows:
        raise TrajectoryFileError(f"{path}: the file is empty; expected a header row t,<joint>.q")
    header = [cell.strip() for cell in rows[0]]
    if "t" not in header:
        raise TrajectoryFileError(
            f"{path}: no 't' column; the header is {','.join(header)}; expected t,<joint>.q,..."
        )
    joints = set(robot.joint_names)
    prefixes = {c.rsplit(".", 1)[0] for c in header if "." in c}
    unknown = sorted(prefixes - joints)
    if unknown:
        raise TrajectoryFileError(
            f"{path}: column(s) for joint '{unknown[0]}', which robot '{robot.name}' does not "
            f"have; its joints are {', '.join(robot.joint_names)}"
        )
    missing = [n for n in robot.joint_names if f"{n}.q" not in header]
    if missing:
        raise TrajectoryFileError(
            f"{path}: no column '{missing[0]}.q'; robot '{robot.name}' needs a position column "
            f"for each of its joints ({', '.join(robot.joint_names)})"
        )
    stray = [c for c in header if "." not in c and c != "t"]
    if stray:
        raise TrajectoryFileError(
            f"{path}: column '{stray[0]}' is neither 't' nor '<joint>.<quantity>'"
        )
    data = np.full((len(rows) - 1, len(header)), np.nan)
    for i, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise TrajectoryFileError(
                f"{path}: row {i + 2} has {len(row)} fields, the header has {len(header)}"
            )
        for j, cell in enumerate(row):
            try:
                data[i, j] = float(cell)
            except ValueError:
                raise TrajectoryFileError(
                    f"{path}: row {i + 2}, column '{header[j]}': {cell!r} is not a number"
                ) from None
    column = {name: data[:, j] for j, name in enumerate(header)}
    given = {}
    for quantity in CSV_COLUMNS:
        present = [n for n in robot.joint_names if f"{n}.{quantity}" in column]
        if present and len(present) != robot.dof:
            absent = next(n for n in robot.joint_names if n not in present)
            raise TrajectoryFileError(
                f"{path}: column '{absent}.{quantity}' is missing; give {quantity} for every "
                "joint or for none"
            )
        if present:
            given[quantity] = np.column_stack([column[f"{n}.{quantity}"]
                                               for n in robot.joint_names])
    return column["t"], given
