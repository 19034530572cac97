"""Reading a sampled joint trajectory from a CSV file: the one reader behind ``emtraj audit`` and
``emtraj simulate``.

A trajectory CSV is a plain table: a header row, then one row per sample; a ``t`` column [s] and,
for every planned joint, ``<joint>.q`` [rad or m], optionally ``<joint>.qd`` [rad/s or m/s] and
``<joint>.qdd`` [rad/s² or m/s²]. The file is data from outside and is read as such:

- bounded: at most :data:`~emtraj.support.inputs.MAX_INPUT_BYTES` of UTF-8 text (a leading
  byte-order mark is dropped) and at most :data:`MAX_TRAJECTORY_ROWS` samples, refused before
  they are all read;
- every cell of a column it uses read strictly (:func:`emtraj.support.parsing.parse_float`: plain
  decimals, no ``nan``, ``inf``, ``1_0`` or empty cell);
- ``t`` strictly increasing (no repeated time), at least two samples;
- every column named once; a column of a joint the robot lacks, or neither ``t`` nor
  ``<joint>.<quantity>``, refused.

A file that is not of this shape raises :class:`~emtraj.errors.TrajectoryFileError`, one line
naming the file and the row (its line in the file) or the column.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import TrajectoryFileError
from ..support.inputs import read_text
from ..support.parsing import parse_float

if TYPE_CHECKING:
    from ..model.robot import Robot

__all__ = ["CSV_COLUMNS", "MAX_TRAJECTORY_ROWS", "read_trajectory_columns"]

#: The CSV quantities read per joint, in derivative order.
CSV_COLUMNS = ("q", "qd", "qdd")

#: The most samples (rows after the header) a trajectory CSV may hold: 200 s at 1 kHz. The dense
#: audit of 10^5 samples takes about 6 s and 400 MB on the SCARA; a million rows would take
#: minutes and gigabytes.
MAX_TRAJECTORY_ROWS = 200_000

#: Cell values that are numbers to ``float`` but not finite ones (compared in lower case).
_NON_FINITE = ("nan", "inf", "infinity")


def read_trajectory_columns(
    path: str | Path, robot: Robot
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A trajectory CSV: a header row, then one row per sample; a ``t`` column [s] and, for every
    joint of ``robot``, ``<joint>.q`` [rad or m], optionally ``<joint>.qd`` and ``<joint>.qdd``
    (for every joint or for none). Other ``<joint>.*`` columns of the robot's joints (emtraj's
    own CSV has ``torque``, ``current``, ``voltage``) are ignored, unread; a column naming
    another joint is an error.

    Returns the ``t`` column [s] (n_samples,), finite and strictly increasing, and the given
    quantities among ``q``, ``qd``, ``qdd``, each (n_samples, n_joints) in the robot's joint
    order, finite.

    Raises:
        TrajectoryFileError: The file cannot be read or is too large, a column is missing,
            repeated or unknown, a row has the wrong length, a cell is not a finite number, the
            times do not increase, fewer than 2 or more than :data:`MAX_TRAJECTORY_ROWS` rows.
    """
    path = Path(path)
    text = read_text(path, "the trajectory", lambda problem: TrajectoryFileError(
        f"{path}: {problem}"))
    reader = csv.reader(io.StringIO(text.removeprefix("\ufeff")))
    try:
        header = _header(path, reader)
        used = _used_columns(path, header, robot)
        lines, columns = _read_rows(path, reader, header, used)
    except csv.Error as exc:
        raise TrajectoryFileError(
            f"{path}: row {reader.line_num}: not a CSV row ({exc})"
        ) from None
    t = np.array(columns["t"], dtype=float)
    _check_times(path, t, lines)
    given = {}
    for quantity in CSV_COLUMNS:
        present = [n for n in robot.joint_names if f"{n}.{quantity}" in columns]
        if present:
            given[quantity] = np.column_stack([np.array(columns[f"{n}.{quantity}"], dtype=float)
                                               for n in robot.joint_names])
    return t, given


