"""Planning: the strategy over the spline transcription.

Check the task (:mod:`emtraj.ocp`), solve the spline NLP (:mod:`emtraj.transcription.spline`)
from several starts, audit every converged run densely
(:func:`emtraj.audit.dense.audit_trajectory`),
tighten or refine where a limit was exceeded between grid points, and return the best feasible
:class:`~emtraj.Solution`. :class:`Planner` keeps every NLP it builds (one per spline kind,
segments and grid), so that planning many tasks on one robot pays the build once; :func:`plan`
uses one planner per robot.
"""

from __future__ import annotations

import dataclasses
import time
import weakref
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..audit.binding import BindingSpan, binding_spans
from ..audit.dense import (
    Audit,
    audit_trajectory,
    constraint_ratios,
    spline_kinematics,
    trajectory_samples,
)
from ..constraints import DEFAULT_CONSTRAINTS, Constraint, MotorSpeed
from ..errors import InfeasibleTrajectoryError, SolverOptionError, TaskError
from ..model.friction import EXACT, FrictionModel
from ..model.motors import MotorParameters
from ..model.robot import Robot
from ..ocp import (
    DURATION_BOUNDS,
    OnProblem,
    OptimalControlProblem,
    Task,
    estimate_duration,
    local_tightening,
)
from ..ocp.options import check_solver, derivative_mode
from ..splines.grids import default_intervals
from ..splines.polynomial import SPLINE_KINDS, Spline, make_spline
from ..support.memory import check_nlp, memory_limit, nlp_bytes
from ..support.progress import ProgressCallback, report, reporting
from ..transcription import RawResult, SplineTranscription
from ..transcription.carry import carried_multipliers, carried_row_scale
from ..transcription.deadline import CONVERGED, REPAIR_RISE, VALUE_SETTLED
from ..transcription.hull import NO_HULL, SpeedHull
from .adaptive import (
    ADAPTIVE,
    DEFAULT_MAX_SEGMENTS,
    DEFAULT_TIME_BUDGET,
    DEFAULT_TOLERANCE,
    AdaptiveOptions,
    plan_adaptive,
)
from .solution import Solution, SolverStats

#: Segment counts tried when ``segments=None``: the paper's results use at most 7 control points.
SEGMENT_SEARCH = {"quintic": (2, 3, 4, 5, 6), "cubic": (3, 4, 5, 6, 7)}

#: The adaptive strategy's first level takes this many of the starting guesses (the
#: minimum-jerk ones of :data:`DEFAULT_STARTS`), the second only when the first gives no
#: audited plan (:func:`emtraj.planning.adaptive._solve_level`); later levels start from the
#: previous
#: level.
ADAPTIVE_STARTS = 2

#: IPOPT statuses of a run cut short by its iteration or wall-time cap: its last iterate is
#: audited like a converged plan where the caller allows it (``unfinished=True``).
UNFINISHED = {"Maximum_Iterations_Exceeded", "Maximum_WallTime_Exceeded", "User_Requested_Stop"}

#: Tightenings of a joint's motor speed within one family's repairs after which its next excess
#: between grid points takes a speed hull (:mod:`emtraj.transcription.hull`): the Panda's 4 rad
#: base swing 1.867 s with 1 against 1.956 s without a hull; the UR5 base swing 0.6750 s with 1,
#: 0.681–0.715 s with 0 (its next level's path changes), 0.6745 s without (default plan, 55 s).
HULL_AFTER_TIGHTENINGS = 1


@dataclass(frozen=True)
class FamilyRun:
    """What :meth:`Planner.solve_family` found: the plan, and the NLP, solver run and row
    tightening it came from (for a warm start of the next, finer family).
    """

    solution: Solution
    problem: SplineTranscription
    result: RawResult
    row_scale: np.ndarray | None
    """The per-row tightening factors of ``problem`` the plan was solved with (None: none)."""
    means: bool
    """Whether ``problem`` holds the limits over the whole move (eq. 14f)."""
    speed_hull: SpeedHull = NO_HULL
    """Where ``problem`` holds the motor-speed limit on p'(τ)'s control points."""

    @property
    def cut_short(self) -> bool:
        """Whether the run the plan came from was ended by its iteration or wall-time cap or
        its deadline (:data:`UNFINISHED`), not converged or settled.
        """
        return self.result.status in UNFINISHED


@dataclass(frozen=True)
class StartingGuess:
    """A deterministic starting point: a shape for the free control points and a transfer time."""

    shape: str
    """``"minimum_jerk"``, ``"linear"``, ``"perturbed"``, or ``"given"``: :attr:`duration` and
    :attr:`control_points` (e.g. a solved neighbour's in a sizing study)."""
    duration_factor: float
    """Multiplies the planner's kinematic estimate of the transfer time (the given duration for
    the ``"given"`` shape)."""
    duration: float | None = None
    """T_f [s] of a ``"given"`` guess."""
    control_points: tuple[tuple[float, ...], ...] = ()
    """A ``"given"`` guess's control points, one row per waypoint from start to goal
    [rad or m], at the :attr:`fractions` of normalised time; a spline with other waypoints
    takes them interpolated joint by joint."""
    fractions: tuple[float, ...] = ()
    """The normalised times in [0, 1] of :attr:`control_points`."""

    @classmethod
    def from_solution(cls, solution: Solution) -> StartingGuess:
        """A ``"given"`` guess: the transfer time and control points of a plan."""
        points = np.asarray(solution.waypoints, dtype=float)
        return cls("given", 1.0, duration=float(solution.duration),
                   control_points=tuple(tuple(float(v) for v in row) for row in points),
                   fractions=tuple(float(f) for f in solution.spline.waypoint_fractions))


#: The paper notes its result depends on the starting guess (sec. IV); emtraj tries these and
#: keeps the best plan that passes the audit.
DEFAULT_STARTS = (
    StartingGuess("minimum_jerk", 1.0),
    StartingGuess("minimum_jerk", 2.0),
    StartingGuess("linear", 1.4),
    StartingGuess("perturbed", 1.2),
)


