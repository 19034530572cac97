"""The dense audit: every constraint of eq. (14) re-checked on a trajectory, after the solve.

The optimiser imposes the constraints on its grid only. :func:`audit_trajectory` evaluates them on
any sampled trajectory: for a plan, on a grid at least 20 times finer plus, in closed form, every
extremum of the polynomial position and velocity of each segment
(:func:`~emtraj.splines.grids.audit_grid`); for any other trajectory (a TOPP-RA result, a
reference), on its samples or on a uniform grid. It integrates the RMS current and the energy term
of eq. (12) with the trapezoidal rule. A trajectory is feasible when every ratio to its limit is at
most 1 + :data:`FEASIBILITY_TOLERANCE`.

The audit always evaluates the **exact** friction model (:mod:`emtraj.model.friction`), whatever
model the plan was made with: F_c·sign(q̇) while moving, every value in [−F_c, F_c] at rest (t = 0,
T_f, a stop), so the current and voltage are checked at both extremes there. The current step of a
friction flip at a velocity reversal is excluded from dI/dt (eqs. 14d, 14e); the audit lists every
reversal (:class:`FrictionFlip`) with its step and the time the drive needs for it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..constraints import DEFAULT_CONSTRAINTS, Constraint, Samples
from ..constraints.base import FEASIBILITY_TOLERANCE
from ..errors import TaskError
from ..model.friction import EXACT, REST_TOLERANCE, FrictionModel
from ..model.motors import MotorParameters
from ..model.robot import Robot
from ..model.signals import Signals, evaluate_signals
from ..ocp import electrical_energy, objective
from ..splines.grids import audit_grid, trapezoid_weights
from ..splines.polynomial import Spline
from .peaks import refined_peaks

#: Uniform audit points of a trajectory that names no audit times of its own.
AUDIT_POINTS = 2001

#: The kinematic signals an audit reads from a trajectory's samples.
KINEMATICS = ("q", "qd", "qdd", "qddd")

#: Kinematics at any times t [s] (n,): [q, q̇, q̈, q⃛], each (n, n_joints); what the audit
#: refines the peaks between its samples on (:mod:`.peaks`).
KinematicsAt = Callable[[np.ndarray], Sequence[np.ndarray]]


@dataclass(frozen=True)
class LimitCheck:
    """The worst ratio of one joint's quantity to its limit over the move."""

    constraint: str
    """The constraint's :attr:`~emtraj.constraints.Constraint.name`."""
    equation: str
    joint: str
    ratio: float
    """max |quantity / limit| over the audit grid [-]."""
    time: float
    """When it is reached [s] (T_f for quantities over the whole move)."""
    over_the_move: bool = False
    """True for a quantity of the whole move (the RMS current), not of one instant."""
    tolerance: float = FEASIBILITY_TOLERANCE
    """The ratio may exceed 1 by this much [-] (the constraint's
    :attr:`~emtraj.constraints.Constraint.tolerance`: 1e-9 for the position, eq. 14a)."""

    @property
    def violated(self) -> bool:
        """True when the ratio exceeds 1 + :attr:`tolerance`."""
        return self.ratio > 1.0 + self.tolerance


@dataclass(frozen=True)
class FrictionFlip:
    """A velocity reversal of one joint: the exact Coulomb friction flips by 2·F_c there.

    The current step is excluded from the current rate (eq. 14e) and from L·dI/dt in the
    voltage (eq. 14d); this says what it asks of the drive.
    """

    joint: str
    time: float
    """When q̇ changes sign [s] (a sample at rest, else interpolated between two samples)."""
    delta_current: float
    """ΔI = 2·F_c / (N·η·K) [A], the current step."""
    flip_time: float
    """The shortest time [s] the drive can make the step in: max(L·ΔI / headroom, ΔI / dĪ_A),
    the headroom being Ū less the voltage the step starts from (inf without headroom)."""
    voltage_headroom: float
    """Ū − |U| [V] in the direction of the step, at the reversal."""


