"""Trajectory samples as CSV, for a controller.

The CSV holds the trajectory sampled at a controller rate (the paper's ran at 200 Hz), one row per
sample, SI units, every float written exactly (``repr``), so that NumPy, pandas or a spreadsheet
read it without options::

    t,joint1.q,joint1.qd,joint1.qdd,joint1.torque,joint1.current,joint1.voltage,joint2.q,...,
    joint1.current_lo,joint1.current_hi,joint1.voltage_lo,joint1.voltage_hi,joint2.current_lo,...

Its current and voltage are those of the model the audit certifies, the exact Coulomb friction
by default: ``current`` and ``voltage`` are the nominal values (friction F_c·sign(q̇) moving, 0
at rest), and the envelope columns (after every joint's block, so the first columns keep their
places) hold the least and largest current and voltage the friction allows: equal to the
nominal ones while the joint moves, [with −F_c, with +F_c] at rest (t = 0, T_f, a stop). The
audit checks both ends of the envelope; a friction flip at a velocity reversal shows as the step
it is between two rows.

The file is written atomically (:mod:`emtraj.support.files`).
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO

import numpy as np

from ..planning.solution import Solution
from ..support.files import atomic_write

#: The CSV columns of each joint, after the time column ``t``, with their SI units
#: (revolute / prismatic joint).
CSV_QUANTITIES: tuple[tuple[str, str, str], ...] = (
    ("q", "rad", "m"),
    ("qd", "rad/s", "m/s"),
    ("qdd", "rad/s^2", "m/s^2"),
    ("torque", "N m", "N"),
    ("current", "A", "A"),
    ("voltage", "V", "V"),
)

#: The friction envelope's columns of each joint, after every joint's :data:`CSV_QUANTITIES`.
CSV_ENVELOPE: tuple[tuple[str, str, str], ...] = (
    ("current_lo", "A", "A"),
    ("current_hi", "A", "A"),
    ("voltage_lo", "V", "V"),
    ("voltage_hi", "V", "V"),
)



def csv_header(joint_names: Sequence[str]) -> list[str]:
    """The CSV column names: ``t``, then ``<joint>.<quantity>`` for every joint, in order, then
    the envelope's ``<joint>.<bound>`` for every joint.
    """
    return (["t"] + [f"{joint}.{q}" for joint in joint_names for q, _, _ in CSV_QUANTITIES]
            + [f"{joint}.{q}" for joint in joint_names for q, _, _ in CSV_ENVELOPE])


def write_csv(solution: Solution, path: str | os.PathLike, rate_hz: float = 200.0) -> Path:
    """Write the trajectory sampled at ``rate_hz`` [Hz] (:meth:`Solution.sample`) as CSV.

    Columns: ``t`` [s], then for each planned joint in order ``<joint>.q`` [rad or m],
    ``<joint>.qd`` [rad/s or m/s], ``<joint>.qdd`` [rad/s² or m/s²], ``<joint>.torque`` [N·m or N],
    ``<joint>.current`` [A], ``<joint>.voltage`` [V]; then for each joint the friction envelope
    ``<joint>.current_lo``, ``<joint>.current_hi`` [A], ``<joint>.voltage_lo``,
    ``<joint>.voltage_hi`` [V] (module docstring). One header line, no comments, every value
    written so that it reads back to the same float. Returns the path written.
    """
    return atomic_write(path, csv_writer(solution, rate_hz))


def csv_writer(solution: Solution, rate_hz: float = 200.0) -> Callable[[IO[str]], None]:
    """What :func:`write_csv` writes, as a function of a text file: the samples are computed
    now, the text when the function is called (for :mod:`emtraj.support.outputs`).
    """
    samples = solution.sample(rate_hz)
    columns = [samples.t]
    joints = range(len(solution.robot.joint_names))
    for quantities in (CSV_QUANTITIES, CSV_ENVELOPE):
        for j in joints:
            columns += [np.asarray(getattr(samples, q))[:, j] for q, _, _ in quantities]
    table = np.column_stack(columns)
    header = csv_header(solution.robot.joint_names)
    return lambda file: _write_rows(file, header, table)


def _write_rows(file: IO[str], header: list[str], table: np.ndarray) -> None:
    """The CSV text: the header (quoted only where a name needs it), then one line per sample."""
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow(header)
    file.write(buffer.getvalue())
    for row in table.tolist():
        file.write(",".join(map(repr, row)) + "\n")