class Planner(OnProblem):
    """Plans point-to-point moves for one robot, building each NLP once."""

    def __init__(
        self,
        robot: Robot,
        *,
        constraints: Sequence[Constraint] = DEFAULT_CONSTRAINTS,
        duration_bounds: tuple[float, float] = DURATION_BOUNDS,
        audit_friction: FrictionModel = EXACT,
    ):
        """A planner for ``robot`` under ``constraints`` with T_f within ``duration_bounds`` [s].

        ``audit_friction`` is the friction model every plan is audited under: the exact one
        (the default: a plan is feasible only if it keeps its limits with F_c·sign(q̇) and any
        friction in [−F_c, F_c] at rest). A smooth model here reproduces the plans of emtraj
        before issue 9 (``benchmarks/benchmark_friction.py``); such plans may exceed a limit.

        Raises:
            MotorTableError: The robot has no motor table.
            TaskError: Bad bounds on T_f.
        """
        self.ocp = OptimalControlProblem(robot, tuple(constraints), duration_bounds)
        self._instant_ocp = OptimalControlProblem(
            robot, tuple(c for c in constraints if not c.over_the_move), duration_bounds)
        self.audit_friction = audit_friction
        self._problems: dict[tuple, SplineTranscription] = {}

    @property
    def problems(self) -> tuple[SplineTranscription, ...]:
        """The NLPs built so far (kept for the next plans)."""
        return tuple(self._problems.values())

    def problem(
        self, spline: str, segments: int, intervals_per_segment: int,
        extra_points: tuple[float, ...] = (),
    ) -> SplineTranscription:
        """The NLP for a spline kind, number of segments and grid, built on first use."""
        return self.family_problem(make_spline(spline, segments), intervals_per_segment,
                                   extra_points)

    def family_problem(
        self, spline: Spline, intervals_per_segment: int, extra_points: tuple[float, ...] = (),
        *, means: bool = True, speed_hull: SpeedHull = NO_HULL,
    ) -> SplineTranscription:
        """The NLP for a spline family and grid, built on first use; ``means=False`` leaves the
        limits over the whole move (eq. 14f) out of it; ``speed_hull`` says where the motor-speed
        limit bounds p'(τ)'s control points (a B-spline family).

        The paper's uniform families are kept for the next tasks; task-specific NLPs (extra
        grid points, adaptive B-spline families) only the latest :data:`TASK_PROBLEMS`.
        """
        family = (spline.kind, tuple(spline.knot_fractions.tolist()),
                  tuple(np.atleast_1d(getattr(spline, "continuity", ())).tolist()),
                  spline.degree)
        key = (family, intervals_per_segment, tuple(extra_points), means, speed_hull)
        if key not in self._problems:
            label = f"{spline.kind} spline" if spline.kind in SPLINE_KINDS else "B-spline"
            report("nlp", f"building the NLP: {label}, {spline.segments} segments, "
                   f"{intervals_per_segment} intervals per segment"
                   + (f", {len(extra_points)} extra points" if extra_points else "")
                   + (f", speed hull on {len(speed_hull.joints)} joints" if speed_hull else ""))
            specific = [k for k in self._problems if k[2] or k[0][0] not in SPLINE_KINDS]
            for old in specific[:max(0, len(specific) - TASK_PROBLEMS + 1)]:
                del self._problems[old]
            ocp = self.ocp if means else self._instant_ocp
            self._problems[key] = SplineTranscription(
                ocp, spline, intervals_per_segment, extra_points, speed_hull,
            )
        return self._problems[key]

    def plan(
        self,
        start: Any,
        goal: Any,
        *,
        mu: float = 1.0,
        spline: str | None = None,
        segments: int | Sequence[int] | None = None,
        intervals_per_segment: int | None = None,
        solver: str = "ipopt",
        starts: Sequence[StartingGuess] = DEFAULT_STARTS,
        motors: MotorParameters | None = None,
        max_refinements: int = 6,
        progress: ProgressCallback | None = None,
        derivatives: str = "auto",
        solver_options: Mapping[str, Any] | None = None,
        tolerance: float | None = None,
        max_segments: int | None = None,
        time_budget: float | None = None,
    ) -> Solution:
        """The optimal trajectory from ``start`` to ``goal`` [rad or m] (eqs. 12–15).

        By default (no ``spline``, no ``segments``) it plans the adaptive family
        (``spline="adaptive"``, :mod:`emtraj.planning.adaptive`): the paper's quintic on 3 segments,
        then a C2 quintic B-spline refined where the limits switch until J improves by less
        than ``tolerance``, within ``time_budget``. ``spline="quintic"`` or ``"cubic"`` (or
        ``segments`` alone: the quintic) plans the paper's family on uniform knots (eq. 15;
        what ``emtraj reproduce`` plans), searching :data:`SEGMENT_SEARCH` without
        ``segments``.

        Args:
            start: q(0) [rad or m], one value per joint.
            goal: q(T_f) [rad or m].
            mu: μ of eq. (12) in [0, 1]; 1 is minimum time.
            spline: ``"adaptive"``, ``"quintic"`` or ``"cubic"`` (eq. 15); None:
                ``"adaptive"``, or ``"quintic"`` when ``segments`` is given.
            segments: The number of spline segments l of the paper's family, or a list of them
                to search (the plan with the lowest audited J is kept), or None for
                :data:`SEGMENT_SEARCH`; not with ``"adaptive"`` (it has ``max_segments``).
            intervals_per_segment: Grid intervals per segment (default: about 64 points).
            solver: ``"ipopt"`` or ``"sqp"`` (CasADi's sqpmethod).
            starts: The starting guesses.
            motors: Motor data replacing the robot's (any drive of its joints: gear ratio and
                rotor inertia too, all NLP parameters), e.g. for sizing.
            max_refinements: Audit failures to repair before giving up.
            progress: Told of every stage (:mod:`emtraj.support.progress`): each segment count, NLP
                build, C compile, start and refinement.
            derivatives: ``"auto"`` (the pointwise derivatives on the adaptive B-spline
                levels, :mod:`emtraj.transcription.pointwise`), ``"structured"`` or
                ``"casadi"`` (:func:`emtraj.ocp.options.derivative_mode`).
            solver_options: CasADi ``nlpsol`` options merged over emtraj's defaults, e.g.
                ``{"ipopt": {"max_wall_time": 10.0}}`` (:mod:`emtraj.ocp.options`).
            tolerance: ``"adaptive"`` only: the relative improvement of J below which
                refinement stops (> 0; default :data:`~emtraj.planning.adaptive.DEFAULT_TOLERANCE`).
            max_segments: ``"adaptive"`` only: the segment budget (default
                :data:`~emtraj.planning.adaptive.DEFAULT_MAX_SEGMENTS`).
            time_budget: ``"adaptive"`` only: the plan's wall time [s]; at μ = 1 the levels
                get 85 % of it (no new level or repair starts after that, every refined solve
                is stopped there) and the second stage the rest (default
                :data:`~emtraj.planning.adaptive.DEFAULT_TIME_BUDGET`; None: no budget). When a
                budget
                stops the refinement first, the best audited plan is returned with
                ``metadata["tolerance_reached"]`` False.

        Raises:
            TaskError: A bad task or option.
            InfeasibleTrajectoryError: No plan passes the audit; it carries the best audit and
                every run's status.
        """
        with reporting(progress):
            spline = default_spline(spline, segments)
            adaptive = _adaptive_options(spline, segments, tolerance, max_segments,
                                         time_budget)
            return self._plan(start, goal, mu, spline, segments, intervals_per_segment, solver,
                              starts, motors, max_refinements, derivatives, solver_options,
                              adaptive)

    def _plan(
        self, start: Any, goal: Any, mu: float, spline: str,
        segments: int | Sequence[int] | None, intervals_per_segment: int | None, solver: str,
        starts: Sequence[StartingGuess], motors: MotorParameters | None, max_refinements: int,
        derivatives: str, solver_options: Mapping[str, Any] | None,
        adaptive: AdaptiveOptions | None,
    ) -> Solution:
        motors = self.ocp.motors(motors)
        task = self.check_task(start, goal, mu, motors)
        kind = _check_spline(spline)
        if derivatives == "pointwise":
            raise SolverOptionError(
                "derivatives='pointwise' is a mode of one B-spline NLP "
                "(SplineTranscription.solver); a plan takes it wherever it applies (the "
                "adaptive levels) with derivatives='auto'")
        derivative_mode(derivatives, check_solver(solver), self.robot.dof)
        if adaptive is not None:
            adaptive.check()
            return plan_adaptive(
                self, task, motors, options=adaptive, starts=starts[:ADAPTIVE_STARTS],
                solver=solver, max_refinements=max_refinements, derivatives=derivatives,
                solver_options=solver_options,
            )
        candidates = _segment_candidates(kind, segments)
        for l_segments in candidates:  # before building anything
            self.check_memory(kind, l_segments, intervals_per_segment)
        best: Solution | None = None
        failures: list[str] = []
        statuses: list[str] = []
        best_failed: Audit | None = None
        solve_time = build_time = 0.0
        for i, l_segments in enumerate(candidates):
            report("segments", f"{kind} spline, {l_segments} segments"
                   + (f" ({i + 1} of {len(candidates)})" if len(candidates) > 1 else ""),
                   i / len(candidates) if len(candidates) > 1 else None)
            try:
                intervals = intervals_per_segment or default_intervals(l_segments)
                solution = self._plan_segments(
                    task, kind, l_segments, intervals, solver, starts, motors,
                    max_refinements, derivatives, solver_options,
                )
            except InfeasibleTrajectoryError as exc:
                failures.append(f"{l_segments} segments: {exc}")
                statuses.extend(exc.statuses)
                if exc.best_audit is not None and (
                    best_failed is None or exc.best_audit.cost < best_failed.cost
                ):
                    best_failed = exc.best_audit
                continue
            solve_time += solution.stats.solve_time
            build_time += solution.stats.build_time
            if best is None or solution.cost < best.cost:
                best = solution
        if best is None:
            raise InfeasibleTrajectoryError(
                "no feasible trajectory found; " + "; ".join(failures)
                + ". Try more segments, another μ, or a longer bound on the transfer time",
                best_audit=best_failed, statuses=statuses,
            )
        # The times of the whole search, not only of the segment count kept.
        stats = dataclasses.replace(best.stats, solve_time=solve_time, build_time=build_time,
                                    segments_tried=len(candidates))
        return dataclasses.replace(best, stats=stats)

    def nlp_size(self, kind: str, segments: int, intervals_per_segment: int | None = None
                 ) -> tuple[int, int]:
        """Upper bounds on (constraint rows, variables) of the NLP for ``segments`` segments,
        computed without building anything: one row per grid point (``intervals + 1`` per
        segment, with both sides of every knot), joint and constraint family; T_f and at most
        ``segments - 1`` free control points per joint.
        """
        intervals = intervals_per_segment or default_intervals(segments)
        points = segments * (intervals + 1) + 1
        return (points * self.robot.dof * len(self.constraints),
                1 + max(segments - 1, 0) * self.robot.dof)

    def check_memory(self, kind: str, segments: int, intervals_per_segment: int | None = None
                     ) -> None:
        """Refuse a segment count whose NLP would not fit in memory (:mod:`emtraj.support.memory`),
        saying the largest count that fits.
        """
        rows, variables = self.nlp_size(kind, segments, intervals_per_segment)
        if nlp_bytes(rows, variables) <= memory_limit():
            return
        low, high = SPLINE_KINDS[kind].min_segments, segments  # low fits or nothing does
        while high - low > 1:
            middle = (low + high) // 2
            fits = nlp_bytes(*self.nlp_size(kind, middle, intervals_per_segment))
            low, high = (middle, high) if fits <= memory_limit() else (low, middle)
        check_nlp(rows, variables, f"{segments} {kind} spline segments",
                  f"use at most {low} segments")

    # -- the task ------------------------------------------------------------------------------

    def check_task(self, start: Any, goal: Any, mu: Any, motors: MotorParameters) -> Task:
        """Validate a task: shapes, joint limits, μ in [0, 1], and that the motors hold its ends
        (:func:`emtraj.ocp.check_task`).
        """
        return self.ocp.task(start, goal, mu, motors)

    def estimate_duration(self, task: Task, motors: MotorParameters) -> float:
        """A kinematic estimate of T_f [s] (:func:`emtraj.ocp.estimate_duration`)."""
        return estimate_duration(self.robot, task, motors)

    # -- solving -------------------------------------------------------------------------------

    def _plan_segments(
        self, task: Task, kind: str, l_segments: int, intervals: int, solver: str,
        starts: Sequence[StartingGuess], motors: MotorParameters, max_refinements: int,
        derivatives: str, solver_options: Mapping[str, Any] | None,
    ) -> Solution:
        spline = make_spline(kind, l_segments)
        guesses = [self.starting_guess(spline, task, motors, s, i) for i, s in enumerate(starts)]
        return self.solve_family(
            task, spline, intervals, guesses, solver=solver, motors=motors,
            max_refinements=max_refinements, derivatives=derivatives,
            solver_options=solver_options,
        ).solution

    def solve_family(
        self,
        task: Task,
        spline: Spline,
        intervals: int,
        guesses: Sequence[tuple[float, np.ndarray]],
        *,
        solver: str = "ipopt",
        motors: MotorParameters | None = None,
        max_refinements: int = 6,
        derivatives: str = "auto",
        solver_options: Mapping[str, Any] | None = None,
        tightening: str = "constraint",
        lazy_means: bool = False,
        duration_bounds: tuple[float, float] | None = None,
        warm: bool = False,
        multipliers: Sequence[tuple[np.ndarray, np.ndarray] | None] = (),
        row_scale: np.ndarray | None = None,
        deadline: float | None = None,
        unfinished: bool = False,
        speed_hull: SpeedHull = NO_HULL,
        hull_after: int | None = HULL_AFTER_TIGHTENINGS,
        extra_points: Sequence[float] = (),
        settle: float | None = None,
        stretch: float = 0.0,
    ) -> FamilyRun:
        """The best audited plan of one spline family, from the starting guesses, with the NLP
        and solver run it came from.

        Every guess is solved; every converged run is audited densely; when none passes, the
        limits the audit found exceeded are tightened on the grid and the two best runs re-solved
        from where they ended, up to ``max_refinements`` times. On a B-spline family a motor
        speed exceeded between grid points again after a tightening (or of a joint with a hull
        elsewhere) is repaired instead by a speed hull on the spans that hold the excess
        (:mod:`emtraj.transcription.hull`: exact between the points, so a cruise at the limit
        needs no more tightening below it).

        Args:
            task: The checked task (:meth:`check_task`).
            spline: The spline family (a paper's family or a
                :class:`~emtraj.splines.bspline.BSplineFamily`).
            intervals: Grid intervals per segment (an even number).
            guesses: (T_f [s], free control points (n_free, n_joints) [rad or m]) to start from.
            solver: ``"ipopt"`` or ``"sqp"``.
            motors: Motor data (default: the robot's).
            max_refinements: Audit failures to repair before giving up.
            derivatives: As in :meth:`plan`.
            solver_options: As in :meth:`plan`.
            tightening: ``"constraint"``: a violated limit is tightened by the ratio found for
                the whole move, one factor per constraint and joint, and every
                :data:`REFINE_AFTER` rounds grid points are added where it was exceeded;
                ``"local"``: each grid row is tightened by the ratio found next to it
                (:func:`emtraj.ocp.local_tightening`), on the same grid but, at μ = 1 on a
                B-spline family, for a grid point added where each limit but the motor
                speed peaked (:func:`_peak_points`).
            lazy_means: Leave the limits over the whole move (the RMS current, eq. 14f) out of
                the NLP until the audit finds one above :data:`MEANS_ACTIVE_RATIO` of its
                bound (they are always audited): each couples every control point, which makes
                the Hessian dense and its symbolic build slow.
            duration_bounds: Bounds on T_f [s] for these solves (default: the planner's).
            warm: Re-solve after a tightening from the last run's primal and dual point (IPOPT
                with :data:`~emtraj.ocp.options.WARM_START_OPTIONS`): its active set is
                nearly the new one, so IPOPT need not re-centre from a large barrier.
            multipliers: Per guess, (``lam_x``, ``lam_g``) of this NLP to start IPOPT from
                with the guess (None or missing: a cold start).
            row_scale: Per-row tightening factors (<= 1) of this NLP's rows to start from
                (``tightening="local"``; e.g. those a run of another objective on the same NLP
                ended with).
            deadline: Every IPOPT run stops at this instant (:func:`time.perf_counter`, s),
                and no re-solve after an audit failure starts after it (the plan then counts
                as failing its audit).
            unfinished: Audit the last iterate of a run its cap cut short
                (:data:`UNFINISHED`) like a converged one: a feasible point short of the
                optimum, which the dense audit accepts or refuses like any plan.
            speed_hull: Where the motor-speed limit holds on p'(τ)'s control points from the
                start (a B-spline family; e.g. a coarser level's hull).
            hull_after: Tightenings of a joint's motor speed in this call after which a new
                excess between grid points of a B-spline family is repaired by a speed hull (0:
                at the first excess; None: never, the grid is tightened as for any limit; for
                comparisons, ``benchmarks/benchmark_speed_hull.py``).
            extra_points: Further grid points [0, 1] of the NLP from the start (e.g. those the
                run of another objective on the same family ended with, with its
                ``row_scale``).
            settle: End every IPOPT run once T (μ = 1) or J has stayed within this relative
                tolerance over 10 iterations at a feasible iterate (status ``Value_Settled``,
                :class:`~emtraj.transcription.deadline.Settled`; its plan is audited like a
                converged one); None: IPOPT's own tests only.
            stretch: When the repairs end (``max_refinements`` or ``deadline``) with no run
                passing the audit, the best two runs (in the order of their audited cost) are
                slowed down in time, the first that passes at a factor in (1, 1 + ``stretch``]
                (T_f within its bounds; :func:`stretched`, up to ~12 audits after the deadline)
                is the plan; 0: never. Its ``metadata["stretched"]`` holds the factor, and its
                ``binding`` is empty (no limit the solver held is on its bound).

        Raises:
            InfeasibleTrajectoryError: No run converged, or none passed the audit after the
                refinements.
        """
        motors = self.ocp.motors(motors)
        if tightening not in ("constraint", "local"):
            raise TaskError(f"unknown tightening {tightening!r}; use 'constraint' or 'local'")
        how: dict[str, Any] = {"method": solver, "motors": motors, "derivatives": derivatives,
                               "solver_options": solver_options,
                               "duration_bounds": duration_bounds, "deadline": deadline,
                               "settle": settle}
        means = not lazy_means
        hull = speed_hull
        speed_tightened: dict[int, int] = {}  # tightenings of each joint's motor speed here
        duals = [multipliers[i] if i < len(multipliers) else None for i in range(len(guesses))]
        problem, build_time = self._problem_timed(spline, intervals, tuple(extra_points), means,
                                                  how, warm=any(d is not None for d in duals),
                                                  speed_hull=hull)
        if row_scale is not None and len(row_scale) != problem.blocks[-1].last:
            raise TaskError(f"row_scale has {len(row_scale)} rows; the NLP has "
                            f"{problem.blocks[-1].last}")
        results = []
        for i, (duration, free) in enumerate(guesses):
            report("start", f"{spline.segments} segments: start {i + 1} of {len(guesses)} "
                   f"(T_f ≈ {duration:.3g} s)", i / len(guesses))
            results.append(problem.solve(task, duration, free, start_index=i,
                                         row_scale=row_scale, multipliers=duals[i], **how))
        statuses = [r.status for r in results]
        solve_time = sum(r.solve_time for r in results)
        refinements = 0
        factor = 1.0  # the time stretch of the plan (stretched)
        backoff: dict[tuple[str, int], float] = {}
        best_audit: Audit | None = None
        solved_on = problem  # the NLP the runs in ``results`` solved
        while True:
            converged = [r for r in results
                         if r.status in CONVERGED or r.status == VALUE_SETTLED
                         or (unfinished and r.status in UNFINISHED)]
            if not converged:
                what = (f"{len(results)} starting guesses" if not refinements
                        else f"the {len(results)} re-solves after grid refinement {refinements}")
                raise InfeasibleTrajectoryError(
                    f"the {solver} solver did not converge from {what} on a grid of "
                    f"{problem.n_points} points (status "
                    f"{', '.join(sorted({r.status for r in results}))})",
                    best_audit=best_audit, statuses=statuses,
                )
            audited = sorted(
                (self._audit(problem, task, r, motors) + (r,) for r in converged),
                key=lambda a: a[0].cost,
            )
            if not means and any(c.over_the_move and c.ratio > MEANS_ACTIVE_RATIO
                                 for a in audited for c in a[0].checks):
                # a limit over the whole move comes near its bound: put it into the NLP, and
                # re-solve from the last runs' primal and dual points (the new rows' duals 0)
                means = True
                problem, seconds = self._problem_timed(spline, intervals, problem.extra_points,
                                                       means, how, warm=warm, speed_hull=hull)
                build_time += seconds
                row_scale = None
                results = [problem.solve(task, r.duration, r.free_points,
                                         start_index=r.start_index,
                                         multipliers=(_warm_duals(r, problem, solved_on)
                                                      if warm else None),
                                         rise=REPAIR_RISE, **how)
                           for *_, r in audited[:2]]
                solved_on = problem
                statuses.extend(r.status for r in results)
                solve_time += sum(r.solve_time for r in results)
                continue
            feasible = [a for a in audited if a[0].feasible]
            if feasible:
                audit, waypoints, _, result = feasible[0]
                break
            audit = best_audit = audited[0][0]
            late = deadline is not None and time.perf_counter() >= deadline
            if refinements >= max_refinements or late:
                rescued = self._stretched(problem, task, [a[3] for a in audited[:2]], motors,
                                          stretch, (duration_bounds or problem.duration_bounds)[1])
                if rescued is not None:
                    audit, waypoints, result, factor = rescued
                    report("refine", f"{spline.segments} segments: the repairs ended; the plan "
                           f"slowed down by {100 * (factor - 1):.2f} % passes the audit")
                    break
                worst = audit.violations[0]
                raise InfeasibleTrajectoryError(
                    f"the best plan exceeds the {worst.constraint} limit (eq. {worst.equation}) "
                    f"of joint '{worst.joint}' by {100 * (worst.ratio - 1):.2f} % at "
                    f"t = {worst.time:.3f} s on the dense audit grid, after {refinements} grid "
                    "refinements" + (" (the time budget ended the repairs)" if late else ""),
                    best_audit=audit, statuses=statuses,
                )
            refinements += 1
            worst = audit.violations[0]
            report("refine", f"{spline.segments} segments: refinement {refinements} of at most "
                   f"{max_refinements} ({worst.constraint} of joint '{worst.joint}' exceeded by "
                   f"{100 * (worst.ratio - 1):.2f} % between grid points)")
            # a joint's motor speed exceeded again after a tightening, or under a hull elsewhere,
            # takes the hull where it is exceeded (module docstring of transcription.hull)
            speed = {self.robot.joint_names.index(c.joint) for c in audit.violations
                     if c.constraint == MotorSpeed.name and not c.over_the_move}
            due = {j for j in speed if hull_after is not None and (
                j in hull.joints or speed_tightened.get(j, 0) >= hull_after)}
            wider = _widened_hull(problem, audited[0][2], audited[0][3].duration, motors, due)
            changed = {j for j, _, _ in set(wider.intervals) ^ set(hull.intervals)}
            for j in speed - changed:
                speed_tightened[j] = speed_tightened.get(j, 0) + 1
            if tightening == "local":
                # the rows beside each excess tightened on this NLP, then the next NLP built
                # once, if it changes: (1) the motor speed exceeded between grid points on a
                # B-spline is bounded on the control points of p'(τ) instead (a wider hull);
                # (2) minimum time on a B-spline family also takes a grid point where each
                # limit but the motor speed peaked over its bound, its rows bounded by the
                # margin alone (the tightening is for the rows beside a peak): a current that
                # switches within a span keeps moving its peak between the lowered rows (UR5
                # base+wrists, 17 spans: six repairs, 8.3 % ... 1.7 % over, no plan; with the
                # peaks as grid points, four, 0.993 s). At μ < 1 the new NLPs cost more than
                # they save (SCARA task 1, μ = 0.6: the same repairs, 9.3 s against 5.5 s).
                # The re-solves start from the last runs' primal and dual points, carried.
                scale = self._local_scale(problem, audited[0][2], audited[0][3].duration,
                                          motors)
                row_scale = scale if row_scale is None else row_scale * scale
                extra = problem.extra_points
                if spline.kind not in SPLINE_KINDS and task.mu == 1.0:
                    extra = _peak_points(audit, problem, audited[0][3].duration)
                if wider != hull or extra != problem.extra_points:
                    old, hull = problem, wider
                    problem, seconds = self._problem_timed(spline, intervals, extra, means,
                                                           how, warm=warm, speed_hull=hull)
                    build_time += seconds
                    row_scale = carried_row_scale(problem, old, row_scale,
                                                  added=1.0 - BACKOFF_MARGIN)
            else:
                if wider != hull:
                    # the motor speed exceeded between grid points on a B-spline: bound it on
                    # the control points of p'(τ) instead (the re-solves start from the last
                    # runs' primal and dual points, carried to the new rows)
                    old, hull = problem, wider
                    problem, seconds = self._problem_timed(
                        spline, intervals, problem.extra_points, means, how, warm=warm,
                        speed_hull=hull)
                    build_time += seconds
                    if row_scale is not None:
                        row_scale = carried_row_scale(problem, old, row_scale)
                # The limits were exceeded between grid points: tighten those limits on the
                # grid by what the audit found (cheap: the NLP is kept), and after REFINE_AFTER
                # such rounds also add grid points where they were exceeded (a new NLP).
                for check in audit.violations:
                    key = (check.constraint, self.robot.joint_names.index(check.joint))
                    if key[0] == MotorSpeed.name and key[1] in changed:
                        continue  # the hull repairs it
                    backoff[key] = backoff.get(key, 1.0) * (1.0 - BACKOFF_MARGIN) / check.ratio
                if refinements % REFINE_AFTER == 0:
                    extra = _points_near_violations(audit, problem, audited[0][3].duration)
                    problem, seconds = self._problem_timed(spline, intervals, extra, means, how,
                                                           speed_hull=hull)
                    build_time += seconds
            results = [
                problem.solve(task, r.duration, r.free_points, start_index=r.start_index,
                              backoff=backoff, row_scale=row_scale,
                              multipliers=_warm_duals(r, problem, solved_on) if warm else None,
                              rise=REPAIR_RISE, **how)
                for *_, r in audited[:2]
            ]
            solved_on = problem
            statuses.extend(r.status for r in results)
            solve_time += sum(r.solve_time for r in results)
        stats = SolverStats(
            solver=solver, status=result.status, iterations=result.iterations,
            solve_time=solve_time, build_time=build_time, starts=len(guesses),
            grid_points=problem.n_points, refinements=refinements,
        )
        solution = Solution(
            robot=self.robot, spline_kind=spline.kind,
            knot_fractions=problem.spline.knot_fractions.copy(),
            waypoints=waypoints, duration=result.duration, cost=audit.cost, mu=task.mu,
            motors=motors, audit=audit, stats=stats, energy=audit.energy,
            metadata={"optimiser_cost": result.cost, "start_index": result.start_index}
            | ({"stretched": factor} if factor > 1.0 else {}),
            # a plan slowed down has every limit the solver held inside its bound
            constraints=self.constraints,
            binding=_binding(problem, result, task, motors) if factor == 1.0 else (),
            family=spline if spline.kind not in SPLINE_KINDS else None,
        )
        return FamilyRun(solution, problem, result, row_scale, means, hull)

    def _local_scale(
        self, problem: SplineTranscription, kinematics: dict[str, np.ndarray], duration: float,
        motors: MotorParameters,
    ) -> np.ndarray:
        """Per-row tightening factors from a dense audit's kinematics (``tightening="local"``)."""
        samples = trajectory_samples(self.robot, kinematics, motors, friction=self.audit_friction)
        ratios = {r.constraint.name: r.ratio
                  for r in constraint_ratios(samples, problem.constraints)}
        tolerance = min(c.tolerance for c in problem.constraints)
        return local_tightening(problem.blocks, problem.tau, kinematics["t"] / duration, ratios,
                                tolerance, BACKOFF_MARGIN)

    def _problem_timed(
        self, spline: Spline, intervals: int, extra: tuple[float, ...], means: bool,
        how: Mapping[str, Any], warm: bool = False, speed_hull: SpeedHull = NO_HULL,
    ) -> tuple[SplineTranscription, float]:
        """The problem with its (warm-start) solver, and the seconds spent building them now
        (0 if cached).
        """
        started = time.perf_counter()
        problem = self.family_problem(spline, intervals, extra, means=means,
                                      speed_hull=speed_hull)
        problem.solver(how["method"], derivatives=how["derivatives"],
                       options=how["solver_options"], warm=warm)
        return problem, time.perf_counter() - started

    def _audit(
        self, problem: SplineTranscription, task: Task, result: RawResult,
        motors: MotorParameters,
    ) -> tuple[Audit, np.ndarray, dict[str, np.ndarray]]:
        waypoints = _waypoints(task, result.free_points, self.robot)
        kinematics = spline_kinematics(problem.spline, waypoints, result.duration,
                                       problem.n_points)
        audit = audit_trajectory(self.robot, kinematics, motors, self.constraints, mu=task.mu,
                                 friction=self.audit_friction)
        return audit, waypoints, kinematics

    def _stretched(
        self, problem: SplineTranscription, task: Task, results: Sequence[RawResult],
        motors: MotorParameters, stretch: float, longest: float,
    ) -> tuple[Audit, np.ndarray, RawResult, float] | None:
        """The first of ``results`` (the best runs by audited cost, in that order) that passes
        the audit when slowed down by a factor in (1, 1 + ``stretch``], with T_f at most
        ``longest`` [s] (the solve's upper bound), at the factor :func:`stretched` finds: its
        audit, waypoints, run (with the stretched T_f) and factor; None if none passes.
        """
        for result in results:
            most = min(stretch, longest / result.duration - 1.0)
            if not most > 0.0:
                continue

            def audit_at(duration: float, result: RawResult = result) -> Audit:
                return self._audit(problem, task, _with_duration(result, duration), motors)[0]
            found = stretched(audit_at, result.duration, most)
            if found is not None:
                duration, audit = found
                waypoints = _waypoints(task, result.free_points, self.robot)
                return (audit, waypoints, _with_duration(result, duration),
                        duration / result.duration)
        return None

    def starting_guess(
        self, spline: Spline | SplineTranscription, task: Task, motors: MotorParameters,
        start: StartingGuess, index: int,
    ) -> tuple[float, np.ndarray]:
        """T_f [s] and the free control points (n_free, n_joints) [rad or m] of one starting
        guess for a spline family (or an NLP's) (``index`` seeds the ``"perturbed"`` shape).
        """
        if isinstance(spline, SplineTranscription):
            spline = spline.spline
        fractions = spline.waypoint_fractions[1:-1]
        if start.shape == "given" and start.duration is not None and start.control_points:
            given = np.asarray(start.control_points, dtype=float)
            at = np.asarray(start.fractions, dtype=float)
            free = np.column_stack([np.interp(fractions, at, given[:, j])
                                    for j in range(given.shape[1])]).reshape(-1, given.shape[1])
            free = np.clip(free, self.robot.lower, self.robot.upper)
            return start.duration_factor * start.duration, free
        if start.shape == "linear":
            s = fractions
        else:  # the minimum-jerk profile 10s³ − 15s⁴ + 6s⁵, rest-to-rest like eq. (13)
            s = 10 * fractions**3 - 15 * fractions**4 + 6 * fractions**5
        free = task.start + np.outer(s, task.goal - task.start)
        if start.shape == "perturbed":
            rng = np.random.default_rng(index)
            scale = 0.05 * np.maximum(np.abs(task.goal - task.start), 1e-2)
            free = free + rng.normal(size=free.shape) * scale
        free = np.clip(free, self.robot.lower, self.robot.upper)
        return start.duration_factor * self.estimate_duration(task, motors), free


