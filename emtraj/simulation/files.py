"""The simulated signals as CSV, and the report as JSON, written atomically.

CSV columns (SI units, every float exact): ``t`` [s], then per joint
``<joint>.q_desired``, ``<joint>.q`` [rad or m], ``<joint>.error`` (q_d − q),
``<joint>.qd_desired``, ``<joint>.qd`` [rad/s or m/s], ``<joint>.current_reference``,
``<joint>.current`` [A], ``<joint>.voltage`` [V], ``<joint>.voltage_saturated`` (0 or 1).
"""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import IO, TYPE_CHECKING

import numpy as np

from ..support.files import atomic_write, atomic_write_text
from ..support.parsing import check_number
from .errors import SimulationInputError

if TYPE_CHECKING:
    from .simulate import SimulationResult

#: Per-joint CSV quantities: column suffix -> how to get it from a result.
CSV_SIGNALS = ("q_desired", "q", "error", "qd_desired", "qd", "current_reference", "current",
               "voltage", "voltage_saturated")


def simulation_table(result: SimulationResult, rate_hz: float) -> tuple[list[str], np.ndarray]:
    """(header, rows) of the signals every k-th step, k = round(1 / (rate_hz·h)) >= 1."""
    rate_hz = check_number(rate_hz, "CSV rate", SimulationInputError, low=0.0, low_open=True,
                           unit="Hz", expected="a rate")
    every = max(1, round(1.0 / (rate_hz * result.step_s)))
    rows = np.arange(0, len(result.t), every)
    if rows[-1] != len(result.t) - 1:
        rows = np.append(rows, len(result.t) - 1)
    limit = np.asarray(result.robot.motor_parameters.voltage_limit, float)
    signals = {
        "q_desired": result.q_desired, "q": result.q, "error": result.error,
        "qd_desired": result.qd_desired, "qd": result.qd,
        "current_reference": result.current_reference, "current": result.current,
        "voltage": result.voltage,
        "voltage_saturated": (np.abs(result.voltage_asked) > limit).astype(float),
    }
    header = ["t"]
    columns = [result.t[rows]]
    for j, joint in enumerate(result.joint_names):
        for name in CSV_SIGNALS:
            header.append(f"{joint}.{name}")
            columns.append(signals[name][rows, j])
    return header, np.column_stack(columns)


def write_simulation_csv(result: SimulationResult, path: str | os.PathLike,
                         rate_hz: float = 1000.0) -> Path:
    """Write :func:`simulation_table` to ``path`` atomically."""
    header, table = simulation_table(result, rate_hz)

    def write(file: IO[str]) -> None:
        writer = csv.writer(file, lineterminator="\n")
        writer.writerow(header)
        for row in table:
            writer.writerow([repr(float(x)) for x in row])

    return atomic_write(path, write)


def write_report_json(result: SimulationResult, path: str | os.PathLike) -> Path:
    """Write the report (:meth:`SimulationReport.to_dict`) as JSON to ``path`` atomically."""
    return atomic_write_text(path, result.report.to_json() + "\n")
