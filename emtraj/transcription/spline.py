"""The spline transcription of section III: built once, solved for many tasks.

Decision variables: the transfer time T_f [s] and the free control points of every joint's
spline (eq. 15). Parameters (:class:`~emtraj.ocp.ParameterLayout`): start and goal
configurations, the weight μ of eq. (12), and every drive field (gear ratio, rotor inertia,
electrical data and limits), for motor-sizing studies without rebuilding.

With knots t_k = T·s_k the spline is q(t) = p(t/T), where p is linear in the control points and
does not depend on T, so q⁽ᵏ⁾ at the grid is a constant matrix times the control points divided by
T^k: the NLP evaluates the splines exactly, and only the dynamics are nonlinear. The constraints
hold on the grid of :func:`~emtraj.splines.grids.spline_grid`, the electrical term of eq. (12) is
integrated with its Simpson weights; on a B-spline family the motor-speed limit may also hold on
the control points of p'(τ) where the audit found it exceeded between grid points (its
:class:`~emtraj.transcription.hull.SpeedHull`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from scipy.sparse import csc_matrix, diags

from ..constraints import DEFAULT_CONSTRAINTS, Constraint, MotorSpeed
from ..errors import SolverOptionError
from ..model.motors import MotorParameters
from ..model.robot import Robot
from ..model.signals import assemble_signals
from ..ocp import (
    DURATION_BOUNDS,
    OnProblem,
    OptimalControlProblem,
    RowBlock,
    RowBuilder,
    Task,
    electrical_energy,
    objective,
    tightened,
)
from ..ocp.options import (
    WARM_START_OPTIONS,
    check_solver,
    derivative_mode,
    merged,
    options_key,
    spline_nlpsol_options,
)
from ..splines.bspline import BSplineFamily
from ..splines.grids import spline_grid
from ..splines.polynomial import SPLINE_KINDS, Spline
from ..support import interrupt
from ..support.threads import limit_solver_threads
from .deadline import VALUE_SETTLED, Settled
from .hull import HullBasis, SpeedHull
from .pointwise import point_functions, pointwise_derivatives
from .structured import structured_derivatives

#: The relative step of :meth:`SplineTranscription.movable_rows` [-].
MOVABLE_STEP = 1e-6

#: A row's derivative per unit relative change of a variable [-] at or below which
#: :meth:`SplineTranscription.movable_rows` takes it for round-off: the rows fixed by eq. (13)
#: at t = T_f have derivatives of 1e-14 from sums of basis values, which a difference of
#: :data:`MOVABLE_STEP` does not see at all; a limit that binds moves by 1e-3 or more.
MOVABLE_DERIVATIVE = 1e-9


@dataclass(frozen=True)
class RawResult:
    """What one solver run returned, before the audit."""

    duration: float
    """T_f [s]."""
    free_points: np.ndarray
    """The free control points (n_free, n_joints) [rad or m]."""
    cost: float
    """J [s] of eq. (12) on the optimiser's grid."""
    success: bool
    status: str
    iterations: int
    solve_time: float
    """Wall time [s] of the run."""
    start_index: int = 0
    x: np.ndarray | None = None
    """The decision vector [T_f, free points (joint-major)] at the solution."""
    lam_g: np.ndarray | None = None
    """The solver's multipliers of the constraint rows g at the solution (for
    :func:`emtraj.audit.binding.binding_spans`, and a warm start)."""
    lam_x: np.ndarray | None = None
    """The solver's multipliers of the bounds on x at the solution (for a warm start)."""
    g: np.ndarray | None = None
    """The constraint rows' values at the solution."""
    bounds: tuple[np.ndarray, np.ndarray] | None = None
    """The rows' bounds (lbg, ubg) as solved, tightened ones included."""


