"""Auditing a trajectory planned elsewhere (MoveIt, TOPP-RA, a robot controller's log) against the
robot's motors: the same dense audit as a plan (:func:`emtraj.audit.dense.audit_trajectory`).

The trajectory is a CSV file with a ``t`` column [s] and ``<joint>.q`` columns [rad or m] for
every planned joint, optionally ``<joint>.qd`` and ``<joint>.qdd`` (read by
:func:`emtraj.io.sampled.read_trajectory_columns`). The audit needs q, q̇, q̈ and the jerk
q⃛ (the current rate dI/dt and the voltage's L·dI/dt, eq. 7, depend on it); what the file does
not give comes from an interpolant of what it gives, exact at the samples:

- q, q̇, q̈ given: q⃛ from the quintic Hermite interpolant through all three
  (:meth:`scipy.interpolate.BPoly.from_derivatives`);
- q, q̇ given: q̈ and q⃛ from the quintic interpolating spline of q̇
  (:func:`scipy.interpolate.make_interp_spline`, degree 5, C4);
- q only: q̇, q̈ and q⃛ from the quintic interpolating spline of q.

The splines take not-a-knot end conditions: they impose nothing at the ends (a log need not
start or stop at rest), unlike natural (q⃛ = 0) or clamped (q̇ = 0) ones. The audit runs on the
file's own times (where the given quantities are the file's values) and on a uniform grid of
:data:`~emtraj.audit.dense.AUDIT_POINTS` times between them, and every peak between those
samples is refined on the interpolant (:mod:`emtraj.audit.peaks`): what the file means between
its rows is the interpolant, and the verdict is for every instant of it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import BPoly, CubicHermiteSpline, make_interp_spline

from ..audit.dense import AUDIT_POINTS, Audit, audit_trajectory
from ..constraints import DEFAULT_CONSTRAINTS, Constraint
from ..errors import TaskError
from ..model.motors import MotorParameters
from ..model.robot import Robot
from ..model.signals import Signals, evaluate_signals
from .sampled import read_trajectory_columns

__all__ = ["AuditedTrajectory", "SampledTrajectory", "audit_csv", "read_sampled_trajectory"]

#: The degree of the interpolating splines; it needs this many samples plus one.
SPLINE_DEGREE = 5

_QUANTITIES = ("q", "qd", "qdd", "qddd")


@dataclass(frozen=True, eq=False)
class SampledTrajectory:
    """A trajectory given by samples, with q, q̇, q̈, q⃛ at any time in [0, T_f]."""

    joint_names: tuple[str, ...]
    times: np.ndarray
    """The samples' times [s], shifted to start at 0."""
    source: str
    given: tuple[str, ...]
    """The quantities read from the samples (``"q"``, ``"qd"``, ``"qdd"``)."""
    derived: tuple[str, ...]
    """The quantities taken from the interpolant."""
    method: str
    """How the derived quantities were obtained, for reports."""
    evaluator: Callable[[np.ndarray], tuple[np.ndarray, ...]]
    shift: float = 0.0
    """The time [s] of the first sample in the file (subtracted from every time)."""

    @property
    def duration(self) -> float:
        """T_f [s]: the time from the first to the last sample."""
        return float(self.times[-1])

    def evaluate(self, t) -> dict[str, np.ndarray]:
        """``t`` and q, q̇, q̈, q⃛ at times t [s] in [0, T_f], each (len(t), n_joints)."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        return dict(zip(("t", *_QUANTITIES), (t, *self.evaluator(t)), strict=True))

    def audit_times(self) -> np.ndarray:
        """The samples' times and :data:`~emtraj.audit.dense.AUDIT_POINTS` uniform times [s]."""
        return np.union1d(self.times, np.linspace(0.0, self.duration, AUDIT_POINTS))

    def describe(self) -> str:
        """One line: what came from the file and what from the interpolant."""
        given, derived = ", ".join(self.given), ", ".join(self.derived)
        return f"from the file: {given}; from the interpolant: {derived} ({self.method})"


