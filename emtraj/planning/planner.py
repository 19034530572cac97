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

import weakref
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..constraints import DEFAULT_CONSTRAINTS, Constraint
from ..errors import SolverOptionError, TaskError
from ..model.friction import EXACT, FrictionModel
from ..model.motors import MotorParameters
from ..model.robot import Robot
from ..ocp import (
    DURATION_BOUNDS,
    OnProblem,
    OptimalControlProblem,
    Task,
    estimate_duration,
)
from ..ocp.options import check_solver, derivative_mode
from ..splines.grids import default_intervals
from ..splines.polynomial import SPLINE_KINDS, Spline, make_spline
from ..support.memory import check_nlp, memory_limit, nlp_bytes
from ..support.progress import ProgressCallback, report, reporting
from ..transcription import SplineTranscription
from ..transcription.hull import NO_HULL, SpeedHull
from .adaptive import (
    ADAPTIVE,
    DEFAULT_MAX_SEGMENTS,
    DEFAULT_TIME_BUDGET,
    DEFAULT_TOLERANCE,
    AdaptiveOptions,
    plan_adaptive,
)
from .family import FamilyRun, FamilySolve, SolveSettings, WarmStart, split_options
from .search import SEGMENT_SEARCH, SegmentSearch
from .solution import Solution
from .starts import DEFAULT_STARTS, StartingGuess, starting_guess

#: The adaptive strategy's first level takes this many of the starting guesses (the
#: minimum-jerk ones of :data:`DEFAULT_STARTS`), the second only when the first gives no
#: audited plan (:meth:`~emtraj.planning.adaptive.AdaptivePlan.solve_family`); later levels
#: start from the previous level.
ADAPTIVE_STARTS = 2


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
        settings = SolveSettings(solver=solver, derivatives=derivatives,
                                 solver_options=solver_options, max_refinements=max_refinements)
        return SegmentSearch(self, task, motors, kind, starts, settings,
                             intervals_per_segment).run(candidates)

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

    def solve_family(
        self,
        task: Task,
        spline: Spline,
        intervals: int,
        guesses: Sequence[tuple[float, np.ndarray]],
        settings: SolveSettings | None = None,
        start: WarmStart | None = None,
        *,
        motors: MotorParameters | None = None,
        **options: Any,
    ) -> FamilyRun:
        """The best audited plan of one spline family, from the starting guesses, with the NLP
        and solver run it came from (:class:`~emtraj.planning.family.FamilySolve`).

        Every guess is solved; every converged run is audited densely; when none passes, the
        limits the audit found exceeded are repaired on the grid (:mod:`.repairs`) and the two
        best runs re-solved from where they ended, up to ``max_refinements`` times.

        Args:
            task: The checked task (:meth:`check_task`).
            spline: The spline family (a paper's family or a
                :class:`~emtraj.splines.bspline.BSplineFamily`).
            intervals: Grid intervals per segment (an even number).
            guesses: (T_f [s], free control points (n_free, n_joints) [rad or m]) to start from.
            settings: How it is solved and repaired (default :class:`SolveSettings`).
            start: What it starts from besides the guesses (default: nothing).
            motors: Motor data (default: the robot's).
            **options: The fields of :class:`SolveSettings` and :class:`WarmStart` by name,
                instead of ``settings`` and ``start``.

        Raises:
            TypeError: Both ``settings``/``start`` and options by name, or an unknown option.
            InfeasibleTrajectoryError: No run converged, or none passed the audit after the
                refinements.
        """
        if options:
            if settings is not None or start is not None:
                raise TypeError("solve_family(): give settings and start, or their fields "
                                "by name, not both")
            settings, start = split_options(options)
        return FamilySolve(self, task, spline, intervals, guesses, self.ocp.motors(motors),
                           settings or SolveSettings(), start or WarmStart()).run()

    def starting_guess(
        self, spline: Spline | SplineTranscription, task: Task, motors: MotorParameters,
        start: StartingGuess, index: int,
    ) -> tuple[float, np.ndarray]:
        """T_f [s] and the free control points (n_free, n_joints) [rad or m] of one starting
        guess for a spline family (or an NLP's) (:func:`.starts.starting_guess`).
        """
        if isinstance(spline, SplineTranscription):
            spline = spline.spline
        return starting_guess(self.robot, spline, task,
                              lambda: self.estimate_duration(task, motors), start, index)


#: Task-specific NLPs (extra grid points, adaptive families) a planner keeps.
TASK_PROBLEMS = 3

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


