"""Figures of a planned trajectory, for any robot.

* :func:`plot_solution`: the paper's Figs. 5–8: for every joint (one column each), position,
  velocity, current and voltage against time, each with its admissible band, and the largest
  ratio to each limit marked where the dense audit found it.
* :func:`plot_binding`: where each limit binds: the ratio of every constrained quantity to its
  limit over time, one panel per constraint family of eq. (14), and the worst ratio to every
  limit (the RMS current included) as bars.

Matplotlib is imported only here, and only when a figure is made; the figures are drawn with the
Agg canvas (no pyplot, no display). A ``path`` saves the figure atomically, in the format its
suffix names (``.png`` at 120 dpi, ``.svg``, ``.pdf``, ...).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from ..audit.dense import constraint_ratios, trajectory_samples
from ..constraints import Constraint
from ..errors import SolutionFileError
from ..model.signals import Signals
from ..planning.solution import Solution
from ..support.files import atomic_write

if TYPE_CHECKING:  # annotations only: matplotlib is imported when a figure is made
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: Resolution of raster images (.png, .jpg, ...) [dots per inch].
RASTER_DPI = 120
#: Points of the dense evaluation of every curve (the audit's worst-case times are added).
PLOT_POINTS = 1000
#: A ratio to a limit at least this large is drawn as binding (red, bold).
BINDING_RATIO = 0.99
#: At most this many joints side by side in :func:`plot_solution`; more wrap into further bands
#: of four rows (6 joints: 2 bands of 3, 9 joints: 3 bands of 3).
JOINTS_PER_ROW = 3
#: How the position ratio of eq. (14a) is measured, said on the figure.
POSITION_RATIO_NOTE = (
    "position % = |q − q_mid| / half range, q_mid = (q_min + q_max)/2: 0 % at mid-range, "
    "100 % at a limit"
)

_LIMIT_COLOUR = "#c0392b"
_BAND_COLOUR = "#2e8b57"
_KNOT_COLOUR = "0.75"

def _family_label(solution: Solution, name: str, equation: str = "") -> str:
    """The label of a constraint family, as its constraint object gives it."""
    for c in solution.constraints:
        if c.name == name:
            return c.title
    short = name.replace("_", " ")
    return f"{short} ({equation})" if equation else short


def _new_figure(width: float, height: float) -> Figure:
    # matplotlib is optional (the "plot" extra): imported when a figure is made
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: str | os.PathLike) -> Path:
    """Save ``fig`` atomically in the format of the path's suffix; returns the path."""
    return atomic_write(path, figure_writer(fig, path), binary=True)


def figure_writer(fig: Figure, path: str | os.PathLike) -> Callable[[IO[bytes]], None]:
    """Saving ``fig`` in the format of the path's suffix, as a function of a binary file (for
    :mod:`emtraj.support.outputs`).
    """
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    supported = fig.canvas.get_supported_filetypes()
    if fmt not in supported:
        raise SolutionFileError(
            f"{path}: cannot save a figure as {path.suffix or 'a file without suffix'}; use one of "
            + ", ".join("." + s for s in sorted(supported))
        )
    raster = fmt in ("png", "jpg", "jpeg", "tif", "tiff", "webp")
    options: dict[str, Any] = {"dpi": RASTER_DPI} if raster else {}
    return lambda file: fig.savefig(file, format=fmt, **options)


def _dense_times(solution: Solution, points: int) -> np.ndarray:
    """``points`` uniform times [s] and every worst-case time of the audit."""
    t = np.linspace(0.0, solution.duration, max(int(points), 2))
    extra = [c.time for c in solution.audit.checks if 0.0 <= c.time <= solution.duration]
    return np.unique(np.concatenate([t, extra]))


def _dense(solution: Solution, points: int) -> Signals:
    """The trajectory at ``points`` uniform times and at every worst-case time of the audit."""
    return solution.evaluate(_dense_times(solution, points))


def _units(kind: str) -> tuple[str, str]:
    """Position and velocity units of a joint kind."""
    return ("m", "m/s") if kind == "prismatic" else ("rad", "rad/s")


