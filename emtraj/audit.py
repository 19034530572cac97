"""The dense audit: every constraint of eq. (14) re-checked after the solve.

The optimiser imposes the constraints on its grid only. The audit evaluates them on a grid at
least 20 times finer, plus, in closed form, at every extremum of the polynomial position and
velocity of each segment (the roots of q̇ and q̈), and integrates the RMS current and the energy
term of eq. (12) on that grid. A plan is feasible when every ratio to its limit is at most
1 + :data:`FEASIBILITY_TOLERANCE`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .constraints import DEFAULT_CONSTRAINTS, Constraint, Samples
from .motors import MotorParameters
from .robot import Robot
from .splines import Spline, left_of_knots
from .trajectory import TrajectorySamples, evaluate_signals

#: A ratio to a limit up to 1 + this counts as within the limit (the optimiser's tolerance on
#: its own grid is 1e-8; the rest is what the grid cannot see between its points).
FEASIBILITY_TOLERANCE = 1e-3

#: The audit grid is at least this many times finer than the optimiser's.
AUDIT_DENSITY = 20


@dataclass(frozen=True)
class LimitCheck:
    """The worst ratio of one joint's quantity to its limit over the move."""

    constraint: str
    equation: str
    joint: str
    ratio: float
    """max |quantity / limit| over the audit grid [-]."""
    time: float
    """When it is reached [s] (T_f for quantities over the whole move)."""
    over_the_move: bool = False
    """True for a quantity of the whole move (the RMS current), not of one instant."""

    @property
    def violated(self) -> bool:
        return self.ratio > 1.0 + FEASIBILITY_TOLERANCE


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

    @property
    def feasible(self) -> bool:
        return not any(c.violated for c in self.checks)

    @property
    def violations(self) -> tuple[LimitCheck, ...]:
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


def audit_grid(spline: Spline, waypoints: np.ndarray, optimiser_points: int) -> np.ndarray:
    """Normalised times τ in [0, 1]: uniform, AUDIT_DENSITY× the optimiser's, plus both sides of
    every knot and every root of p' and p'' inside each segment (the exact extrema of q and q̇)."""
    n_uniform = AUDIT_DENSITY * max(optimiser_points - 1, 1) + 1
    taus = [np.linspace(0.0, 1.0, n_uniform), spline.knot_fractions, left_of_knots(spline)]
    coefficients = np.asarray(spline.coefficients(waypoints))  # (segments, degree + 1, n_joints)
    knots = spline.knot_fractions
    for i, (a, b) in enumerate(zip(knots[:-1], knots[1:], strict=True)):
        for j in range(coefficients.shape[2]):
            poly = np.polynomial.Polynomial(coefficients[i, :, j])
            for derivative in (1, 2):
                roots = poly.deriv(derivative).roots()
                real = roots[np.abs(roots.imag) < 1e-9].real
                inside = real[(real >= 0.0) & (real <= b - a)]
                taus.append(a + inside)
    return np.unique(np.clip(np.concatenate(taus), 0.0, 1.0))


def trapezoid_weights(tau: np.ndarray) -> np.ndarray:
    """Weights of the trapezoidal rule on sorted points of [0, 1] (they sum to 1)."""
    h = np.diff(tau)
    w = np.zeros_like(tau)
    w[:-1] += h / 2
    w[1:] += h / 2
    return w


def audit_trajectory(
    robot: Robot,
    motors: MotorParameters,
    spline: Spline,
    waypoints: np.ndarray,
    duration: float,
    mu: float,
    optimiser_points: int,
    constraints: tuple[Constraint, ...] = DEFAULT_CONSTRAINTS,
) -> tuple[Audit, TrajectorySamples]:
    """Check every constraint on the dense grid; return the audit and the dense samples."""
    tau = audit_grid(spline, waypoints, optimiser_points)
    t = tau * duration
    kinematics = [spline.evaluate(waypoints, duration, t, k) for k in range(4)]
    dense = evaluate_signals(robot, motors, t, *kinematics)
    samples = Samples(
        duration=duration, q=dense.q.T, qd=dense.qd.T, qdd=dense.qdd.T, qddd=dense.qddd.T,
        torque=dense.torque.T, current=dense.current.T, current_rate=dense.current_rate.T,
        voltage=dense.voltage.T, weights=trapezoid_weights(tau),
        lower=np.asarray(robot.lower), upper=np.asarray(robot.upper), motors=motors,
    )
    checks = []
    for c in constraints:
        ratio = np.abs(np.asarray(c.ratio(samples), dtype=float))
        for j in np.flatnonzero(c.applies_to(samples)):
            k = int(np.argmax(ratio[j]))
            checks.append(LimitCheck(
                constraint=c.name, equation=c.equation, joint=robot.joint_names[j],
                ratio=float(ratio[j, k]), time=float(duration if c.over_the_move else t[k]),
                over_the_move=c.over_the_move,
            ))
    power = (samples.voltage * samples.current) / samples.per_joint(
        np.asarray(motors.voltage_limit) * np.asarray(motors.current_limit)
    )
    energy = float(duration * np.sum(samples.mean(power**2)))
    cost = mu * duration + (1.0 - mu) * energy
    return Audit(checks=tuple(checks), n_points=len(tau), cost=cost, energy=energy), dense