def _rows(reader: Iterator[list[str]]) -> Iterator[list[str]]:
    """The rows that hold something (blank lines skipped)."""
    for row in reader:
        if row and any(cell.strip() for cell in row):
            yield row


def _header(path: Path, reader) -> list[str]:
    """The header row, stripped."""
    first = next(_rows(reader), None)
    if first is None:
        raise TrajectoryFileError(f"{path}: the file is empty; expected a header row t,<joint>.q")
    return [cell.strip() for cell in first]


def _used_columns(path: Path, header: list[str], robot: Robot) -> dict[str, int]:
    """Column name -> index of ``t`` and every ``<joint>.q|qd|qdd`` of the robot's joints."""
    if "t" not in header:
        raise TrajectoryFileError(
            f"{path}: no 't' column; the header is {','.join(header)}; expected t,<joint>.q,..."
        )
    repeated = next((c for i, c in enumerate(header) if c in header[:i]), None)
    if repeated is not None:
        raise TrajectoryFileError(f"{path}: column '{repeated}' appears twice in the header")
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
    for quantity in CSV_COLUMNS:
        present = [n for n in robot.joint_names if f"{n}.{quantity}" in header]
        if present and len(present) != robot.dof:
            absent = next(n for n in robot.joint_names if n not in present)
            raise TrajectoryFileError(
                f"{path}: column '{absent}.{quantity}' is missing; give {quantity} for every "
                "joint or for none"
            )
    wanted = {"t"} | {f"{n}.{q}" for n in robot.joint_names for q in CSV_COLUMNS}
    return {name: j for j, name in enumerate(header) if name in wanted}


def _read_rows(path: Path, reader, header: list[str], used: dict[str, int]
               ) -> tuple[list[int], dict[str, list[float]]]:
    """The line of every sample in the file, and the values of the used columns."""
    lines: list[int] = []
    columns: dict[str, list[float]] = {name: [] for name in used}
    for row in _rows(reader):
        if len(lines) == MAX_TRAJECTORY_ROWS:
            raise TrajectoryFileError(
                f"{path}: more than {MAX_TRAJECTORY_ROWS} samples (rows after the header), the "
                "most a trajectory CSV may hold; resample it at a lower rate"
            )
        line = reader.line_num
        if len(row) != len(header):
            raise TrajectoryFileError(
                f"{path}: row {line} has {len(row)} fields, the header has {len(header)}"
            )
        lines.append(line)
        for name, j in used.items():
            columns[name].append(_cell(path, row[j], line, name))
    return lines, columns


def _cell(path: Path, text: str, line: int, column: str) -> float:
    """One cell, a finite number in plain decimal notation."""
    if text.strip().lower().lstrip("+-") in _NON_FINITE:
        raise TrajectoryFileError(
            f"{path}: column '{column}' has the non-finite value {float(text)!r} at row {line}; "
            "expected finite numbers in SI units"
        )
    return parse_float(text, f"{path}: row {line}, column '{column}'", TrajectoryFileError)


def _check_times(path: Path, t: np.ndarray, lines: list[int]) -> None:
    """At least two samples, at strictly increasing times."""
    if t.size < 2:
        raise TrajectoryFileError(
            f"{path}: {t.size} sample(s); a trajectory needs at least 2 rows"
        )
    steps = np.diff(t)
    if not np.all(steps > 0):
        i = int(np.flatnonzero(steps <= 0)[0])
        how = "repeats the time of" if steps[i] == 0 else "comes before"
        raise TrajectoryFileError(
            f"{path}: column 't' is not strictly increasing: row {lines[i + 1]} at "
            f"{float(t[i + 1])!r} s {how} row {lines[i]} at {float(t[i])!r} s; sort the rows "
            "by time and remove duplicates"
        )