def _mark_worst(
    ax: Axes, t: float, y: float, ratio: float, duration: float, suffix: str = ""
) -> None:
    """A ring at the largest ratio to a limit and its value in % (then ``suffix``), placed
    towards the inside.
    """
    binding = ratio >= BINDING_RATIO
    colour = _LIMIT_COLOUR if binding else "0.25"
    ax.plot([t], [y], marker="o", ms=7, mfc="none", mec=colour, mew=1.4, ls="none", zorder=5,
            clip_on=False)
    low, high = ax.get_ylim()
    above = y < (low + high) / 2
    if t > 0.8 * duration:
        ha, dx = "right", -6
    elif t < 0.2 * duration:
        ha, dx = "left", 6
    else:
        ha, dx = "center", 0
    ax.annotate(
        f"{100 * ratio:.0f} %{suffix}", (t, y), xytext=(dx, 9 if above else -9),
        textcoords="offset points", ha=ha, va="bottom" if above else "top", fontsize=8,
        color=colour, fontweight="bold" if binding else "normal", zorder=6,
        bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
    )


def _limited_panel(
    ax: Axes, t: np.ndarray, y: np.ndarray, lower: float, upper: float, colour: str,
    always_show_limits: bool, unit: str,
) -> None:
    """The signal, its admissible band [lower, upper] (where finite) and limit lines.

    The view spans the signal; it is widened to the limits when ``always_show_limits``, or when
    they are within three times the signal's span of it; farther limits are named in the panel.
    """
    ax.plot(t, y, color=colour, lw=1.6, zorder=3)
    low, high = float(np.min(y)), float(np.max(y))
    span = max(high - low, 1e-9 * max(1.0, abs(low), abs(high)))
    view = [low, high]
    off_scale: list[tuple[str, float]] = []
    for which, limit in (("lower", lower), ("upper", upper)):
        if not np.isfinite(limit):
            continue
        distance = max(view[0] - limit, limit - view[1], 0.0)
        if always_show_limits or distance <= 3 * span:
            view = [min(view[0], limit), max(view[1], limit)]
        else:
            off_scale.append((which, limit))
    pad = 0.08 * (view[1] - view[0])
    ax.set_ylim(view[0] - pad, view[1] + pad)
    band_low = lower if np.isfinite(lower) else view[0] - 10 * (pad + span)
    band_high = upper if np.isfinite(upper) else view[1] + 10 * (pad + span)
    ax.axhspan(band_low, band_high, color=_BAND_COLOUR, alpha=0.09, lw=0, zorder=0)
    hidden = [v for _, v in off_scale]
    for limit in (lower, upper):
        if np.isfinite(limit) and limit not in hidden:
            ax.axhline(limit, color=_LIMIT_COLOUR, lw=1.0, ls="--", zorder=2)
    # Name a limit that is off scale in the corner, left or right, farthest from the signal.
    third = max(len(t) // 3, 1)
    for which, limit in off_scale:
        if which == "upper":
            left = float(np.max(y[:third])) <= float(np.max(y[-third:]))
        else:
            left = float(np.min(y[:third])) >= float(np.min(y[-third:]))
        ax.text(
            0.01 if left else 0.99, 0.03 if which == "lower" else 0.97,
            f"{which} limit {limit:.3g} {unit} " + ("below" if which == "lower" else "above"),
            transform=ax.transAxes, ha="left" if left else "right",
            va="bottom" if which == "lower" else "top", fontsize=7, color=_LIMIT_COLOUR,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.75},
            zorder=6,
        )


def _check(solution: Solution, constraint: str, joint: str) -> Any:
    for c in solution.audit.checks:
        if c.constraint == constraint and c.joint == joint:
            return c
    return None


def _title(solution: Solution) -> str:
    audit = solution.audit
    worst = audit.worst() if audit.checks else None
    head = (
        f"{solution.robot.name}: T = {solution.duration:.4g} s, J = {solution.cost:.4g} s, "
        f"μ = {solution.mu:g}, "
        f"{'B-spline' if solution.spline_kind == 'bspline' else solution.spline_kind + ' spline'}"
        f", {solution.segments} segments"
    )
    if worst is None:
        return head
    status = "feasible" if audit.feasible else "INFEASIBLE"
    return (
        f"{head}\n{status} by the dense audit; closest to its limit: "
        f"{_family_label(solution, worst.constraint, worst.equation)} of {worst.joint} at "
        f"{100 * worst.ratio:.1f} %"
    )