class SplineTranscription(OnProblem):
    """The NLP of eqs. (12)–(15) for one problem, spline family and grid.

    Build it once; :meth:`solve` it for any start, goal, μ and motor data.
    """

    def __init__(
        self, ocp: OptimalControlProblem, spline: Spline, intervals_per_segment: int = 8,
        extra_points: Sequence[float] = (), speed_hull: SpeedHull | None = None,
    ):
        """Build the NLP.

        Args:
            ocp: The problem to transcribe.
            spline: The spline family (kind, segments, knot fractions).
            intervals_per_segment: Equal grid intervals on each segment (an even number).
            extra_points: Further grid points in normalised time [0, 1], where an audit found a
                limit exceeded between grid points; they constrain but carry no quadrature
                weight.
            speed_hull: Where the motor-speed limit (eq. 14b) bounds the control points of
                p'(τ) instead of the grid points (:mod:`emtraj.transcription.hull`; a
                B-spline family whose audit found that limit exceeded between grid points).
        """
        started = time.perf_counter()
        self.ocp = ocp
        self.spline = spline
        self.intervals_per_segment = int(intervals_per_segment)
        self.extra_points = tuple(float(e) for e in extra_points)
        self.speed_hull = SpeedHull.checked(
            speed_hull, ocp.robot.dof, isinstance(spline, BSplineFamily),
            any(isinstance(c, MotorSpeed) for c in ocp.constraints))
        self._hull_basis = (HullBasis.of(spline)
                            if self.speed_hull and isinstance(spline, BSplineFamily) else None)
        self.tau, self.weights = spline_grid(spline, self.intervals_per_segment, self.extra_points)
        self.bases = [self.spline.basis(self.tau, k) for k in range(4)]
        self.layout = ocp.layout(ends_as_parameters=True)
        self._build()
        self._solvers: dict[tuple[str, str, str, bool], ca.Function] = {}
        self._stop = Settled(1 + self.n_free, self._nlp["g"].shape[0])
        self._g_function: ca.Function | None = None
        self._pointwise: dict[str, ca.Function] | None = None
        self.build_time = time.perf_counter() - started
        """Seconds spent building the NLP and its solvers' derivatives."""

    # -- what it transcribes ---------------------------------------------------------------------

    @property
    def n_points(self) -> int:
        """Number of grid points where the constraints are imposed."""
        return len(self.tau)

    @property
    def n_free(self) -> int:
        """Number of free control-point values (every joint)."""
        return self.spline.n_free * self.robot.dof

    @property
    def nlp(self) -> dict[str, ca.MX]:
        """The NLP as CasADi's ``nlpsol`` takes it: ``x``, ``p``, ``f`` and ``g``."""
        return dict(self._nlp)

    @property
    def blocks(self) -> tuple[RowBlock, ...]:
        """The row blocks of g, one per constraint family and joint."""
        return tuple(self._blocks)

    # -- building --------------------------------------------------------------------------------

    def _build(self) -> None:
        n, n_wp = self.robot.dof, self.spline.n_waypoints
        duration = ca.MX.sym("T")
        free = ca.MX.sym("theta", self.spline.n_free * n)
        p = self.layout.symbols()
        assert p.start is not None and p.goal is not None  # ends_as_parameters

        # control points (n_waypoints, n): start, free interior points, goal (eq. 13a)
        interior = [ca.reshape(free, self.spline.n_free, n)] if self.spline.n_free else []
        waypoints = ca.vertcat(p.start.T, *interior, p.goal.T)
        assert waypoints.shape == (n_wp, n)
        # joint-major (n, n_points), the layout of the mapped per-point electromechanics
        # the spline's derivatives in normalised time, joint-major (n, n_points) each
        unscaled = [ca.mtimes(_basis_matrix(self.bases[k], self.spline), waypoints).T
                    for k in range(4)]
        q, qd, qdd, qddd = (unscaled[k] / duration**k for k in range(4))
        # the links' torque and its rate at every point; the rotors' J_m·N² (parameters), the
        # friction (and its envelope) and the electrical model are added outside, in _outer
        dynamics = self.robot.link_torque_rate_function.map(self.n_points, "serial")
        signals: list[ca.MX] = list(dynamics(q, qd, qdd, qddd))
        kinematics = [q, qd, qdd, qddd]
        energy, rows = self._outer(duration, kinematics, signals, p.motors)
        self._waypoints = waypoints
        hull = RowBuilder()
        self._hull_rows(hull, duration, p.motors)
        self._hull_g = hull.g() if hull.blocks else None  # alone: cheap to differentiate
        self._hull_rows(rows, duration, p.motors)
        cost = objective(p.mu, duration, energy)

        self._x = ca.vertcat(duration, free)
        self._p = p.vector
        self._nlp = {"x": self._x, "p": self._p, "f": cost, "g": ca.densify(rows.g())}
        self._lbg, self._ubg = rows.bounds()
        self._blocks = rows.blocks
        for block in self._blocks:
            if block.kind == "grid" and block.constraint == MotorSpeed.name:
                # where the hull holds them, the grid rows stay (one row per point and block,
                # for the pointwise derivatives) but unbounded, else a cruise at the limit
                # makes them and the hull rows active together, linearly dependent, and
                # IPOPT's steps blow up (Panda base swing, 20 spans: dual infeasibility 1e8
                # in 12 iterations)
                held = block.first + np.flatnonzero(self.speed_hull.covers(block.joint,
                                                                           self.tau))
                self._lbg[held] = -np.inf
                self._ubg[held] = np.inf
        self._kinematics = ca.vertcat(*kinematics)
        self._symbols = (duration, kinematics, p)
        # u_k = (T_f, y_k) at every point, for the pointwise derivatives
        self._point_inputs = ca.vertcat(ca.repmat(duration, 1, self.n_points), *unscaled)

    def _outer(
        self, duration: Any, kinematics: Sequence[Any], signals: Sequence[Any],
        motors: MotorParameters, tau: Any = None, weights: Any = None,
    ) -> tuple[Any, RowBuilder]:
        """The electrical term E of eq. (12) and the constraint rows of eq. (14) from the
        joint-major kinematics and the links' torque and torque rate (the rotors' reflected
        inertia and the friction envelope are added here), on this NLP's grid and quadrature
        or on the points ``tau`` with ``weights`` given.
        """
        q, qd, qdd, qddd = kinematics
        link_torque, link_torque_rate = signals
        grid = assemble_signals(
            self.robot.friction, self.robot.coulomb_friction, motors,
            self.tau if tau is None else tau,
            q.T, qd.T, qdd.T, qddd.T, link_torque.T, link_torque_rate.T,
        )
        samples = self.ocp.samples(grid, duration, self.weights if weights is None else weights,
                                   motors)
        rows = RowBuilder()
        # a B-spline NLP states its limits over the move as means (pointwise derivatives)
        rows.add_constraints(self.constraints, samples, "grid",
                             means=isinstance(self.spline, BSplineFamily))
        return electrical_energy(samples), rows

    def _hull_rows(self, rows: RowBuilder, duration: Any, motors: MotorParameters) -> None:
        """The motor-speed limit (eq. 14b) on the control points d_k of p'(τ) where
        :attr:`speed_hull` says (:mod:`emtraj.transcription.hull`): N·d_k / (T_f q̄̇_m) in
        [−1, 1], one block per joint, linear in the waypoints over T_f.
        """
        if self._hull_basis is None:
            return
        scale = motors.gear_ratio / motors.max_motor_speed
        for j in self.speed_hull.joints:
            matrix, _ = self.speed_hull.rows(self._hull_basis, j)
            if not matrix.shape[0]:
                continue
            d = ca.mtimes(ca.DM(matrix), self._waypoints[:, j])
            rows.add(d * scale[j] / duration, -1.0, 1.0, "hull", constraint=MotorSpeed.name,
                     joint=j)

    def hull_tau(self, joint: int) -> np.ndarray:
        """Normalised times of a joint's speed-hull rows: their control points' Greville
        abscissae (empty without a hull there).
        """
        if self._hull_basis is None:
            return np.zeros(0)
        return self.speed_hull.rows(self._hull_basis, joint)[1]

    def row_times(self, duration: float) -> dict[Any, np.ndarray]:
        """The times [s] of the rows of each block kind with one row per point, and of each
        joint's hull rows under ``("hull", joint)`` (for
        :func:`emtraj.audit.binding.binding_spans`).
        """
        times: dict[Any, np.ndarray] = {"grid": self.tau * duration}
        for j in self.speed_hull.joints:
            times[("hull", j)] = self.hull_tau(j) * duration
        return times

    def movable_rows(self, task: Task, motors: MotorParameters | None, x: np.ndarray,
                     *, difference: bool = False) -> np.ndarray:
        """Per row of g, whether a decision variable moves it at ``x`` = [T_f, free points]:
        a row of the pointwise Jacobian with a non-zero entry, when this NLP has those
        derivatives (one evaluation), else (or with ``difference``) a one-sided difference in
        every variable (one evaluation of g per variable: 3 s on the Panda at 35 spans). The
        rows fixed by eq. (13), such as the position at t = 0 and T_f, do not change at all,
        bit for bit, and their derivatives are exactly 0.
        """
        p = self.parameters(task, motors)
        x = np.asarray(x, dtype=float)
        if self._pointwise is not None and not difference:
            jac = self._pointwise["jac_g"](x, p)[1].sparse().tocsc()
            # a row's change per unit relative change of each variable (rows are ratios)
            jac = (jac @ diags(np.maximum(1.0, np.abs(x)))).tocsr()
            jac.data[np.abs(jac.data) <= MOVABLE_DERIVATIVE] = 0.0
            jac.eliminate_zeros()
            return np.diff(jac.indptr) > 0
        base = np.asarray(self._g(x, p)).ravel()
        moved = np.zeros(len(base), dtype=bool)
        for i in range(len(x)):
            step = x.copy()
            step[i] += MOVABLE_STEP * max(1.0, abs(x[i]))
            moved |= np.asarray(self._g(step, p)).ravel() != base
        return moved

    def derivative_functions(self) -> dict[str, ca.Function]:
        """The structured ``hess_lag`` and ``jac_g`` of this NLP
        (:mod:`emtraj.transcription.structured`).
        """
        duration, kinematics, p = self._symbols

        def outer(signals: Sequence[ca.MX]) -> tuple[ca.MX, ca.MX]:
            energy, rows = self._outer(duration, kinematics, signals, p.motors)
            self._hull_rows(rows, duration, p.motors)
            return objective(p.mu, duration, energy), rows.g()

        return structured_derivatives(self.robot, self._x, self._p, self._kinematics, outer)

    @property
    def pointwise_available(self) -> bool:
        """Whether :meth:`pointwise_functions` applies: a family whose control points act
        locally (a B-spline) and every row one grid point's (every grid block has one row per
        point) or a quadrature sum of one value per point (a limit over the whole move whose
        row is a mean, :attr:`~emtraj.constraints.Constraint.quadrature_row`: the RMS current
        squared), but for the speed hull's rows after them.
        """
        grid = [b for b in self._blocks if b.kind == "grid"]
        return (self.spline.kind not in SPLINE_KINDS
                and all(c.quadrature_row for c in self.constraints if c.over_the_move)
                and all(b.last - b.first == self.n_points or self._summed(b) for b in grid)
                and all(b.kind == "hull" for b in self._blocks[len(grid):]))

    def _summed(self, block: RowBlock) -> bool:
        """Whether a grid block is one quadrature sum over the move (see
        :attr:`pointwise_available`).
        """
        return (block.last - block.first == 1 and isinstance(self.spline, BSplineFamily)
                and any(c.name == block.constraint and c.over_the_move and c.quadrature_row
                        for c in self.constraints))

    def pointwise_functions(self) -> dict[str, ca.Function]:
        """The pointwise ``hess_lag`` and ``jac_g`` of this NLP
        (:mod:`emtraj.transcription.pointwise`), built on first use and kept for every solver
        of it.
        """
        if not self.pointwise_available:
            raise SolverOptionError("derivatives='pointwise' needs a B-spline family whose "
                                    "limits over the whole move are means; use 'auto'")
        if self._pointwise is None:
            _, _, p = self._symbols
            robot = self.robot

            def one_point(duration: ca.MX, kinematics: list[ca.MX]) -> tuple[ca.MX, ca.MX]:
                # one grid point with a unit quadrature weight (no row reads its time)
                signals: list[ca.MX] = list(robot.link_torque_rate_function(*kinematics))
                energy, rows = self._outer(duration, kinematics, signals, p.motors,
                                           np.array([0.5]), np.array([1.0]))
                return energy, rows.g()

            point_jac, point_hess, m = point_functions(self.ocp, p.vector, p.mu, one_point)
            summed = [self._summed(b) for b in self._blocks if b.kind == "grid"]
            assert len(summed) == m, "one point row per grid block"
            assert (m - sum(summed)) * self.n_points + sum(summed) + sum(
                self.hull_tau(j).size for j in self.speed_hull.joints
            ) == self._nlp["g"].shape[0], "the grid blocks' rows, then the hull's"
            functions = pointwise_derivatives(self._x, self._p, self._point_inputs,
                                              self.weights, point_jac, point_hess, m,
                                              self._hull_g, summed)
            self._check_pointwise(functions["jac_g"])
            self._pointwise = functions
        return self._pointwise

    def _check_pointwise(self, jac_g: ca.Function) -> None:
        """Raise SolverOptionError unless the pointwise rows are the NLP's at a random point: a
        user's constraint whose rows at a grid point read other points (a difference, a
        filter) has one row per point too, but its rows are not one point's.
        """
        rng = np.random.default_rng(0)
        robot = self.robot
        lower = np.where(np.isfinite(robot.lower), robot.lower, -1.0)
        upper = np.where(np.isfinite(robot.upper), robot.upper, 1.0)
        start, goal = rng.uniform(lower, upper, (2, robot.dof))
        p = self.parameters(Task(start, goal, 0.5))
        x = np.concatenate([[1.0], rng.uniform(np.repeat(lower, self.spline.n_free),
                                               np.repeat(upper, self.spline.n_free))])
        mine = np.asarray(jac_g(x, p)[0]).ravel()
        nlp = np.asarray(self._g(x, p)).ravel()
        if not np.allclose(mine, nlp, rtol=1e-9, atol=1e-12 * max(1.0, np.max(np.abs(nlp)))):
            raise SolverOptionError(
                "derivatives='pointwise': a constraint's rows at a grid point read other grid "
                "points; use derivatives='auto' or 'casadi'")

    def _g(self, x: np.ndarray, p: np.ndarray) -> ca.DM:
        """g(x, p), the NLP's rows (its function built on first use)."""
        if self._g_function is None:
            self._g_function = ca.Function("emtraj_g", [self._x, self._p], [self._nlp["g"]])
        return self._g_function(x, p)

    def _fallback_derivatives(self) -> dict[str, ca.Function]:
        """What ``derivatives="auto"`` gives an NLP whose rows are not pointwise."""
        mode = derivative_mode("auto", "ipopt", self.robot.dof)
        return self.derivative_functions() if mode == "structured" else {}

    # -- solving ---------------------------------------------------------------------------------

    def solver(
        self, method: str = "ipopt", *, derivatives: str = "auto",
        options: Mapping[str, Any] | None = None, warm: bool = False,
    ) -> ca.Function:
        """The CasADi solver for this NLP (built on first use, then kept).

        Args:
            method: ``"ipopt"`` or ``"sqp"`` (CasADi's sqpmethod).
            derivatives: ``"pointwise"`` (:meth:`pointwise_functions`), ``"structured"``,
                ``"casadi"`` or ``"auto"`` (:func:`~emtraj.ocp.options.derivative_mode`).
            options: CasADi ``nlpsol`` options merged over emtraj's defaults
                (:mod:`emtraj.ocp.options`).
            warm: IPOPT started from a primal and dual point
                (:data:`~emtraj.ocp.options.WARM_START_OPTIONS`; the caller's options win).
        """
        mode = derivative_mode(derivatives, check_solver(method), self.robot.dof,
                               pointwise=self.pointwise_available)
        warm = warm and method == "ipopt"
        key = (method, mode, options_key(options), warm)
        if key not in self._solvers:
            started = time.perf_counter()
            if warm:
                options = merged({"ipopt": WARM_START_OPTIONS}, options)
            plugin, nlp_options = spline_nlpsol_options(
                method, self.robot.dof, mode, options,
                banded=self.spline.kind not in SPLINE_KINDS)
            if mode == "structured":
                nlp_options.update(self.derivative_functions())
            elif mode == "pointwise":
                try:
                    nlp_options.update(self.pointwise_functions())
                except SolverOptionError:
                    if derivatives == "pointwise":
                        raise
                    # "auto": a user's constraint that couples grid points
                    nlp_options.update(self._fallback_derivatives())
            if method == "ipopt":
                nlp_options["iteration_callback"] = self._stop
            limit_solver_threads()
            self._solvers[key] = ca.nlpsol(f"emtraj_{method}", plugin, self._nlp, nlp_options)
            self.build_time += time.perf_counter() - started
        return self._solvers[key]

    def parameters(self, task: Task, motors: MotorParameters | None = None) -> np.ndarray:
        """The parameter vector of a task and motor data (the robot's by default)."""
        return self.layout.pack(task, motors or self.robot.motor_parameters)

    def bounds(
        self, backoff: dict[tuple[str, int], float] | None = None,
        row_scale: np.ndarray | None = None,
        duration_bounds: tuple[float, float] | None = None,
    ) -> dict[str, np.ndarray]:
        """``lbx``, ``ubx``, ``lbg``, ``ubg``: T_f within its bounds, the free control points
        within the joint stops (eq. 14a), every constraint row tightened by ``backoff`` (per
        constraint and joint) and by ``row_scale`` (per row of g, factors <= 1; see
        :func:`emtraj.ocp.rows.local_tightening`); ``duration_bounds`` [s] replace the
        problem's bounds on T_f for this solve.
        """
        size = 1 + self.n_free
        lbx, ubx = np.full(size, -np.inf), np.full(size, np.inf)
        lbx[0], ubx[0] = duration_bounds or self.duration_bounds
        n_free = self.spline.n_free
        for j in range(self.robot.dof):
            lbx[1 + j * n_free:1 + (j + 1) * n_free] = self.robot.lower[j]
            ubx[1 + j * n_free:1 + (j + 1) * n_free] = self.robot.upper[j]
        lbg, ubg = tightened(self._blocks, self._lbg, self._ubg, backoff or {})
        if row_scale is not None:
            lbg, ubg = lbg * row_scale, ubg * row_scale
        return {"lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}

    def solve(
        self,
        task: Task,
        initial_duration: float,
        initial_free_points: np.ndarray,
        *,
        method: str = "ipopt",
        motors: MotorParameters | None = None,
        start_index: int = 0,
        backoff: dict[tuple[str, int], float] | None = None,
        derivatives: str = "auto",
        solver_options: Mapping[str, Any] | None = None,
        row_scale: np.ndarray | None = None,
        duration_bounds: tuple[float, float] | None = None,
        multipliers: tuple[np.ndarray, np.ndarray] | None = None,
        deadline: float | None = None,
        settle: float | None = None,
        rise: float = 0.0,
    ) -> RawResult:
        """Run the solver once from one starting guess.

        ``backoff`` maps (constraint name, joint index) to a factor <= 1 that tightens that
        constraint's bounds on the grid, after an audit found it exceeded between grid points;
        ``row_scale`` and ``duration_bounds`` as in :meth:`bounds`; ``multipliers``
        (``lam_x``, ``lam_g``) start IPOPT from that dual point too (``solver(warm=True)``);
        IPOPT stops at ``deadline`` (:func:`time.perf_counter`, s; status
        ``User_Requested_Stop``, :mod:`~emtraj.transcription.deadline`). With ``settle`` (a
        relative tolerance), the run also ends (status :data:`VALUE_SETTLED`) once T (μ = 1) or J
        has stayed within it over the last 10 iterations, at most ``rise`` (relative) above its
        value at the start (0: at or below it; a re-solve after a tightening, whose value must rise
        a little, takes :data:`~emtraj.transcription.deadline.REPAIR_RISE`), at an iterate feasible
        to 1e-6 (:class:`~emtraj.transcription.deadline.Settled`).
        """
        warm = multipliers is not None and method == "ipopt"
        solver = self.solver(method, derivatives=derivatives, options=solver_options, warm=warm)
        free = np.asarray(initial_free_points, float).ravel(order="F")
        x0 = np.concatenate([[initial_duration], free])
        bounds = self.bounds(backoff, row_scale, duration_bounds)
        duals: dict[str, np.ndarray] = {}
        if warm:
            assert multipliers is not None
            duals = {"lam_x0": multipliers[0], "lam_g0": multipliers[1]}
        started = time.perf_counter()
        self._stop.arm(None if settle is None else "x0" if task.mu >= 1.0 else "f",
                       bounds["lbx"], bounds["ubx"], bounds["lbg"], bounds["ubg"],
                       rtol=settle, rise=rise)
        self._stop.at = math.inf if deadline is None else deadline
        try:
            out = solver(x0=x0, p=self.parameters(task, motors), **bounds, **duals)
        finally:
            self._stop.at = math.inf
            interrupt.check()  # CasADi ends the solve on SIGINT/SIGTERM but swallows it
        elapsed = time.perf_counter() - started
        try:
            stats = solver.stats()
        except RuntimeError:  # sqpmethod can fail to report after a failed QP
            stats = {"success": False, "return_status": "solver_error", "iter_count": -1}
        x = np.asarray(out["x"]).ravel()
        return RawResult(
            duration=float(x[0]),
            free_points=x[1:].reshape((self.spline.n_free, self.robot.dof), order="F"),
            cost=float(out["f"]),
            success=bool(stats.get("success", False)),
            status=(VALUE_SETTLED if self._stop.stopped
                    else str(stats.get("return_status", ""))),
            iterations=int(stats.get("iter_count", -1)),
            solve_time=elapsed,
            start_index=start_index,
            x=x, lam_g=np.asarray(out["lam_g"]).ravel(),
            lam_x=np.asarray(out["lam_x"]).ravel(),
            g=np.asarray(out["g"]).ravel(),
            bounds=(bounds["lbg"], bounds["ubg"]),
        )


class TrajectoryProblem(SplineTranscription):
    """The spline transcription built from a robot directly (the former constructor)."""

    def __init__(
        self, robot: Robot, spline: Spline, intervals_per_segment: int = 8,
        extra_points: Sequence[float] = (),
        constraints: Sequence[Constraint] = DEFAULT_CONSTRAINTS,
        duration_bounds: tuple[float, float] = DURATION_BOUNDS,
    ):
        """Build the NLP of ``OptimalControlProblem(robot, constraints, duration_bounds)``."""
        super().__init__(
            OptimalControlProblem(robot, tuple(constraints), duration_bounds), spline,
            intervals_per_segment, extra_points,
        )


def _basis_matrix(basis: np.ndarray, spline: Spline) -> ca.DM:
    """The basis matrix as CasADi takes it: sparse for a family whose control points act
    locally (a B-spline: each grid point sees degree + 1 of them, so the Jacobian and Hessian
    are banded and IPOPT's factorisation stays cheap as spans are added), dense for the paper's
    interpolating families (each segment depends on every waypoint; kept bit for bit).
    """
    if spline.kind in SPLINE_KINDS:
        return ca.DM(basis)
    return ca.DM(csc_matrix(basis))
