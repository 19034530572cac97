"""The simple baseline: a jerk-limited profile per joint under constant limits (issue 10).

What a user writes without emtraj: per joint, constant speed, acceleration and jerk limits taken
at their worst over the workspace, the fastest rest-to-rest double-S profile over the joint's
distance under them (Biagiotti & Melchiorri, *Trajectory Planning for Automatic Machines and
Robots*, 2008, sec. 3.4), and every profile stretched in time to the slowest joint's duration.
These are the "commonly adopted constant limits" the paper's introduction criticises; on a
speed-bound move (a long base swing) they are nonetheless hard to beat, since the profile
cruises at the motor-speed limit.

Each profile is piecewise cubic in time and C2 (jerk steps between ±j and 0), and time scaling
keeps that, so the synchronised profile *is* a member of the C2 quintic B-spline family
(:class:`~emtraj.splines.bspline.BSplineFamily`) whose breakpoints are the joints' phase switches:
:func:`as_bspline` gives it exactly, and :func:`constant_limit_solution` audits it densely under
the motor model like any plan. The adaptive planner (:mod:`emtraj.planning.adaptive`) offers it as a
candidate at μ = 1, so that its plan is never slower than this baseline when the baseline
passes the audit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..audit.dense import audit_spline
from ..constraints import Constraint
from ..errors import TaskError
from ..model import dynamics
from ..model.friction import FrictionModel
from ..model.motors import MotorParameters, reflected_inertia
from ..model.robot import Robot
from ..splines.bspline import BSplineFamily
from .solution import Solution, SolverStats

__all__ = ["ConstantLimits", "JerkLimitedProfile", "as_bspline", "constant_limit_solution",
           "constant_limits", "double_s_phases", "jerk_limited_profile"]

#: Configurations drawn (uniformly within the joint limits, ±π where a joint has none) to take
#: the worst joint inertia and gravity torque over the workspace.
CONFIGURATIONS = 2000

#: Phase switches of the joints closer than this [normalised time] share one breakpoint of the
#: B-spline (the audit checks the B-spline, whatever this merges).
MERGE_FRACTION = 1e-7

#: The phases' jerk signs of a rest-to-rest double-S profile: +j, 0, −j, 0 (cruise), −j, 0, +j.
PHASE_JERKS = (1.0, 0.0, -1.0, 0.0, -1.0, 0.0, 1.0)

#: The status a constant-limit plan reports in :class:`~emtraj.SolverStats`.
BASELINE_STATUS = "Constant_Limit_Profile"


@dataclass(frozen=True)
class ConstantLimits:
    """Per joint constant limits [rad/s, rad/s², rad/s³ or m/s, m/s², m/s³]."""

    speed: np.ndarray
    """q̄̇_m / N, the motor-speed limit at the joint."""
    acceleration: np.ndarray
    """(K·Ī·N·η − max |G| − F_c − F_v·q̄̇) / max(M_jj + J_m·N²): what the peak current leaves
    for acceleration at the worst inertia and gravity torque."""
    jerk: np.ndarray
    """N·η·K·dĪ / max(M_jj + J_m·N²): the current-rate limit (eq. 14e) at the worst inertia."""


def constant_limits(robot: Robot, motors: MotorParameters, configurations: int = CONFIGURATIONS,
                    seed: int = 0) -> ConstantLimits:
    """The constant limits of every joint, at the worst over ``configurations`` random
    configurations within the joint limits (a deterministic draw for a given ``seed``).

    Coupling (the off-diagonal inertia, Coriolis torques), the voltage and the RMS current are
    neglected, as such tables usually do; the audit of the profile checks them all.

    Raises:
        TaskError: A joint whose peak torque does not cover its worst gravity torque and
            friction (no constant acceleration limit exists).
    """
    lower = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
    upper = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
    rng = np.random.default_rng(seed)
    data = robot.model.createData()
    # the links' joint inertia without the robot's own rotors, then the motors' J_m·N²
    own_armature = np.asarray(reflected_inertia(robot.motor_parameters), dtype=float)
    inertia = np.zeros(robot.dof)
    gravity = np.zeros(robot.dof)
    for q in rng.uniform(lower, upper, size=(configurations, robot.dof)):
        config = dynamics.configuration_from_angles(robot.model, q)
        inertia = np.maximum(inertia, np.diag(pin.crba(robot.model, data, config)))
        gravity = np.maximum(gravity, np.abs(pin.computeGeneralizedGravity(
            robot.model, data, config)))
    inertia = inertia - own_armature + np.asarray(reflected_inertia(motors), dtype=float)
    gain = motors.gear_ratio * motors.gear_efficiency * motors.torque_constant
    speed = np.asarray(motors.max_motor_speed / motors.gear_ratio, dtype=float)
    torque = gain * motors.current_limit
    left = (torque - gravity - np.asarray(robot.coulomb_friction)
            - np.asarray(robot.viscous_friction) * speed)
    if np.any(left <= 0.0):
        j = int(np.argmin(left))
        raise TaskError(f"joint '{robot.joint_names[j]}': its peak torque K·Ī·N·η "
                        f"({torque[j]:.4g} N·m) does not cover its worst gravity torque and "
                        "friction; no constant acceleration limit exists")
    return ConstantLimits(speed, left / inertia,
                          np.asarray(gain * motors.current_rate_limit / inertia, dtype=float))


def double_s_phases(h: float, v: float, a: float, j: float) -> tuple[float, float, float]:
    """(T_j, T_a, T_v) [s] of the fastest rest-to-rest double-S profile over ``h`` >= 0 under
    speed ``v``, acceleration ``a`` and jerk ``j`` (Biagiotti & Melchiorri, sec. 3.4): jerk
    phases of T_j, an acceleration phase of T_a (its jerk phases included), a cruise of T_v.
    """
    if h <= 0:
        return 0.0, 0.0, 0.0
    if v * j >= a * a:  # the acceleration limit is reached
        tj, ta = a / j, a / j + v / a
    else:
        tj = math.sqrt(v / j)
        ta = 2 * tj
    tv = h / v - ta
    if tv >= 0:
        return tj, ta, tv
    # no cruise: the speed limit is not reached
    if h >= 2 * a**3 / j**2:
        tj = a / j
        ta = (a * a / j + math.sqrt(a**4 / j**2 + 4 * h * a)) / (2 * a)
    else:
        tj = (h / (2 * j)) ** (1 / 3)
        ta = 2 * tj
    return tj, ta, 0.0


@dataclass(frozen=True)
class JerkLimitedProfile:
    """Synchronised double-S profiles from ``start`` to ``goal`` [rad or m].

    Joint i runs its own fastest profile, of duration T_i, slowed by λ_i = T_i / T to the
    slowest joint's T: q_i(t) = start_i + σ_i f_i(λ_i t), σ_i the sign of its move.
    """

    start: np.ndarray
    goal: np.ndarray
    duration: float
    """T [s], the slowest joint's T_i."""
    phase_starts: np.ndarray
    """(n_joints, 8): each joint's phase boundaries [s] on its own time axis (0 .. T_i)."""
    phase_states: np.ndarray
    """(n_joints, 8, 3): distance, speed and acceleration at those boundaries."""
    jerks: np.ndarray
    """(n_joints, 7): each phase's jerk [unit/s³] on the joint's own time axis."""

    @property
    def breakpoints(self) -> np.ndarray:
        """The phase switches of every moving joint in normalised time [0, 1] (sorted, those
        closer than :data:`MERGE_FRACTION` merged).
        """
        own = self.phase_starts[:, -1]
        fractions = [0.0, 1.0]
        for starts, total in zip(self.phase_starts, own, strict=True):
            if total > 0.0:
                fractions.extend((starts[1:-1] / total).tolist())
        s = np.unique(np.clip(fractions, 0.0, 1.0))
        keep = np.concatenate([[True], np.diff(s) > MERGE_FRACTION])
        s = s[keep]
        s[-1] = 1.0
        return s

    @property
    def pacing_switches(self) -> np.ndarray:
        """The interior phase switches [normalised time] of the joints whose own profile lasts
        T: those that set the duration, run at their limits, not stretched (sorted).
        """
        out: list[float] = []
        for starts in self.phase_starts:
            if starts[-1] >= self.duration * (1 - 1e-12):
                out.extend((starts[1:-1] / starts[-1]).tolist())
        s = np.unique(np.asarray(out, dtype=float))
        return s[(s > 0.0) & (s < 1.0)]

    def evaluate(self, t: Sequence[float] | np.ndarray, order: int = 0) -> np.ndarray:
        """The ``order``-th time derivative (0 .. 3) at times ``t`` [s]: (n_times, n_joints)."""
        times = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        out = np.zeros((times.size, self.start.size))
        sign = np.sign(self.goal - self.start)
        for i in range(self.start.size):
            starts, states, jerks = self.phase_starts[i], self.phase_states[i], self.jerks[i]
            own = starts[-1]
            if own <= 0.0:
                continue
            lam = own / self.duration
            x = lam * times
            k = np.clip(np.searchsorted(starts, x, side="right") - 1, 0, 6)
            d = x - starts[k]
            p, v, a, jk = states[k, 0], states[k, 1], states[k, 2], jerks[k]
            value = (p + v * d + a * d**2 / 2 + jk * d**3 / 6, v + a * d + jk * d**2 / 2,
                     a + jk * d, jk)[order]
            out[:, i] = sign[i] * value * lam**order
        if order == 0:
            out += self.start
        return out