#: After an audit failure a violated limit is tightened on the grid by the ratio found, and by
#: this much more [-].
BACKOFF_MARGIN = 2e-4

#: With ``lazy_means``, a limit over the whole move (the RMS current) whose audited ratio
#: exceeds this joins the NLP [-].
MEANS_ACTIVE_RATIO = 0.97

#: Task-specific NLPs (extra grid points, adaptive families) a planner keeps.
TASK_PROBLEMS = 3

#: Every this many refinements, grid points are also added where the limits were exceeded.
REFINE_AFTER = 3

#: Offsets in normalised time of the grid points added around a limit exceeded between points.
REFINEMENT_OFFSETS = (-0.01, -0.004, -0.0015, 0.0, 0.0015, 0.004, 0.01)


#: The relative width [-] to which :func:`stretched` brackets the least stretch that passes.
STRETCH_RTOL = 1e-4


def stretched(audit_at: Callable[[float], Audit], duration: float, stretch: float,
              rtol: float = STRETCH_RTOL) -> tuple[float, Audit] | None:
    """A T_f [s] in (``duration``, ``duration`` (1 + ``stretch``)] at which
    ``audit_at(T_f)`` passes, within ``rtol`` of ``duration`` above one at which it fails (or
    of ``duration``), found by bisection, with that audit; None when it fails at the longest.

    A rest-to-rest plan slowed down in time, q(t / s) for s > 1, keeps its path and its
    boundary conditions (eq. 13): its speeds scale by 1/s, its accelerations by 1/s² and its
    jerk by 1/s³, so in each current (eq. 5) the inertial and viscous parts fall while gravity
    and Coulomb friction stay (where they oppose the inertial part, |I| may even rise), and in
    each voltage (eq. 3) the back-EMF and L dI/dt fall. The audit decides, and feasibility need
    not be monotone in s: the bisection keeps a passing upper end, so the T_f returned passes
    (the least such T_f only where feasibility is monotone).
    """
    high = duration * (1.0 + stretch)
    passing = audit_at(high)
    if not passing.feasible:
        return None
    low = duration
    while high - low > rtol * duration:
        middle = 0.5 * (low + high)
        audit = audit_at(middle)
        if audit.feasible:
            high, passing = middle, audit
        else:
            low = middle
    return high, passing