@dataclass(frozen=True)
class Audit:
    """The worst ratio to every limit, per constraint and joint, on the dense grid."""

    checks: tuple[LimitCheck, ...]
    n_points: int
    """Points of the audit grid."""
    cost: float
    """J of eq. (12) [s] integrated on the audit grid."""
    energy: float
    """The electrical term ∫ Σ (U I / (Ū Ī))² dt [s] on the audit grid."""
    flips: tuple[FrictionFlip, ...] = ()
    """Every interior velocity reversal, in time order: the friction flips excluded from
    eqs. (14d, 14e) (exact friction model)."""

    @property
    def feasible(self) -> bool:
        """True when no limit is exceeded."""
        return not any(c.violated for c in self.checks)

    @property
    def violations(self) -> tuple[LimitCheck, ...]:
        """The exceeded limits, largest ratio first."""
        return tuple(sorted((c for c in self.checks if c.violated), key=lambda c: -c.ratio))

    def worst(self, constraint: str | None = None) -> LimitCheck:
        """The largest ratio overall, or of one constraint family."""
        checks = [c for c in self.checks if constraint is None or c.constraint == constraint]
        if not checks:
            raise KeyError(constraint)
        return max(checks, key=lambda c: c.ratio)

    def worst_by_constraint(self) -> dict[str, LimitCheck]:
        """The binding joint of every constraint family, in the order of eq. (14)."""
        out: dict[str, LimitCheck] = {}
        for c in self.checks:
            if c.constraint not in out or c.ratio > out[c.constraint].ratio:
                out[c.constraint] = c
        return out


@dataclass(frozen=True)
class ConstraintRatios:
    """One constraint family's |ratio to limit| on a grid."""

    constraint: Constraint
    ratio: np.ndarray
    """|quantity / limit| [-], (n_times, n_joints), or (1, n_joints) over the move."""
    applies: np.ndarray
    """Which joints the constraint binds, (n_joints,) of bool."""


def constraint_ratios(
    samples: Samples, constraints: Sequence[Constraint]
) -> list[ConstraintRatios]:
    """Every constraint family's |ratio| at NumPy samples, in the order of ``constraints``."""
    return [
        ConstraintRatios(c, np.abs(np.asarray(c.ratio(samples), dtype=float)),
                         np.asarray(c.applies_to(samples), dtype=bool))
        for c in constraints
    ]


def _field(source: Any, name: str) -> Any:
    if isinstance(source, Mapping):
        if name not in source:
            raise TaskError(f"the trajectory samples have no '{name}'")
        return source[name]
    if not hasattr(source, name):
        raise TaskError(f"the trajectory samples have no '{name}'")
    return getattr(source, name)


def _kinematics_of(sampled: Any) -> list[np.ndarray]:
    """q, q̇, q̈, q⃛ of samples (a mapping or an object with those fields), as 2-D arrays."""
    return [np.atleast_2d(np.asarray(_field(sampled, k), dtype=float)) for k in KINEMATICS]


def sampled_kinematics(trajectory: Any, times: Any = None, points: int = AUDIT_POINTS):
    """(t, q, q̇, q̈, q⃛) of a trajectory: its own samples, or ``trajectory.evaluate`` at
    ``times`` [s], else at its ``audit_times()``, else at ``points`` uniform times.
    """
    if hasattr(trajectory, "evaluate") and hasattr(trajectory, "duration"):
        if times is None:
            audit_times = getattr(trajectory, "audit_times", None)
            times = (audit_times() if callable(audit_times)
                     else np.linspace(0.0, float(trajectory.duration), int(points)))
        t = np.asarray(times, dtype=float)
        sampled = trajectory.evaluate(t)
    else:
        sampled = trajectory
        t = np.asarray(_field(sampled, "t"), dtype=float)
    kinematics = _kinematics_of(sampled)
    if t.ndim != 1 or len(t) < 2 or not np.all(np.diff(t) >= 0) or not t[-1] > t[0]:
        raise TaskError("the trajectory's times must be at least two increasing times [s]")
    for name, values in zip(KINEMATICS, kinematics, strict=True):
        if values.shape[0] != len(t):
            raise TaskError(
                f"the trajectory's '{name}' has {values.shape[0]} rows for {len(t)} times; "
                "expected one row per time and one column per joint"
            )
    return t, kinematics