def jerk_limited_profile(start: np.ndarray, goal: np.ndarray, limits: ConstantLimits
                         ) -> JerkLimitedProfile:
    """The synchronised double-S profiles of a move under ``limits`` (module docstring)."""
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    n = start.size
    phase_starts = np.zeros((n, 8))
    phase_states = np.zeros((n, 8, 3))
    jerks = np.zeros((n, 7))
    for i in range(n):
        h = abs(float(goal[i] - start[i]))
        j = float(limits.jerk[i])
        tj, ta, tv = double_s_phases(h, float(limits.speed[i]), float(limits.acceleration[i]), j)
        durations = (tj, ta - 2 * tj, tj, tv, tj, ta - 2 * tj, tj)
        jerks[i] = j * np.asarray(PHASE_JERKS)
        for k, d in enumerate(durations):
            p, v, a = phase_states[i, k]
            jk = jerks[i, k]
            phase_states[i, k + 1] = (p + v * d + a * d**2 / 2 + jk * d**3 / 6,
                                      v + a * d + jk * d**2 / 2, a + jk * d)
            phase_starts[i, k + 1] = phase_starts[i, k] + d
        reached = phase_states[i, -1, 0]
        if reached > 0.0:  # the profile ends at h to rounding: scale that rounding away
            phase_states[i] *= h / reached
            jerks[i] *= h / reached
    duration = float(phase_starts[:, -1].max())
    if not duration > 0.0:
        raise TaskError("start and goal are the same configuration: there is no move to time")
    return JerkLimitedProfile(start, goal, duration, phase_starts, phase_states, jerks)


