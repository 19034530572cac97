"""A planned trajectory: stored as the paper stores it, by its knots and control points only
(sec. V), and evaluated exactly at any time.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .motors import MotorParameters, motor_current, motor_current_rate, motor_voltage
from .splines import Spline, make_spline

if TYPE_CHECKING:
    from .audit import Audit
    from .robot import Robot


@dataclass(frozen=True)
class TrajectorySamples:
    """Every signal of a trajectory at times ``t`` [s]; each array is ``(len(t), n_joints)``."""

    t: np.ndarray
    """Times [s], shape (n_samples,)."""
    q: np.ndarray
    """Joint positions [rad or m]."""
    qd: np.ndarray
    """Joint velocities [rad/s or m/s]."""
    qdd: np.ndarray
    """Joint accelerations [rad/s² or m/s²]."""
    qddd: np.ndarray
    """Joint jerks [rad/s³ or m/s³]."""
    torque: np.ndarray
    """Joint torques Γ [N·m or N], eq. (5)."""
    current: np.ndarray
    """Motor currents I [A], eq. (7b)."""
    current_rate: np.ndarray
    """dI/dt [A/s]."""
    voltage: np.ndarray
    """Motor voltages U [V], eq. (7a)."""


def evaluate_signals(
    robot: Robot, motors: MotorParameters, t: np.ndarray, q, qd, qdd, qddd
) -> TrajectorySamples:
    """Torque, current, current rate and voltage along given joint kinematics (rows = samples)."""
    q, qd, qdd, qddd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd, qddd))
    mapped = robot.joint_torque_rate_function.map(q.shape[0])
    tau, tau_rate = (np.asarray(x).T for x in mapped(q.T, qd.T, qdd.T, qddd.T))
    current = motor_current(motors, tau)
    current_rate = motor_current_rate(motors, tau_rate)
    voltage = motor_voltage(motors, current, current_rate, qd)
    return TrajectorySamples(
        t=np.asarray(t, dtype=float), q=q, qd=qd, qdd=qdd, qddd=qddd, torque=tau,
        current=current, current_rate=current_rate, voltage=voltage,
    )


@dataclass(frozen=True, eq=False)
class SolverStats:
    """How the optimiser got to a solution."""

    solver: str
    """``"ipopt"`` or ``"sqp"`` (CasADi's sqpmethod)."""
    status: str
    iterations: int
    solve_time: float
    """Wall time [s] of the solver runs that produced this plan (every start, refinement and
    segment count searched)."""
    build_time: float
    """Wall time [s] spent building NLPs and solvers for it (0 when they were already built)."""
    starts: int
    """Starting guesses tried."""
    grid_points: int
    """Points of the optimiser's time grid."""
    refinements: int = 0
    """How often the grid was refined after a failed dense audit."""
    segments_tried: int = 1
    """How many segment counts the planner searched (the times above cover them all)."""


@dataclass(frozen=True, eq=False)
class Solution:
    """An optimal point-to-point trajectory and its certificate.

    The trajectory is a spline of ``spline_kind`` with ``segments`` segments, through
    ``waypoints`` (start, free control points, goal) at knot fractions ``knot_fractions`` of the
    transfer time ``duration`` (eq. 15). :attr:`audit` holds the worst ratio to every limit on a
    dense grid; a returned Solution is always feasible by that audit.
    """

    robot: Robot
    spline_kind: str
    knot_fractions: np.ndarray
    waypoints: np.ndarray
    """(n_waypoints, n_joints) [rad or m]: start, free control points, goal."""
    duration: float
    """T_f [s], the transfer time."""
    cost: float
    """J of eq. (12) [s], re-integrated on the audit grid."""
    mu: float
    """μ of eq. (12): 1 is minimum time."""
    motors: MotorParameters
    """The motor data the plan was made for."""
    audit: Audit
    stats: SolverStats
    energy: float = 0.0
    """∫ Σ (U I / (Ū Ī))² dt [s], the electrical term of eq. (12) on the audit grid."""
    metadata: dict[str, Any] = field(default_factory=dict)

    @functools.cached_property
    def spline(self) -> Spline:
        return make_spline(self.spline_kind, len(self.knot_fractions) - 1, self.knot_fractions)

    @property
    def segments(self) -> int:
        """l, the number of spline segments."""
        return len(self.knot_fractions) - 1

    @property
    def start(self) -> np.ndarray:
        return self.waypoints[0]

    @property
    def goal(self) -> np.ndarray:
        return self.waypoints[-1]

    @property
    def knots(self) -> np.ndarray:
        """Knot times t_0 = 0 < … < t_l = T_f [s]."""
        return self.spline.knots(self.duration)

    @property
    def control_points(self) -> np.ndarray:
        """(l + 1, n_joints): the spline's value at every knot [rad or m] (Fig. 3)."""
        return self.spline.control_points(self.waypoints)

    @property
    def feasible(self) -> bool:
        return self.audit.feasible

    def evaluate(self, t) -> TrajectorySamples:
        """Every signal at times t [s] (scalar or array); the goal is held after T_f."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k = [self.spline.evaluate(self.waypoints, self.duration, t, d) for d in range(4)]
        return evaluate_signals(self.robot, self.motors, t, *k)

    def sample(self, rate_hz: float = 200.0) -> TrajectorySamples:
        """Samples at a controller rate [Hz] (the paper's ran at 200 Hz); the last one at T_f."""
        if not rate_hz > 0:
            raise ValueError(f"rate must be > 0 Hz, got {rate_hz}")
        n = int(np.floor(self.duration * rate_hz + 1e-9))
        t = np.arange(n + 1) / rate_hz
        if t[-1] < self.duration - 1e-12:
            t = np.append(t, self.duration)
        else:
            t[-1] = self.duration
        return self.evaluate(t)

    def to_csv(self, path, rate_hz: float = 200.0):
        """Write :meth:`sample` at ``rate_hz`` [Hz] as CSV; see :func:`emtraj.export.write_csv`."""
        from .export import write_csv

        return write_csv(self, path, rate_hz)

    def to_json(self, path):
        """Save the plan as JSON; see :func:`emtraj.export.write_json` and ``load_solution``."""
        from .export import write_json

        return write_json(self, path)

    def plot(self, path=None, kind: str = "solution"):
        """A matplotlib Figure: ``"solution"`` (position, velocity, current and voltage of every
        joint against their limits, as the paper's Figs. 5–8) or ``"binding"`` (the ratio to
        every limit over time); saved to ``path`` (.png, .svg, ...) when given."""
        from .plots import plot_binding, plot_solution

        plotters = {"solution": plot_solution, "binding": plot_binding}
        if kind not in plotters:
            raise ValueError(f"unknown plot kind {kind!r}; expected 'solution' or 'binding'")
        return plotters[kind](self, path)