def spline_evaluator(spline: Spline, waypoints: np.ndarray, duration: float) -> KinematicsAt:
    """q, q̇, q̈, q⃛ of a spline plan (control points ``waypoints``, T_f ``duration`` [s]) at
    any times: what the audit of a plan refines its peaks on.
    """
    def kinematics(t: np.ndarray) -> list[np.ndarray]:
        return [spline.evaluate(waypoints, duration, t, k) for k in range(len(KINEMATICS))]
    return kinematics


def trajectory_evaluator(trajectory: Any) -> KinematicsAt | None:
    """The analytic kinematics of a time-indexed trajectory: a plan's spline, else its
    ``evaluate(t)``; None for samples.
    """
    spline, waypoints = getattr(trajectory, "spline", None), getattr(trajectory, "waypoints", None)
    if isinstance(spline, Spline) and waypoints is not None:
        return spline_evaluator(spline, np.asarray(waypoints), float(trajectory.duration))
    if not (hasattr(trajectory, "evaluate") and hasattr(trajectory, "duration")):
        return None

    def kinematics(t: np.ndarray) -> list[np.ndarray]:
        return _kinematics_of(trajectory.evaluate(t))
    return kinematics


def spline_kinematics(spline: Spline, waypoints: np.ndarray, duration: float,
                      optimiser_points: int) -> dict[str, np.ndarray]:
    """The samples ``t`` [s], q, q̇, q̈ and q⃛ of a spline plan (control points ``waypoints``, T_f
    ``duration`` [s]) on its dense audit grid (:func:`~emtraj.splines.grids.audit_grid` of an
    optimiser grid of ``optimiser_points``), as :func:`audit_trajectory` takes them.
    """
    t = audit_grid(spline, waypoints, optimiser_points) * duration
    return {"t": t} | dict(zip(KINEMATICS, spline_evaluator(spline, waypoints, duration)(t),
                               strict=True))


def audit_spline(
    robot: Robot, spline: Spline, waypoints: np.ndarray, duration: float, optimiser_points: int,
    motors: MotorParameters, constraints: Sequence[Constraint], *, mu: float,
    friction: FrictionModel = EXACT,
) -> tuple[Audit, dict[str, np.ndarray], KinematicsAt]:
    """The audit of a spline plan (control points ``waypoints``, T_f ``duration`` [s]) on its
    dense audit grid, its peaks refined on the spline: what a plan's certificate is; with the
    grid's kinematics and the spline's kinematics at any time (for repairs).
    """
    kinematics = spline_kinematics(spline, waypoints, duration, optimiser_points)
    exact = spline_evaluator(spline, waypoints, duration)
    audit = audit_trajectory(robot, kinematics, motors, constraints, mu=mu, friction=friction,
                             between=exact)
    return audit, kinematics, exact


def _defaults(
    robot: Robot, trajectory: Any, motors: MotorParameters | None,
    constraints: Sequence[Constraint] | None,
) -> tuple[MotorParameters, tuple[Constraint, ...]]:
    motors = motors if motors is not None else getattr(trajectory, "motors", None)
    motors = motors if motors is not None else robot.motor_parameters
    if robot.motors is not None:
        motors = motors.completed(robot.motor_parameters)  # J_m of older motor data
    if constraints is None:
        constraints = getattr(trajectory, "constraints", None) or DEFAULT_CONSTRAINTS
    return motors, tuple(constraints)


