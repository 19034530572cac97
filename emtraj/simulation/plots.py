"""Figures of a simulation, like the paper's Figs. 9–12: reference and simulated position,
tracking error, current and voltage against their limits. matplotlib is imported here, lazily,
with the Agg canvas (no display needed).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import TYPE_CHECKING

from ..support.files import atomic_write

if TYPE_CHECKING:
    from .simulate import SimulationResult


def _figure(rows: int, columns: int, width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width * columns, height * rows), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(rows, columns, squeeze=False, sharex=True)
    return figure, axes


def _limits(axis, value: float) -> None:
    axis.axhline(value, color="0.4", linestyle="--", linewidth=0.8)
    axis.axhline(-value, color="0.4", linestyle="--", linewidth=0.8)


def plot_simulation(result: SimulationResult, path: str | os.PathLike | None = None):
    """One column per joint; rows: position (reference and simulated) [rad], tracking error
    [mrad], current [A] against ±Ī (simulated, and dashed the plan's when it is an emtraj plan
    played as planned), voltage [V] against ±Ū (the bands are the current loop's answer to each
    step of the 200 Hz current reference, L·ω_i·ΔI). A dotted line marks T_f. Saved to ``path``
    if given.
    """
    motors = result.robot.motor_parameters
    figure, axes = _figure(4, result.robot.dof, 3.6, 1.9)
    duration = result.report.duration
    for j, joint in enumerate(result.joint_names):
        position, error, current, voltage = axes[:, j]
        position.plot(result.t, result.q_desired[:, j], color="0.5", linewidth=2.5,
                      label="reference")
        position.plot(result.t, result.q[:, j], color="C0", linewidth=1.0, label="simulated")
        position.set_title(joint)
        error.plot(result.t, 1e3 * result.error[:, j], color="C3", linewidth=1.0)
        current.plot(result.t, result.current[:, j], color="C0", linewidth=1.0,
                     label="simulated")
        if result.planned_t is not None and result.planned_current is not None:
            current.plot(result.planned_t, result.planned_current[:, j], color="k",
                         linewidth=0.8, linestyle="--", label="planned")
        _limits(current, float(motors.current_limit[j]))
        voltage.plot(result.t, result.voltage[:, j], color="C0", linewidth=0.6,
                     label="simulated")
        if result.planned_t is not None and result.planned_voltage is not None:
            voltage.plot(result.planned_t, result.planned_voltage[:, j], color="k",
                         linewidth=0.8, linestyle="--", label="planned")
        _limits(voltage, float(motors.voltage_limit[j]))
        for axis in axes[:, j]:
            axis.axvline(duration, color="0.6", linestyle=":", linewidth=0.8)
            axis.grid(True, linewidth=0.3)
        voltage.set_xlabel("t [s]")
    axes[0, 0].set_ylabel("q [rad]")
    axes[1, 0].set_ylabel("q_d − q [mrad]")
    axes[2, 0].set_ylabel("I [A]")
    axes[3, 0].set_ylabel("U [V]")
    axes[0, 0].legend(fontsize=7)
    axes[2, 0].legend(fontsize=7)
    s = result.report.settings
    figure.suptitle(
        f"{result.robot.name}: {result.report.source}\ncomputed torque at "
        f"{s['controller_rate_hz']:g} Hz, bandwidth {s['bandwidth_hz']:g} Hz, current loop "
        f"{s['current_loop_bandwidth_hz']:g} Hz, inertia scale {s['inertia_scale']:g}",
        fontsize=9,
    )
    if path is not None:
        _save(figure, path)
    return figure


def plot_comparison(results: Sequence[SimulationResult], labels: Sequence[str],
                    path: str | os.PathLike | None = None):
    """Several simulations of one robot side by side: one column per joint; rows: tracking
    error [mrad], current / Ī and voltage / Ū (±1: the limits). Saved to ``path`` if given.
    """
    robot = results[0].robot
    motors = robot.motor_parameters
    figure, axes = _figure(3, robot.dof, 3.6, 2.0)
    for n, (result, label) in enumerate(zip(results, labels, strict=True)):
        color = f"C{n}"
        for j in range(robot.dof):
            axes[0, j].plot(result.t, 1e3 * result.error[:, j], color=color, linewidth=1.0,
                            label=label)
            axes[1, j].plot(result.t, result.current[:, j] / motors.current_limit[j],
                            color=color, linewidth=1.0)
            axes[2, j].plot(result.t, result.voltage[:, j] / motors.voltage_limit[j],
                            color=color, linewidth=1.0)
            for axis in axes[:, j]:
                axis.axvline(result.report.duration, color=color, linestyle=":",
                             linewidth=0.7)
    for j, joint in enumerate(robot.joint_names):
        axes[0, j].set_title(joint)
        for axis in axes[1:, j]:
            _limits(axis, 1.0)
        for axis in axes[:, j]:
            axis.grid(True, linewidth=0.3)
        axes[2, j].set_xlabel("t [s]")
    axes[0, 0].set_ylabel("q_d − q [mrad]")
    axes[1, 0].set_ylabel("I / Ī")
    axes[2, 0].set_ylabel("U / Ū")
    axes[0, 0].legend(fontsize=7)
    figure.suptitle(f"{robot.name}: tracking of the same move, simulated (dotted: each T_f)",
                    fontsize=9)
    if path is not None:
        _save(figure, path)
    return figure


def _save(figure, path: str | os.PathLike) -> None:
    suffix = os.fspath(path).rsplit(".", 1)[-1].lower()
    atomic_write(path, lambda file: figure.savefig(file, format=suffix), binary=True)

