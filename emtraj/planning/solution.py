"""A planned trajectory: stored as the paper stores it, by its knots and control points only
(sec. V), and evaluated exactly at any time.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..audit.binding import BindingSpan
from ..audit.dense import Audit
from ..constraints import DEFAULT_CONSTRAINTS, Constraint
from ..errors import TaskError
from ..model.motors import MotorParameters
from ..model.robot import Robot
from ..model.signals import Signals, TrajectorySamples, evaluate_signals
from ..splines.grids import audit_grid
from ..splines.polynomial import Spline, make_spline
from ..support.memory import check_samples

if TYPE_CHECKING:  # annotations only: matplotlib is optional; .gap imports this module
    from matplotlib.figure import Figure

    from .gap import OptimalityGap

__all__ = ["Solution", "SolverStats", "Signals", "TrajectorySamples"]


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
    """How many segment counts (or adaptive refinement levels) the planner solved (the times
    above cover them all)."""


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
    constraints: tuple[Constraint, ...] = DEFAULT_CONSTRAINTS
    """The constraint objects the plan was made and audited with (the figures show them)."""
    binding: tuple[BindingSpan, ...] = ()
    """The limits that set the plan: every constraint family, joint and time span active with a
    non-zero multiplier at the optimiser's solution (:mod:`emtraj.audit.binding`); empty when the
    solver gave no multipliers."""
    family: Spline | None = None
    """The spline family itself when ``spline_kind`` and ``knot_fractions`` do not determine it
    (the adaptive planner's :class:`~emtraj.splines.bspline.BSplineFamily`: degree and
    continuities);
    None for the paper's families."""

    @functools.cached_property
    def spline(self) -> Spline:
        """The spline family of the plan."""
        if self.family is not None:
            return self.family
        return make_spline(self.spline_kind, len(self.knot_fractions) - 1, self.knot_fractions)

    @property
    def segments(self) -> int:
        """l, the number of spline segments."""
        return len(self.knot_fractions) - 1

    @property
    def start(self) -> np.ndarray:
        """q(0) [rad or m]."""
        return self.waypoints[0]

    @property
    def goal(self) -> np.ndarray:
        """q(T_f) [rad or m]."""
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
        """True when the dense audit found every limit kept."""
        return self.audit.feasible

    def evaluate(self, t: Any) -> Signals:
        """Every signal at times t [s] (scalar or array); the goal is held after T_f."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k = [self.spline.evaluate(self.waypoints, self.duration, t, d) for d in range(4)]
        return evaluate_signals(self.robot, self.motors, t, *k)

    def audit_times(self) -> np.ndarray:
        """The times [s] of the dense audit (:func:`~emtraj.splines.grids.audit_grid`)."""
        return audit_grid(self.spline, self.waypoints, self.stats.grid_points) * self.duration

    def sample(self, rate_hz: float = 200.0) -> Signals:
        """Samples at a controller rate [Hz] (the paper's ran at 200 Hz); the last one at T_f.

        A request whose samples would not fit in memory
        (:func:`emtraj.support.memory.check_samples`) is
        refused before anything is allocated.
        """
        if not rate_hz > 0:
            raise TaskError(f"rate must be > 0 Hz, got {rate_hz}")
        check_samples(self.duration, rate_hz, self.robot.dof, f"sample(rate_hz={rate_hz:g})")
        n = int(np.floor(self.duration * rate_hz + 1e-9))
        t = np.arange(n + 1) / rate_hz
        if t[-1] < self.duration - 1e-12:
            t = np.append(t, self.duration)
        else:
            t[-1] = self.duration
        return self.evaluate(t)

    # The façade methods below import their modules when called: emtraj.io reads Solution
    # files and emtraj.planning.gap solves the reference (both import this module), and
    # emtraj.io.plots needs the optional matplotlib (emtraj.layers.ALLOWED_UPWARD).

    def optimality_gap(self, **options: Any) -> OptimalityGap:
        """How far T_f (μ = 1) or J (μ < 1) is from the fine-mesh optimum of the same task,
        warm-started from this plan; see :func:`emtraj.planning.gap.optimality_gap` for ``options``.

        Raises:
            OptimalityGapError: The reference failed (the plan itself stands).
        """
        from .gap import optimality_gap  # façade: emtraj.planning.gap imports this module

        return optimality_gap(self, **options)

    def to_csv(self, path: str | os.PathLike, rate_hz: float = 200.0) -> Path:
        """Write :meth:`sample` at ``rate_hz`` [Hz] as CSV; see :func:`emtraj.io.write_csv`."""
        from ..io import write_csv  # façade: emtraj.io imports this module

        return write_csv(self, path, rate_hz)

    def to_json(self, path: str | os.PathLike) -> Path:
        """Save the plan as JSON; see :func:`emtraj.io.write_json` and ``load_solution``."""
        from ..io import write_json  # façade: emtraj.io imports this module

        return write_json(self, path)

    def plot(self, path: str | os.PathLike | None = None, kind: str = "solution") -> Figure:
        """A matplotlib Figure: ``"solution"`` (position, velocity, current and voltage of every
        joint against their limits, as the paper's Figs. 5–8) or ``"binding"`` (the ratio to
        every limit over time); saved to ``path`` (.png, .svg, ...) when given.
        """
        from ..io.plots import plot_binding, plot_solution  # façade: matplotlib is optional

        plotters = {"solution": plot_solution, "binding": plot_binding}
        if kind not in plotters:
            raise TaskError(f"unknown plot kind {kind!r}; expected 'solution' or 'binding'")
        return plotters[kind](self, path)