def trajectory_samples(
    robot: Robot, trajectory: Any, motors: MotorParameters | None = None, *,
    times: Any = None, points: int = AUDIT_POINTS, friction: FrictionModel = EXACT,
) -> Samples:
    """The signals of a trajectory (eqs. 5, 7) under the exact friction model (or
    ``friction``), with the trapezoidal weights of its times, as the constraint objects read
    them (arguments as :func:`audit_trajectory`).
    """
    motors, _ = _defaults(robot, trajectory, motors, ())
    t, kinematics = sampled_kinematics(trajectory, times, points)
    signals = evaluate_signals(robot, motors, t, *kinematics, friction=friction)
    duration = float(t[-1] - t[0])
    return Samples(
        signals=signals, duration=duration, weights=trapezoid_weights((t - t[0]) / duration),
        lower=np.asarray(robot.lower), upper=np.asarray(robot.upper), motors=motors,
    )


def audit_trajectory(
    robot: Robot,
    trajectory: Any,
    motors: MotorParameters | None = None,
    constraints: Sequence[Constraint] | None = None,
    *,
    mu: float | None = None,
    times: Any = None,
    points: int = AUDIT_POINTS,
    friction: FrictionModel = EXACT,
    between: KinematicsAt | None = None,
    refine: bool = True,
) -> Audit:
    """Check every constraint on a sampled trajectory; the same :class:`Audit` a plan gets.

    Args:
        robot: The robot that moves.
        trajectory: Either samples (a :class:`~emtraj.model.signals.Signals`, a mapping or any
            object with ``t`` [s] and ``q``, ``qd``, ``qdd``, ``qddd`` of shape
            (n_times, n_joints)), or a time-indexed trajectory with ``duration`` [s] and
            ``evaluate(t)`` returning such samples (an :class:`emtraj.Solution`, a reference).
            A Solution is audited on its own dense audit grid, so
            ``audit_trajectory(s.robot, s)`` reproduces ``s.audit``.
        motors: The motor data (default: the trajectory's ``motors``, else the robot's).
        constraints: The constraint objects (default: the trajectory's ``constraints``, else
            eq. 14's).
        mu: μ of eq. (12) for the cost (default: the trajectory's ``mu``, else 1).
        times: Times [s] to evaluate a time-indexed trajectory at.
        points: Uniform times of a time-indexed trajectory without ``audit_times()``.
        friction: The friction model to check under: the exact one (the default, and what
            feasibility means); the smooth one only to compare with plans of the former model.
        between: The trajectory's kinematics at any time, to refine every peak between the
            samples (:mod:`.peaks`; default: a plan's spline or a trajectory's ``evaluate``,
            none for samples): the worst ratios are then those of every instant.
        refine: False: the worst ratios of the samples alone (to compare samplings).

    Returns:
        The worst ratio to every limit per constraint and joint under the exact friction model
        (both friction extremes at rest), J and E of eq. (12) by the trapezoidal rule on the
        samples (friction F_c·sign(q̇)), and every friction flip at a velocity reversal.
        Torques, currents and voltages are computed from the kinematics (eqs. 5, 7), never read
        from the samples.

    Raises:
        TaskError: Samples without the kinematics, or with times that do not increase.
    """
    motors, constraints = _defaults(robot, trajectory, motors, constraints)
    mu = float(mu if mu is not None else getattr(trajectory, "mu", 1.0))
    samples = trajectory_samples(robot, trajectory, motors, times=times, points=points,
                                 friction=friction)
    t = np.asarray(samples.signals.t, dtype=float)
    if between is None and refine:
        between = trajectory_evaluator(trajectory)
    families = constraint_ratios(samples, constraints)
    pointwise = [f for f in families if not f.constraint.over_the_move]
    if between is None or not refine:
        peaks = [(f.ratio.max(axis=0), t[np.argmax(f.ratio, axis=0)]) for f in pointwise]
    else:
        peaks = refined_peaks(t, [f.ratio for f in pointwise],
                              _ratios_at(robot, motors, samples, pointwise, between, friction))
    found = dict(zip((id(f) for f in pointwise), peaks, strict=True))
    checks = []
    for family in families:
        c = family.constraint
        peak, when = found.get(id(family), (family.ratio[0], np.full(family.ratio.shape[1],
                                                                      t[-1])))
        for j in np.flatnonzero(family.applies):
            checks.append(LimitCheck(
                constraint=c.name, equation=c.equation, joint=robot.joint_names[j],
                ratio=float(peak[j]), time=float(when[j]), over_the_move=c.over_the_move,
                tolerance=float(c.tolerance),
            ))
    energy = float(electrical_energy(samples))
    cost = float(objective(mu, samples.duration, energy))
    flips = friction_flips(robot, motors, samples.signals)
    return Audit(checks=tuple(checks), n_points=len(t), cost=cost, energy=energy, flips=flips)