def _with_duration(result: RawResult, duration: float) -> RawResult:
    """A solver run with its T_f [s] replaced (the first entry of its decision vector too)."""
    x = None if result.x is None else np.concatenate(([duration], result.x[1:]))
    return dataclasses.replace(result, duration=duration, x=x)


def _points_near_violations(
    audit: Audit, problem: SplineTranscription, duration: float,
    offsets: Sequence[float] = REFINEMENT_OFFSETS, skip: tuple[str, ...] = (),
) -> tuple[float, ...]:
    """The problem's extra grid points, and around every instant a grid limit (but those named
    in ``skip``) was exceeded, points at ``offsets`` from it (normalised time).
    """
    extra = set(problem.extra_points)
    for check in audit.violations:
        if not check.over_the_move and check.constraint not in skip:
            tau = check.time / duration
            extra.update(float(np.clip(tau + d, 0.0, 1.0)) for d in offsets)
    return tuple(sorted(extra))


def _peak_points(audit: Audit, problem: SplineTranscription, duration: float
                 ) -> tuple[float, ...]:
    """The problem's extra grid points and the instant of every grid limit exceeded between
    grid points but the motor speed's (the speed hull holds that one), in normalised time.
    """
    return _points_near_violations(audit, problem, duration, (0.0,), (MotorSpeed.name,))