def joint_bands(n_joints: int) -> tuple[int, int]:
    """(bands, columns) of :func:`plot_solution`: ⌈n / JOINTS_PER_ROW⌉ bands of four rows, the
    joints spread evenly over them (7 joints: 3 bands of 3, 3 and 1).
    """
    bands = -(-n_joints // JOINTS_PER_ROW)
    return bands, -(-n_joints // bands)


def plot_solution(
    solution: Solution, path: str | os.PathLike | None = None, *, points: int = PLOT_POINTS
) -> Figure:
    """Position, velocity, current and voltage of every joint against time (the paper's
    Figs. 5–8), with their limits; saved to ``path`` when given.

    One column per joint (at most :data:`JOINTS_PER_ROW` side by side; more wrap into further
    bands of four rows), rows position q [rad or m], velocity q̇ [rad/s or m/s] with the motor
    speed bound q̄̇_m/N (the motor speed N·q̇ on the right axis when N ≠ 1), current I [A] with
    Ī and voltage U [V] with Ū (nominal; where the exact friction model makes them intervals, at
    rest, a vertical segment spans the interval). The admissible region is shaded, limits are
    dashed, the largest ratio to each limit (from the dense audit) is ringed with its value in %,
    control points are squares and knots dotted lines. The position ratio is measured from
    mid-range, |q − q_mid| / half range (:data:`POSITION_RATIO_NOTE`). The figure has
    ``4 × n_joints`` axes, in the order of a ``(4, n_joints)`` array (quantity, joint), whatever
    the wrapping.
    """
    robot, motors = solution.robot, solution.motors
    n = robot.dof
    s = _dense(solution, points)
    gear = np.broadcast_to(np.asarray(motors.gear_ratio, dtype=float), (n,))
    speed = np.broadcast_to(np.asarray(motors.max_motor_speed, dtype=float), (n,)) / gear
    current = np.broadcast_to(np.asarray(motors.current_limit, dtype=float), (n,))
    voltage = np.broadcast_to(np.asarray(motors.voltage_limit, dtype=float), (n,))
    knots, control = solution.knots, solution.control_points
    T = solution.duration

    bands, columns = joint_bands(n)
    fig = _new_figure(max(7.0, 3.9 * columns + 1.0), 9.2 if bands == 1 else 7.6 * bands)
    grid = fig.add_gridspec(4 * bands, columns)
    axes = np.empty((4, n), dtype=object)
    for row in range(4):
        for j in range(n):
            band, column = divmod(j, columns)
            axes[row, j] = fig.add_subplot(grid[4 * band + row, column],
                                           sharex=axes[0, 0] if j or row else None)
    for j, (name, kind) in enumerate(zip(robot.joint_names, robot.joint_kinds, strict=True)):
        colour = f"C{j % 10}"
        pos_unit, vel_unit = _units(kind)
        rows = (
            ("position", f"position q [{pos_unit}]", s.q[:, j], robot.lower[j], robot.upper[j],
             False, pos_unit),
            ("motor_speed", f"velocity q̇ [{vel_unit}]", s.qd[:, j], -speed[j], speed[j], True,
             vel_unit),
            ("current", "current I [A]", s.current[:, j], -current[j], current[j], True, "A"),
            ("voltage", "voltage U [V]", s.voltage[:, j], -voltage[j], voltage[j], True, "V"),
        )
        # the friction envelope: where the current and voltage are intervals (the exact model
        # at rest: t = 0, T_f and every reversal), a segment from the low to the high bound
        envelope = {"current": (s.current_lo[:, j], s.current_hi[:, j]),
                    "voltage": (s.voltage_lo[:, j], s.voltage_hi[:, j])}
        for row, (constraint, label, y, lo, hi, show, unit) in enumerate(rows):
            ax = axes[row, j]
            for knot in knots[1:-1]:
                ax.axvline(knot, color=_KNOT_COLOUR, lw=0.7, ls=":", zorder=1)
            _limited_panel(ax, s.t, y, lo, hi, colour, show, unit)
            if constraint in envelope:
                low, high = envelope[constraint]
                differs = np.flatnonzero(high - low > 1e-12 * max(1.0, float(np.max(np.abs(y)))))
                if differs.size:
                    ax.vlines(s.t[differs], low[differs], high[differs], colors=colour,
                              lw=2.2, alpha=0.8, zorder=3)
                    y = np.where(np.abs(high) >= np.abs(low), high, low)
            if row == 0:
                ax.plot(knots, control[:, j], ls="none", marker="s", ms=4.5, mfc="white",
                        mec=colour, mew=1.2, zorder=4, clip_on=False)
            check = _check(solution, constraint, name)
            if check is not None:
                at = int(np.argmin(np.abs(s.t - check.time)))
                _mark_worst(ax, s.t[at], y[at], check.ratio, T,
                            " from mid" if constraint == "position" else "")
            ax.set_ylabel(label)
            ax.grid(True, lw=0.4, alpha=0.5)
            if row == 1 and gear[j] != 1.0:
                g = float(gear[j])
                secondary = ax.secondary_yaxis(
                    "right", functions=(lambda v, g=g: v * g, lambda v, g=g: v / g)
                )
                secondary.set_ylabel("motor N·q̇ [rad/s]", fontsize=8)
        axes[0, j].set_title(f"{name} ({kind}, N = {gear[j]:g})", fontsize=11)
        axes[-1, j].set_xlabel("time t [s]")
        axes[-1, j].set_xlim(0.0, T)
    fig.suptitle(f"{_title(solution)}\n{POSITION_RATIO_NOTE}", fontsize=11)
    fig.legend(handles=_solution_legend(), loc="outside lower center",
               ncol=3 if columns < 3 else 6, fontsize=8.5, frameon=False)
    if path is not None:
        save_figure(fig, path)
    return fig


def _solution_legend() -> list:
    from matplotlib.lines import Line2D  # optional, as in _new_figure
    from matplotlib.patches import Patch

    return [
        Line2D([], [], color="0.3", lw=1.6, label="trajectory (colour per joint)"),
        Line2D([], [], color="0.3", lw=2.2, label="friction envelope at rest: [-F_c, F_c]"),
        Patch(color=_BAND_COLOUR, alpha=0.25, label="admissible region"),
        Line2D([], [], color=_LIMIT_COLOUR, lw=1.0, ls="--", label="limit"),
        Line2D([], [], ls="none", marker="o", mfc="none", mec="0.25", mew=1.4,
               label="largest ratio to the limit, % (red: binding)"),
        Line2D([], [], ls="none", marker="s", mfc="white", mec="0.3", label="control points"),
        Line2D([], [], color=_KNOT_COLOUR, lw=0.9, ls=":", label="knots"),
    ]


def binding_ratios(
    solution: Solution, points: int = PLOT_POINTS
) -> tuple[np.ndarray, dict[str, tuple[np.ndarray, np.ndarray, Constraint]]]:
    """``(t, {constraint: (|ratio| (n_t, n_joints), applies (n_joints,), constraint)})`` for
    the instantaneous constraint families the plan was audited with, computed by the audit's
    own evaluation (:func:`emtraj.audit.dense.trajectory_samples`) on a dense grid (the worst-case
    times of the audit included).
    """
    samples = trajectory_samples(solution.robot, solution, times=_dense_times(solution, points))
    audited = {c.constraint for c in solution.audit.checks}
    instant = [c for c in solution.constraints if not c.over_the_move and c.name in audited]
    families: dict[str, tuple[np.ndarray, np.ndarray, Constraint]] = {}
    for family in constraint_ratios(samples, instant):
        families[family.constraint.name] = (family.ratio, family.applies, family.constraint)
    return np.asarray(samples.signals.t), families


def plot_binding(
    solution: Solution, path: str | os.PathLike | None = None, *, points: int = PLOT_POINTS
) -> Figure:
    """Where each limit binds: the ratio of every constrained quantity to its limit over time,
    one panel per instantaneous constraint family of eq. (14) (lines per joint, 0 to 1.05, the
    limit at 1), and a bar panel with the dense audit's worst ratio to every limit per joint,
    the RMS current over the move (14f) included; saved to ``path`` when given.

    The figure's axes are the time panels, top to bottom, then the bar panel.
    """
    robot = solution.robot
    t, families = binding_ratios(solution, points)
    n_panels = max(len(families), 1)
    fig = _new_figure(max(11.0, 9.5 + 0.5 * robot.dof), max(6.5, 1.7 * n_panels + 1.6))
    grid = fig.add_gridspec(n_panels, 2, width_ratios=[2.1, 1.0])
    first = None
    time_axes = []
    for row, (ratio, applies, constraint) in enumerate(families.values()):
        ax = fig.add_subplot(grid[row, 0], sharex=first)
        first = first or ax
        time_axes.append(ax)
        for knot in solution.knots[1:-1]:
            ax.axvline(knot, color=_KNOT_COLOUR, lw=0.7, ls=":", zorder=1)
        ax.axhspan(BINDING_RATIO, 1.05, color=_LIMIT_COLOUR, alpha=0.15, lw=0, zorder=0)
        ax.axhline(1.0, color=_LIMIT_COLOUR, lw=1.0, ls="--", zorder=2)
        for j in range(robot.dof):
            if not applies[j]:
                continue
            ax.plot(t, ratio[:, j], color=f"C{j % 10}", lw=1.5, zorder=3)
            k = int(np.argmax(ratio[:, j]))
            binding = ratio[k, j] >= BINDING_RATIO
            ax.plot([t[k]], [min(ratio[k, j], 1.04)], marker="o", ms=5, ls="none", zorder=4,
                    mfc=f"C{j % 10}", mec=_LIMIT_COLOUR if binding else f"C{j % 10}",
                    clip_on=False)
        ax.set_title(constraint.title, loc="left", fontsize=9.5)
        ax.set_title(constraint.formula, loc="right", fontsize=8.5, color="0.3")
        ax.set_ylabel("ratio to limit")
        ax.set_ylim(0.0, 1.05)
        ax.set_yticks([0.0, 0.25, 0.5, 0.75, 1.0])
        ax.grid(True, lw=0.4, alpha=0.5)
        if row < len(families) - 1:
            ax.tick_params(labelbottom=False)
    if time_axes:
        time_axes[-1].set_xlabel("time t [s]")
        time_axes[-1].set_xlim(0.0, solution.duration)
    bars = fig.add_subplot(grid[:, 1])
    _worst_ratio_bars(bars, solution)
    fig.suptitle(_title(solution), fontsize=11)
    fig.legend(handles=_binding_legend(robot.joint_names), loc="outside lower center",
               ncol=min(len(robot.joint_names) + 2, 8), fontsize=8.5, frameon=False)
    if path is not None:
        save_figure(fig, path)
    return fig


def _worst_ratio_bars(ax: Axes, solution: Solution) -> None:
    """Grouped horizontal bars: the audit's worst ratio per constraint family and joint."""
    joints = list(solution.robot.joint_names)
    worst = solution.audit.worst_by_constraint()
    families = list(worst)  # the order of eq. (14)
    n = len(joints)
    height = 0.8 / max(n, 1)
    for f, family in enumerate(families):
        for c in solution.audit.checks:
            if c.constraint != family or c.joint not in joints:
                continue
            j = joints.index(c.joint)
            y = f + (j - (n - 1) / 2) * height
            ax.barh(y, min(c.ratio, 1.05), height=height * 0.92, color=f"C{j % 10}",
                    hatch="//" if c.over_the_move else None, edgecolor="white", lw=0.5)
            binding = c.ratio >= BINDING_RATIO
            ax.text(min(c.ratio, 1.05) + 0.015, y, f"{100 * c.ratio:.0f} %", va="center",
                    fontsize=7.5, color=_LIMIT_COLOUR if binding else "0.2",
                    fontweight="bold" if binding else "normal")
    ax.axvline(1.0, color=_LIMIT_COLOUR, lw=1.0, ls="--")
    ax.set_yticks(range(len(families)))
    ax.set_yticklabels(
        [_family_label(solution, f, worst[f].equation)
         + ("\nover the move" if worst[f].over_the_move else "") for f in families],
        fontsize=8.5,
    )
    ax.set_ylim(len(families) - 0.5, -0.5)
    ax.set_xlim(0.0, 1.2)
    ax.set_xticks([0.0, 0.25, 0.5, 0.75, 1.0])
    ax.set_xlabel("worst ratio to the limit (dense audit)")
    ax.set_title("what limits the motion", fontsize=10)
    ax.grid(True, axis="x", lw=0.4, alpha=0.5)


def _binding_legend(joints: Any) -> list:
    from matplotlib.lines import Line2D  # optional, as in _new_figure
    from matplotlib.patches import Patch

    joint_lines = [
        Line2D([], [], color=f"C{j % 10}", lw=2, label=name) for j, name in enumerate(joints)
    ]
    return joint_lines + [
        Line2D([], [], color=_LIMIT_COLOUR, lw=1.0, ls="--", label="limit (ratio 1)"),
        Patch(facecolor="0.6", hatch="//", edgecolor="white", label="over the whole move (RMS)"),
    ]