def read_sampled_trajectory(path: str | Path, robot: Robot) -> SampledTrajectory:
    """Read a trajectory CSV for ``robot`` and interpolate what it lacks (module docstring).

    Raises:
        TrajectoryFileError: A file that :func:`~emtraj.io.sampled.read_trajectory_columns`
            refuses: a column naming a joint the robot lacks, a missing joint, a cell that is
            not a finite number, times that do not increase strictly, fewer than two samples.
        TaskError: qdd columns without qd, too few samples for the spline.
    """
    t, given = read_trajectory_columns(path, robot)
    where = str(path)
    if "qdd" in given and "qd" not in given:
        raise TaskError(f"{where}: qdd columns without qd columns; give qd too, or only q")
    shift = float(t[0])
    t = t - shift
    names = tuple(robot.joint_names)
    have = tuple(k for k in ("q", "qd", "qdd") if k in given)
    if "qdd" in given:
        polys = [BPoly.from_derivatives(
            t, np.column_stack([given["q"][:, j], given["qd"][:, j], given["qdd"][:, j]]))
            for j in range(len(names))]
        rates = [[p.derivative(k) if k else p for k in range(4)] for p in polys]

        def evaluate(x: np.ndarray) -> tuple[np.ndarray, ...]:
            return tuple(np.column_stack([r[k](x) for r in rates]) for k in range(4))

        method = "quintic Hermite interpolant of q, qd, qdd"
    else:
        base = "qd" if "qd" in given else "q"
        order = _QUANTITIES.index(base)
        if t.size <= SPLINE_DEGREE:
            raise TaskError(
                f"{where}: {t.size} samples of {base} only; the degree-{SPLINE_DEGREE} "
                f"interpolating spline needs at least {SPLINE_DEGREE + 1} (or give qd and qdd)"
            )
        spline = make_interp_spline(t, given[base], k=SPLINE_DEGREE, axis=0)
        parts = [spline.derivative(k) if k else spline for k in range(4 - order)]
        position = (None if base == "q" else
                    CubicHermiteSpline(t, given["q"], given["qd"], axis=0))

        def evaluate(x: np.ndarray) -> tuple[np.ndarray, ...]:
            derived = [part(x) for part in parts]
            if position is None:
                return tuple(derived)
            return (position(x), *derived)

        method = f"quintic not-a-knot interpolating spline of {base}"
        if position is not None:
            method += "; q between samples from the cubic Hermite interpolant of q, qd"
    derived = tuple(k for k in _QUANTITIES if k not in have)
    return SampledTrajectory(joint_names=names, times=t, source=where, given=have,
                             derived=derived, method=method, evaluator=evaluate, shift=shift)


def audit_csv(
    robot: Robot, path: str | Path, motors: MotorParameters | None = None,
) -> AuditedTrajectory:
    """Read a trajectory CSV and audit it against the robot's motors (μ = 1 for the cost)."""
    trajectory = read_sampled_trajectory(path, robot)
    motors = motors if motors is not None else robot.motor_parameters
    audit = audit_trajectory(robot, trajectory, motors, mu=1.0)
    return AuditedTrajectory(robot=robot, trajectory=trajectory, audit=audit, motors=motors)


@dataclass(frozen=True, eq=False)
class AuditedTrajectory:
    """A sampled trajectory with its audit, shaped as the plots read an :class:`emtraj.Solution`
    (robot, motors, audit, constraints, duration, cost, ``evaluate`` returning the signals of
    eqs. 5 and 7), so that ``emtraj audit --plot`` draws the same figures as a plan.
    """

    robot: Robot
    trajectory: SampledTrajectory
    audit: Audit
    motors: MotorParameters
    constraints: tuple[Constraint, ...] = DEFAULT_CONSTRAINTS
    mu: float = 1.0
    spline_kind: str = "sampled"
    """Shown in the figure's title in place of a plan's spline family."""

    @property
    def duration(self) -> float:
        """T_f [s]."""
        return self.trajectory.duration

    @property
    def cost(self) -> float:
        """J of eq. (12) [s] by the audit (μ = 1: the duration)."""
        return self.audit.cost

    @property
    def segments(self) -> int:
        """The sample intervals (a plan's segment count, in the figure's title)."""
        return len(self.trajectory.times) - 1

    @property
    def knots(self) -> np.ndarray:
        """The first and last sample's times [s] (no interior knots are drawn)."""
        return np.array([0.0, self.duration])

    @property
    def control_points(self) -> np.ndarray:
        """The first and last positions [rad or m], drawn as the plan's control points are."""
        return self.trajectory.evaluate(self.knots)["q"]

    def evaluate(self, t) -> Signals:
        """Kinematics and the signals of eqs. (5), (7) at times t [s]."""
        k = self.trajectory.evaluate(t)
        return evaluate_signals(self.robot, self.motors, k["t"], k["q"], k["qd"], k["qdd"],
                                k["qddd"])

    def plot(self, path: str | Path, kind: str = "solution") -> None:
        """Save the figure of :meth:`emtraj.Solution.plot` for this trajectory."""
        from .plots import plot_binding, plot_solution  # matplotlib is optional

        (plot_binding if kind == "binding" else plot_solution)(self, path)  # type: ignore[arg-type]