def _widened_hull(problem: SplineTranscription, kinematics: dict[str, np.ndarray],
                  duration: float, motors: MotorParameters, joints: set[int]) -> SpeedHull:
    """``problem``'s speed hull and, on a B-spline family with the motor-speed limit, every
    span where the dense audit's kinematics exceed the motor speed (eq. 14b) of one of
    ``joints`` by more than half its tolerance (as :func:`~emtraj.ocp.local_tightening` counts
    an excess).
    """
    hull = problem.speed_hull
    speed = [c for c in problem.constraints if isinstance(c, MotorSpeed)]
    if problem.spline.kind in SPLINE_KINDS or not speed:
        return hull
    ratio = np.abs(np.asarray(kinematics["qd"]) * np.asarray(motors.gear_ratio)
                   / np.asarray(motors.max_motor_speed))
    tau = np.asarray(kinematics["t"]) / duration
    for joint in sorted(joints):
        over = ratio[:, joint] > 1.0 + 0.5 * speed[0].tolerance
        if np.any(over):
            hull = hull.widened(problem.spline.knot_fractions, joint, tau[over])
    return hull


def _warm_duals(result: RawResult, problem: SplineTranscription,
                solved_on: SplineTranscription) -> tuple[np.ndarray, np.ndarray] | None:
    """A run's multipliers for the next run on ``problem``: as they are on the NLP it ran on,
    carried by block to an NLP of the same grid with other rows (a speed hull's, the RMS
    current's; theirs start at 0), none after new grid points.
    """
    duals = _duals(result)
    if duals is None or problem is solved_on:
        return duals
    if problem.n_points != solved_on.n_points or problem.extra_points != solved_on.extra_points:
        if problem.spline is not solved_on.spline or problem.spline.kind in SPLINE_KINDS:
            return None
        # the same B-spline family with more grid points: the rows' multipliers carried to
        # the new grid, the control points' bound multipliers kept
        return duals[0], carried_multipliers(problem, solved_on, *duals)[1]
    return carried_multipliers(problem, solved_on, *duals)