def as_bspline(profile: JerkLimitedProfile, degree: int = 5) -> tuple[BSplineFamily, np.ndarray]:
    """The C2 B-spline of ``degree`` (>= 3) on the profile's breakpoints, and its waypoints
    (start, free control points, goal) [rad or m]: the profile itself, exactly to rounding
    where no phase switches were merged.

    Each control point is the de Boor–Fix dual functional of the profile (de Boor, *A
    Practical Guide to Splines*, ch. IX): c_k = Σ_r (−1)^(p−r) ψ_k^(p−r)(τ*) f^(r)(τ*) / p!, with
    ψ_k(x) = Π_{m=1..p} (u_{k+m} − x), taken at the middle τ* of the longest span of B_k's
    support: local and exact for a member of the family, where a least-squares fit of
    positions loses the jerk on spans of a few μs to rounding.
    """
    family = BSplineFamily(degree, profile.breakpoints, 2)
    p, u, n = family.degree, family.knot_vector, family.n_control
    scale = profile.duration ** np.arange(4)  # d^r/dτ^r = T^r d^r/dt^r
    control = np.zeros((n, profile.start.size))
    for k in range(n):
        support = u[k:k + p + 2]
        widest = int(np.argmax(np.diff(support)))
        at = 0.5 * (support[widest] + support[widest + 1])
        # ψ_k in powers of (x − τ*): its derivatives at τ* without cancellation
        psi = np.polynomial.Polynomial.fromroots(u[k + 1:k + p + 1] - at) * (-1) ** p
        for r in range(min(p, 3) + 1):  # the profile is cubic: f^(r) = 0 for r > 3
            derivative = profile.evaluate([at * profile.duration], r)[0] * scale[r]
            control[k] += (-1) ** (p - r) * psi.deriv(p - r)(0.0) * derivative
    control /= math.factorial(p)
    return family, np.vstack([profile.start, control[3:n - 3], profile.goal])


def constant_limit_solution(
    robot: Robot, profile: JerkLimitedProfile, mu: float, motors: MotorParameters,
    constraints: Sequence[Constraint], friction: FrictionModel, points_per_span: int,
    min_points: int, solver: str = "ipopt",
) -> Solution:
    """A profile (:func:`jerk_limited_profile`) as a :class:`~emtraj.Solution` on its B-spline
    (:func:`as_bspline`), audited densely under ``friction`` like a plan at ``mu`` whose
    optimiser grid had ``points_per_span`` intervals per span and at least ``min_points``
    points; it may fail the audit (``solution.feasible``): the caller decides.
    """
    family, waypoints = as_bspline(profile)
    duration = profile.duration
    points = family.segments * max(points_per_span, -(-min_points // family.segments)) + 1
    audit, _, _ = audit_spline(robot, family, waypoints, duration, points, motors, constraints,
                               mu=mu, friction=friction)
    stats = SolverStats(solver=solver, status=BASELINE_STATUS, iterations=0, solve_time=0.0,
                        build_time=0.0, starts=0, grid_points=points)
    return Solution(
        robot=robot, spline_kind=family.kind, knot_fractions=family.knot_fractions.copy(),
        waypoints=waypoints, duration=duration, cost=audit.cost, mu=mu, motors=motors,
        audit=audit, stats=stats, energy=audit.energy, constraints=tuple(constraints),
        family=family,
    )