def _ratios_at(robot: Robot, motors: MotorParameters, samples: Samples,
               families: Sequence[ConstraintRatios], between: KinematicsAt,
               friction: FrictionModel) -> Callable[[np.ndarray], list[np.ndarray]]:
    """|ratio| of each pointwise constraint at any times, on the analytic kinematics."""
    def ratios_at(t: np.ndarray) -> list[np.ndarray]:
        signals = evaluate_signals(robot, motors, t, *between(t), friction=friction)
        at = Samples(signals=signals, duration=samples.duration, weights=np.zeros(len(t)),
                     lower=samples.lower, upper=samples.upper, motors=motors)
        return [np.abs(np.asarray(f.constraint.ratio(at), dtype=float)) for f in families]
    return ratios_at


def friction_flips(
    robot: Robot, motors: MotorParameters, signals: Signals
) -> tuple[FrictionFlip, ...]:
    """Every sign change of q̇ inside the move, per joint with F_c > 0, in time order.

    Samples with |q̇| <= :data:`~emtraj.model.friction.REST_TOLERANCE` are at rest; a reversal is two
    moving samples of opposite sign with only samples at rest between them. Its time is the
    middle of the samples at rest between, else the linear interpolation of the root of q̇. The
    step ΔI = 2·F_c/(N·η·K) [A] goes up for a reversal from negative to positive q̇; its voltage
    headroom is Ū − max U (up) or Ū + min U (down) over the samples from the last before to
    the first after, U with either friction extreme
    (:func:`~emtraj.model.signals.assemble_signals`).
    """
    t = np.asarray(signals.t, dtype=float)
    qd = np.asarray(signals.qd, dtype=float)
    u_lo, u_hi = np.asarray(signals.voltage_lo), np.asarray(signals.voltage_hi)
    gear = np.asarray(motors.gear_ratio * motors.gear_efficiency * motors.torque_constant)
    flips: list[FrictionFlip] = []
    for j, name in enumerate(robot.joint_names):
        fc = float(robot.coulomb_friction[j])
        if fc <= 0.0:
            continue
        moving = np.flatnonzero(np.abs(qd[:, j]) > REST_TOLERANCE)
        signs = np.sign(qd[moving, j])
        for a, b in zip(moving[:-1][signs[:-1] != signs[1:]],
                        moving[1:][signs[:-1] != signs[1:]], strict=True):
            if b > a + 1:
                time = float((t[a + 1] + t[b - 1]) / 2)
            else:
                va, vb = qd[a, j], qd[b, j]
                time = float(t[a] + (t[b] - t[a]) * va / (va - vb))
            delta = 2.0 * fc / float(gear[j])
            span = slice(a, b + 1)
            limit = float(np.asarray(motors.voltage_limit)[j])
            rising = qd[b, j] > 0
            if rising:
                headroom = limit - float(max(u_lo[span, j].max(), u_hi[span, j].max()))
            else:
                headroom = limit + float(min(u_lo[span, j].min(), u_hi[span, j].min()))
            inductance = float(np.asarray(motors.inductance)[j])
            by_voltage = (inductance * delta / headroom if headroom > 0
                          else (0.0 if inductance == 0 else math.inf))
            by_rate = delta / float(np.asarray(motors.current_rate_limit)[j])
            flips.append(FrictionFlip(joint=name, time=time, delta_current=delta,
                                      flip_time=max(by_voltage, by_rate),
                                      voltage_headroom=headroom))
    return tuple(sorted(flips, key=lambda f: f.time))