def _duals(result: RawResult) -> tuple[np.ndarray, np.ndarray] | None:
    """A run's (lam_x, lam_g), to warm-start the next run of the same NLP (None if absent)."""
    if result.lam_x is None or result.lam_g is None:
        return None
    return result.lam_x, result.lam_g


def _binding(problem: SplineTranscription, result: RawResult, task: Task,
             motors: MotorParameters) -> tuple[BindingSpan, ...]:
    """The limits active with a non-zero multiplier at the kept run's solution
    (:mod:`emtraj.audit.binding`); none when the solver gave no multipliers.
    """
    if result.lam_g is None or result.g is None or result.bounds is None or result.x is None:
        return ()
    return binding_spans(
        problem.blocks, result.lam_g, result.g, *result.bounds,
        problem.row_times(result.duration), problem.robot.joint_names, result.duration,
        movable=problem.movable_rows(task, motors, result.x),
    )


def _waypoints(task: Task, free: np.ndarray, robot: Robot) -> np.ndarray:
    """Start, free control points, goal; the free ones clipped onto the joint stops, which the
    solver keeps only to its bound tolerance (a B-spline then lies within the stops exactly).
    """
    free = np.clip(np.asarray(free).reshape(-1, len(task.start)), robot.lower, robot.upper)
    # C order, as a file reads it back: a matrix product's rounding depends on the layout
    return np.ascontiguousarray(np.vstack([task.start, free, task.goal]))


def default_spline(spline: str | None, segments: int | Sequence[int] | None) -> str:
    """The family a plan takes: ``spline`` when given, else ``"adaptive"`` without
    ``segments`` and the paper's ``"quintic"`` with them (issue 10: near-optimal by default,
    the paper's families as explicit choices).
    """
    if spline is not None:
        return spline
    return ADAPTIVE if segments is None else "quintic"


def _check_spline(kind: str) -> str:
    if kind not in SEGMENT_SEARCH and kind != ADAPTIVE:
        raise TaskError(f"unknown spline kind {kind!r}; use 'quintic', 'cubic' or 'adaptive'")
    return kind


def _adaptive_options(
    spline: str, segments: int | Sequence[int] | None, tolerance: float | None,
    max_segments: int | None, time_budget: float | None,
) -> AdaptiveOptions | None:
    """The adaptive strategy's options for ``spline="adaptive"``, None for the paper's
    families (which take none of them).
    """
    if spline != ADAPTIVE:
        given = [name for name, value in (("tolerance", tolerance),
                                          ("max_segments", max_segments),
                                          ("time_budget", time_budget)) if value is not None]
        if given:
            raise TaskError(f"{', '.join(given)}: only for spline='adaptive' (the paper's "
                            f"{spline} family has a fixed number of segments)")
        return None
    if segments is not None:
        raise TaskError("segments: not with spline='adaptive', which chooses its own; give "
                        "max_segments for a budget, or spline='quintic' for a fixed count")
    return AdaptiveOptions(
        tolerance=DEFAULT_TOLERANCE if tolerance is None else tolerance,
        max_segments=DEFAULT_MAX_SEGMENTS if max_segments is None else max_segments,
        time_budget=DEFAULT_TIME_BUDGET if time_budget is None else time_budget,
    )


def _segment_candidates(kind: str, segments: int | Sequence[int] | None) -> tuple[int, ...]:
    if segments is None:
        return SEGMENT_SEARCH[kind]
    values = (segments,) if isinstance(segments, (int, np.integer)) else tuple(segments)
    minimum = SPLINE_KINDS[kind].min_segments
    for value in values:
        if not isinstance(value, (int, np.integer)) or value < minimum:
            raise TaskError(
                f"a {kind} spline needs at least {minimum} segment{'s' * (minimum != 1)} "
                f"(got {value})"
                + ("; the cubic adds two extra points next to the ends (Lin, Chang & Luh)"
                   if kind == "cubic" else "")
            )
    return tuple(int(v) for v in values)


_PLANNERS: weakref.WeakKeyDictionary[Robot, Planner] = weakref.WeakKeyDictionary()


def planner_for(robot: Robot) -> Planner:
    """The planner :func:`plan` uses for this robot (its NLPs are kept while the robot lives)."""
    if robot not in _PLANNERS:
        _PLANNERS[robot] = Planner(robot)
    return _PLANNERS[robot]


def plan(robot: Robot, start: Any, goal: Any, *, mu: float = 1.0, spline: str | None = None,
         segments: int | Sequence[int] | None = None, **options: Any) -> Solution:
    """Plan an optimal point-to-point trajectory (eqs. 12–15); see :meth:`Planner.plan`."""
    return planner_for(robot).plan(start, goal, mu=mu, spline=spline, segments=segments, **options)


