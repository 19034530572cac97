"""The adaptive strategy: a B-spline family that grows where the motors switch (issue 10).

The paper's families (a C4 quintic or C2 cubic on a few uniform knots) cannot follow the
minimum-time optimum of an electro-mechanical arm: it is bang-bang in current, with ramps of a
few ms under the current-rate bound (eq. 14e) and arcs on the voltage bound (eq. 14c). This
strategy plans with a :class:`~emtraj.splines.bspline.BSplineFamily` (by default a quintic that is
only
C2 at its breakpoints, so that jerk, current rate and voltage may jump) and refines it by
levels, each solved and audited by :meth:`emtraj.planning.planner.Planner.solve_family` like a fixed
family:

1. level 0: the paper's quintic on :attr:`AdaptiveOptions.initial_segments` uniform segments
   (or uniform B-spline spans, :attr:`AdaptiveOptions.initial_family`), solved from the first
   of the planner's starting guesses (from the others when it gives no plan that passes the
   dense audit; at μ = 1 it ends once T has settled, :data:`INITIAL_SETTLE_RTOL`); a C4 quintic
   *is* a C2 quintic B-spline on the same breakpoints, so the next level starts from it
   exactly;
2. each next level splits, at its middle, every span in which a limit of eq. (14) changes
   activity (a joint's ratio to its current, voltage or current-rate bound crosses
   :data:`ACTIVE_RATIO`), or where the audit found a joint's largest ratio, and which is longer
   than :data:`MIN_SPAN_SECONDS` (the longest first, within the segment budget);
3. the new level is warm-started from the last: the old trajectory *is* a member of the new
   family (inserting breakpoints of the same continuity only enlarges a B-spline space, Boehm
   1980), so :meth:`BSplineFamily.project` gives its control points exactly, with the same T_f;
   only that one start is solved, with at most :data:`REFINED_MAX_ITER` IPOPT iterations, and
   from the old solution's multipliers too (:mod:`emtraj.transcription.carry`): IPOPT started
   from a primal point alone re-centres from a large barrier and wanders off that optimum;
   a refined solve cut short by its iteration or wall-time cap still offers its last iterate
   to the audit (``unfinished=True``): on the UR5 minimum time gains most of its T_f in the
   first tens of iterations;
4. it stops at the first level whose audited J of eq. (12) improves on the best so far by less
   than the tolerance (relative; a level whose run was cut short by its cap or the budget does
   not count), or when the segment or time budget is reached, and returns
   the best audited plan of all levels: never worse than level 0.

Each level's NLP takes its exact derivatives pointwise
(:mod:`emtraj.transcription.pointwise`: one grid point's dense Hessian and Jacobian, built and
compiled once per problem, assembled with the level's basis), so a new level costs no symbolic
differentiation (SCARA task 1, μ = 0.6, seven levels: builds 2.0 s of a 6.8 s plan, against
12.5 s of 21 s with CasADi's own derivatives).

Audit failures within a level are repaired by row-local tightening (``tightening="local"``:
only the grid rows next to where a limit was exceeded; at μ = 1 each peak also becomes a grid
point of the same family, :meth:`emtraj.planning.planner.Planner.solve_family`), each re-solve
started
from the last run's primal and dual point (``warm=True``) and allowed to settle a little above
its start (its value must rise; at most :data:`~emtraj.transcription.deadline.REPAIR_RISE`); a
refined level left without an audited plan is solved once more on :data:`DENSER_GRID` times its
grid. A refined level whose repairs end (its refinements, or the time budget) with no plan
that passes the audit offers its best run slowed down in time instead, by a factor up to
:data:`LEVEL_STRETCH` under which it passes (:func:`emtraj.planning.planner.stretched`, a bisection
of
at most ~12 audits, each ~70 ms on a 12-span Panda plan in a scratch timing;
``metadata["stretched"]``): on a
torque-bound move whose finest level the budget cuts 0.5–1 % over a current limit, that level's
plan then beats the coarser level's by the spans it gained (Panda fold lift: the 6-span level's
0.3142 s stood when the 12-span level's last repair was cut). Where the repairs ran out before
the budget and a retry remains (the unseeded level, or the denser grid), the level counts as
failed, the retry runs, and the slowed plan competes only at the end; else it is the level's
plan. The limits over the whole move (the RMS current) join the NLP
only when the audit finds them near their bound (``lazy_means``; once in, they stay for the finer
levels). A motor speed exceeded between grid points is repaired by bounding that joint's speed
on the control points of p'(τ) over the spans that hold the excess
(:mod:`emtraj.transcription.hull`, exact between grid points; it too stays for the finer
levels): on a speed-bound move the spline then cruises at the limit instead of under a
tightened grid.

Minimum time (μ = 1) has many optima: joints that do not set T_f may move anyhow. A second stage
(:data:`SECOND_STAGE_TOLERANCE`) then keeps T_f within that fraction of the first stage's and
minimises the electrical energy of eq. (12) (μ = 0) on the best level's family, so that idle
joints stay still unless moving them shortens the move.

At μ = 1 the simple baseline, a jerk-limited profile per joint under constant worst-case limits
(:mod:`emtraj.planning.baseline`), takes part too. It is a member of a C2 quintic B-spline family,
so it
is audited like a plan. When it passes the audit and is faster than level 0 (a speed-bound
move: few quintic segments cannot cruise at the motor-speed limit), level 1 starts from it, on
the family refined from level 0 with the phase switches of the joints that set the profile's
T added (:func:`_seeded`; if that level passes no audit, the level refined from level 0 runs
instead): Panda base swing 1.851 s against 1.900 s refined from level 0 alone, the profile's
1.943 s. And when it is still faster than every level at the end, it is the plan
(``metadata["baseline"]``), and the second stage keeps T_f at or below it: a move whose
refinement the time budget cuts is never slower than what a user would write without emtraj.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InfeasibleTrajectoryError, TaskError
from ..model.motors import MotorParameters
from ..ocp import Task
from ..ocp.options import merged
from ..splines.bspline import MIN_CONTINUITY, BSplineFamily
from ..splines.polynomial import Spline, make_spline
from ..support.progress import report
from ..transcription.carry import carried_multipliers
from .baseline import constant_limit_solution, constant_limits, jerk_limited_profile
from .solution import Solution

if TYPE_CHECKING:  # annotations only: emtraj.planning.planner imports this module
    from .planner import FamilyRun, Planner, StartingGuess

#: A joint's ratio to its current, voltage or current-rate limit above this counts as the
#: limit being active [-]; a span in which activity changes is split.
ACTIVE_RATIO = 0.98

#: Spans shorter than this [s] are not split further (the SCARA's current ramps take 1–2 ms).
MIN_SPAN_SECONDS = 2.5e-4

#: The limits whose switches drive the refinement (eq. 14b, c, e).
SWITCHING_LIMITS = ("current", "voltage", "current_rate")

#: IPOPT iterations allowed at a refined level (it starts from the previous level's optimum;
#: 300 made re-solves after an audit tightening fail on SCARA task 1).
REFINED_MAX_ITER = 1000

#: Audit failures repaired within a refined level (level 0 gets the planner's ``max_refinements``;
#: the re-solves are warm, 4–160 IPOPT iterations on the SCARA; 3 ended SCARA tasks 1 and 2 at
#: μ = 1 on a level whose peaks between grid points kept moving).
REFINED_MAX_REFINEMENTS = 6

#: Refined levels in a row that may be worse than the best before the refinement stops
#: (SCARA task 2, μ = 1: 20 spans after three repairs 0.6 % slower than 11 spans; the next
#: level, refined from those 20 spans and started from the 11, goes on improving).
WORSE_LEVELS = 1

#: A limit over the whole move (the RMS current, eq. 14f) whose audited ratio on the best level
#: exceeds this joins the next level's NLP from its start [-] (below it, only when that level's
#: own audit finds it near its bound, ``lazy_means``): a finer family cuts T_f, and the RMS
#: current grows as T_f falls (UR5 lift: 0.93 at level 0's 0.679 s, 1.21 at the 0.554 s of
#: 6 spans solved without it, 300 IPOPT iterations and 30 s spent before the audit put it in).
#: On the pointwise derivatives of the refined levels (:mod:`emtraj.transcription.pointwise`)
#: its rows are quadrature sums that couple no two grid points.
MEANS_EAGER_RATIO = 0.5

#: Grid intervals per span by default (at μ < 1).
POINTS_PER_SEGMENT = 4

#: Grid intervals per span by default at μ = 1, where the plan rides its limits nearly
#: everywhere and their peaks between grid points call for more repairs (SCARA tasks 1 and 2:
#: T_f within 1.5 % and 1.3 % of the optimum with 4, 0.9 % and 0.4 % with 6, in the same
#: 60 s budget; at μ < 1, 6 intervals take up to twice as long for 0.1–0.3 % of J).
MIN_TIME_POINTS_PER_SEGMENT = 6

#: A refined level whose repairs end without a plan that passes the audit (its current peaking
#: between grid points, again and again, by up to 8 %) is solved once more on this many times
#: its grid intervals per span, as are the levels after it; a second failure ends the
#: refinement. UR5 base+wrists, 17 spans of 6 intervals: six repairs (8.3 %, 8.2 %, ... 1.7 %
#: over the current limit between grid points), then the refinement stopped at 10 spans'
#: 1.0093 s with half the time budget left.
DENSER_GRID = 2

#: The least wall time [s] a refined solve is given when the time budget is nearly spent.
MIN_SOLVE_SECONDS = 1.0

#: The share of the time budget kept for the second stage at μ = 1 [-]: the levels stop at
#: the rest, so that the whole plan ends within the budget (the second stage used to get 10 s
#: beyond it: 70 s for a 60 s budget on the UR5 and Panda moves).
SECOND_STAGE_SHARE = 0.15

#: When a refined level's repairs end (its refinements or the time budget) with no plan passing
#: the audit, its best run slowed down in time by at most this fraction [-] may pass instead
#: (:func:`emtraj.planning.planner.stretched`; not level 0, which tries its other starting guesses,
#: nor
#: the second stage, which keeps its plan otherwise).
LEVEL_STRETCH = 0.03

#: The least wall time [s] a second stage is given when the levels ran past their share.
SECOND_STAGE_MIN_SECONDS = 1.0

#: IPOPT options of the refined levels, which start from the previous level's optimum: also
#: stop where the objective has changed by less than 1e-4 (relative) in each of 10 iterations
#: in a row at an overall error below 1e-2 (IPOPT's "acceptable" level) and an iterate feasible
#: to 1e-6 (IPOPT's own acceptable violation, 1e-2, would hand the audit a plan 1 % over a
#: limit). Minimum time on a finer family gains most of its T_f in tens of iterations, then
#: creeps on for hundreds at 0.1 s each on the arms (Panda over top, 6 spans: 0.3934 ->
#: 0.3204 s in 50 iterations, 0.3190 s after 150 more); the next level goes on from where
#: this one stopped, and every plan is audited all the same. With 1e-6 that move's 6 spans
#: took the whole 55 s budget and the plan stayed on level 0's 0.3934 s; with 1e-4 it ended at
#: 0.3119 s on 10 spans (both measured with a form of the current rows not kept). With it and
#: :data:`LEVEL_SETTLE_RTOL` the SCARA's nine Table 2 cases stay within 0.5 % of the optimum
#: (``benchmarks/benchmark_adaptive.py``).
REFINED_IPOPT: Mapping[str, Any] = MappingProxyType({
    "max_iter": REFINED_MAX_ITER, "acceptable_tol": 1e-2, "acceptable_obj_change_tol": 1e-4,
    "acceptable_constr_viol_tol": 1e-6, "acceptable_iter": 10,
})

#: A refined level's IPOPT runs (and their repairs) also end once T (μ = 1) or J has stayed
#: within this fraction over 10 iterations at an iterate feasible to 1e-6 [-]
#: (:class:`~emtraj.transcription.deadline.Settled`): a plain rule where IPOPT's acceptable
#: test waits for its overall error too. Panda over top, 6 spans from level 0's 0.3934 s:
#: 3e-4 ends the run after 49 of IPOPT's 223 iterations at 0.3196 s (IPOPT: 0.3183 s), 1e-4
#: after 121 at 0.3186 s; the 20 s saved go to the finer levels, which start from it.
LEVEL_SETTLE_RTOL = 3e-4

#: Level 0's runs at μ = 1 also end once T has stayed within this fraction over 10 iterations,
#: below its starting guess's, at an iterate feasible to 1e-6 [-] (at μ < 1 they run to IPOPT's
#: end: a run from a starting guess can rest far above the optimum of J, see
#: :meth:`~emtraj.transcription.deadline.Settled.arm`). Level 0 only seeds the finer levels,
#: which go on from where it stopped: Panda fold lift, 3 segments from the guess's 0.431 s,
#: 58 of IPOPT's 193 iterations (3.8 s against 13.0 s) at 0.3442 s (IPOPT: 0.3395 s); the
#: 9 s saved took the plan from 6 spans' 0.3101 s to 12 spans' 0.3038 s in the 55 s budget.
#: The SCARA's tasks end on the same plans (their level 0 converges before it settles).
INITIAL_SETTLE_RTOL = LEVEL_SETTLE_RTOL

#: The second stage at μ = 1 keeps T_f within this fraction above the first stage's [-].
SECOND_STAGE_TOLERANCE = 1e-3

#: How far [-] the solver may leave the second stage's bound on T_f (its bound relaxation).
DURATION_BOUND_SLACK = 1e-7

#: The default relative improvement of J below which refinement stops [-].
DEFAULT_TOLERANCE = 2e-3

#: The default segment budget.
DEFAULT_MAX_SEGMENTS = 48

#: The default time budget [s] of the plan (Planner.plan's ``time_budget``): with loading the
#: robot and the last audits, a default plan on the UR5 and Panda moves ends within issue 10's
#: 60 s on this project's 2-core machine (with a 60 s budget they took 60.1–60.2 s; the arm plans
#: end at the budget or just before it, the SCARA's by the tolerance in 3–41 s).
DEFAULT_TIME_BUDGET = 55.0

#: Level 0 on the paper's quintic (:attr:`AdaptiveOptions.initial_family`): on the SCARA it
#: solves in under 1 s where 8 B-spline spans take 3–11 s (two starts, 100–400 IPOPT
#: iterations each), on the UR5 base swing in 2.6 s where 8 spans took 60–80 s, and the finer
#: B-spline levels started from it end as close to the optimum (nine SCARA cases side by side,
#: before the last changes of this module: median wall 13.5 s against 19 s, the same ratios to
#: the optimum within 0.5 %).
INITIAL_QUINTIC = "quintic"

#: The families level 0 may take.
INITIAL_FAMILIES = (INITIAL_QUINTIC, "bspline")

#: The ``spline`` argument that selects this strategy (``emtraj plan --spline adaptive``).
ADAPTIVE = "adaptive"


@dataclass(frozen=True)
class AdaptiveOptions:
    """How the adaptive strategy starts, refines and stops."""

    tolerance: float = DEFAULT_TOLERANCE
    """Stop at the first level whose J improves by less than this fraction [-]."""
    max_segments: int = DEFAULT_MAX_SEGMENTS
    """Segment budget: no level has more spans."""
    time_budget: float | None = None
    """Wall-time budget [s] of the whole plan: no new level or repair starts after it (at μ = 1
    after all but :data:`SECOND_STAGE_SHARE` of it, which the second stage has; None: no
    budget)."""
    degree: int = 5
    """Degree of the B-spline family (3 .. 7)."""
    continuity: int = MIN_CONTINUITY
    """Continuity order at every breakpoint (2 .. degree - 1); 2 lets the current rate jump."""
    initial_family: str = INITIAL_QUINTIC
    """Level 0's family: ``"quintic"``, the paper's C4 quintic (eq. 15) on
    :attr:`initial_segments` uniform segments, which the B-spline levels hold exactly (it needs
    :attr:`degree` >= 5); or ``"bspline"``, this B-spline family on uniform spans."""
    initial_segments: int = 3
    """Uniform segments of level 0."""
    max_levels: int = 8
    """Levels after level 0."""
    points_per_segment: int | None = None
    """Intervals of the optimiser's grid per span (an even number; None:
    :data:`POINTS_PER_SEGMENT`, or :data:`MIN_TIME_POINTS_PER_SEGMENT` at μ = 1) ..."""
    min_points: int = 64
    """... and at least about this many grid points in all."""
    second_stage: bool = True
    """At μ = 1, minimise the energy with T_f within :data:`SECOND_STAGE_TOLERANCE`."""
    baseline: bool = True
    """At μ = 1, audit the constant-limit profile (:mod:`emtraj.planning.baseline`); when it passes,
    start level 1 from it if it is faster than level 0, return it if it is faster than every
    level, and keep the second stage's T_f at or below it."""

    def check(self) -> None:
        """Raise TaskError naming the option that is out of range."""
        if self.initial_family not in INITIAL_FAMILIES:
            raise TaskError(f"initial_family {self.initial_family!r}: use "
                            + " or ".join(repr(f) for f in INITIAL_FAMILIES))
        if self.initial_family == INITIAL_QUINTIC and self.degree < 5:
            raise TaskError(f"initial_family 'quintic' needs degree >= 5 (got {self.degree}): a "
                            "B-spline of lower degree cannot hold a quintic; use "
                            "initial_family='bspline'")
        tol = self.tolerance
        if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not (
            math.isfinite(tol) and tol > 0.0
        ):
            raise TaskError(
                f"tolerance {tol!r}: the refinement tolerance must be a finite positive "
                "fraction (e.g. 0.002 for 0.2 %); 0 or less can never be reached"
            )
        if isinstance(self.max_segments, bool) or not isinstance(self.max_segments, int) or (
            self.max_segments < self.initial_segments
        ):
            raise TaskError(
                f"max_segments {self.max_segments!r}: the segment budget must be an integer "
                f">= {self.initial_segments} (the spans of the first level)"
            )
        budget = self.time_budget
        if budget is not None and (
            isinstance(budget, bool) or not isinstance(budget, (int, float))
            or not (math.isfinite(budget) and budget > 0.0)
        ):
            raise TaskError(f"time_budget {budget!r}: must be a finite positive number of s")


@dataclass(frozen=True)
class RefinementLevel:
    """One level of the refinement: its family and what it gave."""

    segments: int
    cost: float
    """Audited J of eq. (12) [s] (inf when no plan passed the audit)."""
    duration: float
    """T_f [s] of that plan (nan when none)."""
    feasible: bool
    solve_time: float
    """Solver wall time [s] of the level."""
    build_time: float
    """NLP and solver build time [s] of the level."""
    failure: str = ""
    """Why no plan of the level passed the audit (empty when one did), or that its plan passed
    only slowed down (:attr:`feasible`: its plan is a candidate, but the level counts as
    failed while the budget lasts)."""
    speed_hull: tuple[str, ...] = ()
    """The joints whose motor-speed limit the level's NLP held on p'(τ)'s control points
    somewhere (:mod:`emtraj.transcription.hull`)."""
    intervals: int = 0
    """Grid intervals per span of the level's NLP."""
    stretched: float = 1.0
    """The factor its plan was slowed down by to pass the audit (:data:`LEVEL_STRETCH`; 1:
    not)."""


def plan_adaptive(
    planner: Planner,
    task: Task,
    motors: MotorParameters,
    *,
    options: AdaptiveOptions,
    starts: Sequence[StartingGuess],
    solver: str = "ipopt",
    max_refinements: int = 6,
    derivatives: str = "auto",
    solver_options: Mapping[str, Any] | None = None,
) -> Solution:
    """The best audited plan of a checked task over refinement levels (module docstring).

    The returned :class:`~emtraj.Solution` has ``spline_kind = "bspline"`` and its family (or
    is level 0's quintic when no finer level improved on it); ``metadata`` holds ``"levels"``
    (one dict per :class:`RefinementLevel`), ``"tolerance"``, ``"tolerance_reached"`` (False
    when a budget stopped the refinement first) and ``"stopped_by"`` (``"tolerance"``,
    ``"max_segments"``, ``"time_budget"``, ``"levels"``, ``"no_split"``, ``"no_gain"``:
    :data:`WORSE_LEVELS` + 1 levels in a row were worse than the best, or
    ``"infeasible_level"``: a refined level passed no audit, also on :data:`DENSER_GRID` times
    its grid), ``"stretched"`` when the best level's plan passed the audit only slowed down
    (the factor, :data:`LEVEL_STRETCH`; after a second stage, that of its first stage), and at
    μ = 1 ``"second_stage"`` and ``"baseline"`` (:func:`_baseline_summary`;
    when ``"used"``, the plan is that profile, with ``stats.status``
    :data:`~emtraj.planning.baseline.BASELINE_STATUS`).

    Raises:
        TaskError: An option out of range.
        InfeasibleTrajectoryError: Level 0 gives no plan that passes the audit.
    """
    options.check()
    started = time.perf_counter()
    second_stage = task.mu == 1.0 and options.second_stage
    # the levels' share of the time budget (the second stage has the rest)
    levels_budget = options if options.time_budget is None or not second_stage else (
        dataclasses.replace(options, time_budget=options.time_budget * (1 - SECOND_STAGE_SHARE)))
    family: Spline = (
        make_spline(INITIAL_QUINTIC, options.initial_segments)
        if options.initial_family == INITIAL_QUINTIC
        else BSplineFamily.uniform(options.initial_segments, options.degree, options.continuity))
    guesses = [planner.starting_guess(family, task, motors, s, i) for i, s in enumerate(starts)]
    peer, pacing = _baseline(planner, task, motors, options, solver) if (
        task.mu == 1.0 and options.baseline) else (None, np.zeros(0))
    common: dict[str, Any] = {"solver": solver, "motors": motors, "derivatives": derivatives,
                              "max_refinements": max_refinements, "tightening": "local",
                              "lazy_means": True}
    levels: list[RefinementLevel] = []
    best: FamilyRun | None = None
    best_options = solver_options
    stopped_by = "levels"
    carried: dict[str, Any] = {}  # the best level's duals and means, for the next
    worse = 0  # levels in a row worse than the best
    first_starts = 0  # the starting guesses level 0 was solved from
    density = 1  # grid intervals per span, times _intervals' (DENSER_GRID after a failure)
    unseeded = None  # the level refined from level 0, while a level seeded from the peer runs
    seeded_from_peer = False  # whether level 1 started from the constant-limit profile
    slowed: tuple[FamilyRun, Mapping[str, Any] | None] | None = None  # a failed level's stretch
    for level in range(options.max_levels + 1):
        report("level", f"adaptive refinement, level {level}: {_label(family)}, "
               f"{family.segments} segments")
        level_options, level_common = solver_options, common
        if level > 0:
            level_options = _refined_options(solver, solver_options, levels_budget, started)
            level_common = common | {"max_refinements": min(max_refinements,
                                                            REFINED_MAX_REFINEMENTS),
                                     "settle": LEVEL_SETTLE_RTOL, "stretch": LEVEL_STRETCH}
        elif task.mu == 1.0:
            level_common = common | {"settle": INITIAL_SETTLE_RTOL}
        intervals = _intervals(family, options, task.mu, density)
        failure = ""
        try:
            run = _solve_level(
                planner, task, family, intervals, guesses,
                first=level == 0, solver_options=level_options, warm=True,
                deadline=_deadline(levels_budget, started) if level else None,
                unfinished=level > 0,
                **(level_common | carried),
            )
        except InfeasibleTrajectoryError as exc:
            if best is None:
                raise
            failure = str(exc)
            levels.append(RefinementLevel(family.segments, math.inf, math.nan, False, 0.0, 0.0,
                                          failure, intervals=intervals))
        else:
            factor = run.solution.metadata.get("stretched")
            if factor is not None and best is not None and (
                    unseeded is not None or density == 1) and not _spent(levels_budget, started):
                # its repairs ran out before the budget did: the level counts as failed (the
                # unseeded level or the denser grid runs next, from the best so far), its plan
                # slowed down is a candidate at the end
                failure = (f"passed the audit only slowed down by {100 * (factor - 1):.2f} % "
                           "(its repairs ran out)")
                levels.append(_level(planner, run, intervals, failure))
                if slowed is None or run.solution.cost < slowed[0].solution.cost:
                    slowed = (run, level_options)
        if failure:
            assert best is not None  # level 0 without a plan raised; a slowed one is a plan
            if _spent(levels_budget, started):
                stopped_by = "time_budget"
                break
            if unseeded is not None:
                # the level seeded from the constant-limit profile passed no audit: the level
                # refined from level 0 instead
                family, guesses = unseeded
                unseeded = None
                report("level", f"the seeded level passed no audit; {family.segments} segments "
                       "refined from level 0")
                carried = _carried(planner, best, family,
                                   _intervals(family, options, task.mu, density))
                continue
            if density == 1:
                # its peaks between grid points outran the repairs: the same family again, on
                # a denser grid (and the levels after it), from the same start
                density = DENSER_GRID
                denser = _intervals(family, options, task.mu, density)
                report("level", f"{family.segments} segments: no audited plan on {intervals} "
                       f"grid intervals per span; again on {denser}")
                assert isinstance(family, BSplineFamily)  # level 0 failing raised above
                carried = _carried(planner, best, family, denser)
                continue
            # a second refined level that passes no audit ends the refinement: the best stands
            stopped_by = "infeasible_level"
            break
        unseeded = None
        outcome = run.solution
        if level == 0:
            first_starts = outcome.stats.starts
        levels.append(_level(planner, run, intervals))
        previous = best
        if best is None or outcome.cost < best.solution.cost:
            best, best_options = run, level_options
        gain = math.inf if previous is None else (
            (previous.solution.cost - outcome.cost) / abs(previous.solution.cost))
        # a level worse than the best (its repairs tightened the grid more than its spans
        # gained) is refined once more, from the best plan: only a second one stops
        worse = worse + 1 if gain < 0.0 else 0
        # a level cut short by its cap or the budget has not shown what its family gains
        # (Panda base swing: 34 spans given the budget's last 1.3 s, 0.005 % under 21 spans)
        if 0.0 <= gain < options.tolerance and not run.cut_short:
            stopped_by = "tolerance"
            break
        if worse > WORSE_LEVELS:
            stopped_by = "no_gain"
            break
        if _spent(levels_budget, started):
            stopped_by = "time_budget"
            break
        source = outcome if worse else best.solution
        refined = _refine(source, options)
        if refined is None:
            stopped_by = ("max_segments" if source.segments >= options.max_segments
                          else "no_split")
            break
        guesses = [(best.solution.duration,
                    refined.project(best.solution.spline, best.solution.waypoints)[1:-1])]
        if level == 0 and peer is not None and peer.feasible and peer.cost < best.solution.cost:
            # a speed-bound move: level 1 starts from the profile, which level 0 could not reach
            seeded = _seeded(refined, peer, pacing)
            if seeded is not None and seeded[0].segments <= options.max_segments:
                report("level", f"level 1 seeded from the constant-limit profile "
                       f"({peer.duration:.4g} s; level 0: {best.solution.duration:.4g} s)")
                unseeded = (refined, guesses)
                refined, guesses = seeded[0], [seeded[1]]
                seeded_from_peer = True
        carried = _carried(planner, best, refined,
                           _intervals(refined, options, task.mu, density))
        family = refined
    assert best is not None
    if slowed is not None and slowed[0].solution.cost < best.solution.cost:
        best, best_options = slowed
    metadata: dict[str, Any] = {
        "levels": [dataclasses.asdict(level) for level in levels],
        "tolerance": options.tolerance,
        "tolerance_reached": stopped_by == "tolerance",
        "stopped_by": stopped_by,
    }
    solve_time = sum(level.solve_time for level in levels)
    build_time = sum(level.build_time for level in levels)
    solution = best.solution
    if peer is not None:
        metadata["baseline"] = _baseline_summary(peer, used=peer.feasible
                                                 and peer.cost < solution.cost,
                                                 seeded=seeded_from_peer)
        if metadata["baseline"]["used"]:
            report("baseline", f"the constant-limit profile ({peer.duration:.4g} s) is faster "
                   f"than the refinement's best ({solution.duration:.4g} s): it is the plan")
            solution, second_stage = peer, False
            metadata["second_stage"] = {"applied": False, "reason": "the plan is the "
                                        "constant-limit profile", "tolerance":
                                        SECOND_STAGE_TOLERANCE}
    if second_stage:
        report("second_stage", f"second stage: least energy within "
               f"{100 * SECOND_STAGE_TOLERANCE:g} % of the minimum time")
        # on the best level's NLP and solver (no rebuild) if its IPOPT wall-time cap fits in
        # what is left of the budget (at least SECOND_STAGE_MIN_SECONDS), else rebuilt with
        # that cap (level 0's solver has none)
        floor = SECOND_STAGE_MIN_SECONDS
        if options.time_budget is not None and not _wall_cap(best_options) <= max(
            floor, options.time_budget - (time.perf_counter() - started)
        ):
            best_options = _refined_options(solver, solver_options, options, started, floor)
        deadline = _deadline(options, started)
        if deadline is not None:
            deadline = max(deadline, time.perf_counter() + floor)
        ceiling = peer.duration if peer is not None and peer.feasible else math.inf
        solution, second = _second_stage(planner, task, best, common, best_options, deadline,
                                         ceiling)
        metadata["second_stage"] = second
        if "stretched" in best.solution.metadata:
            # the plan stays within the tolerance of a first stage that was slowed down
            metadata["stretched"] = best.solution.metadata["stretched"]
        solve_time += second.get("solve_time", 0.0)
        build_time += second.get("build_time", 0.0)
    stats = dataclasses.replace(
        solution.stats, solve_time=solve_time, build_time=build_time,
        segments_tried=len(levels), starts=first_starts,
    )
    return dataclasses.replace(solution, stats=stats, metadata=solution.metadata | metadata)


def _level(planner: Planner, run: FamilyRun, intervals: int, failure: str = ""
           ) -> RefinementLevel:
    """The record of a level whose run gave a plan (``failure``: why it still counts as
    failed).
    """
    plan = run.solution
    return RefinementLevel(
        plan.segments, plan.cost, plan.duration, True, plan.stats.solve_time,
        plan.stats.build_time, failure,
        speed_hull=tuple(planner.robot.joint_names[j] for j in run.speed_hull.joints),
        intervals=intervals, stretched=plan.metadata.get("stretched", 1.0))


def _solve_level(planner: Planner, task: Task, family: Spline, intervals: int,
                 guesses: Sequence[tuple[float, np.ndarray]], *, first: bool, **options: Any
                 ) -> FamilyRun:
    """One level's :meth:`~emtraj.planning.planner.Planner.solve_family`. Level 0 (``first``) is
    solved
    from the first starting guess alone, and from the others only when that gives no audited
    plan: on the UR5 lift, Panda over top and Panda fold lift both guesses led to the same T_f
    (to 5 digits), and the second took as long again (fold lift: 8.7 and 5.9 s); with one (and
    the other changes of the same day) the SCARA's nine Table 2 cases stay within 0.5 % of the
    optimum, seven on the same plans to 4 digits, two 0.01–0.04 % shorter.
    """
    if not first or len(guesses) < 2:
        return planner.solve_family(task, family, intervals, guesses, **options)
    try:
        return planner.solve_family(task, family, intervals, guesses[:1], **options)
    except InfeasibleTrajectoryError:
        report("start", "level 0: no audited plan from the first starting guess; "
               f"trying the other {len(guesses) - 1}")
        return planner.solve_family(task, family, intervals, guesses[1:], **options)


def _carried(planner: Planner, run: FamilyRun, family: BSplineFamily, intervals: int
             ) -> dict[str, Any]:
    """What the next level's solve takes from the best run so far: its limits over the move
    (once they joined the NLP they stay; they join now if one of them reached
    :data:`MEANS_EAGER_RATIO`), its speed hull (it stays too) and its multipliers, carried to
    the new grid (:func:`~emtraj.transcription.carry.carried_multipliers`). Its row tightening
    is not carried: on the finer grid the old peaks between points are mostly grid points, and
    the old factors cost T_f (SCARA task 3, μ = 1: 0.8124 s with them, 0.8090 s without).
    """
    means = run.means or any(c.over_the_move and c.ratio > MEANS_EAGER_RATIO
                             for c in run.solution.audit.checks)
    problem = planner.family_problem(family, intervals, means=means, speed_hull=run.speed_hull)
    out: dict[str, Any] = {"lazy_means": not means, "speed_hull": run.speed_hull}
    if run.result.lam_x is not None and run.result.lam_g is not None:
        out["multipliers"] = [carried_multipliers(problem, run.problem, run.result.lam_x,
                                                  run.result.lam_g)]
    return out


def _baseline(planner: Planner, task: Task, motors: MotorParameters,
              options: AdaptiveOptions, solver: str) -> tuple[Solution | None, np.ndarray]:
    """The constant-limit profile of the task as a plan, audited, and the phase switches
    [normalised time] of the joints that set its T (None when no constant acceleration limit
    exists: a joint's peak torque does not cover its worst gravity torque and friction).
    """
    try:
        profile = jerk_limited_profile(task.start, task.goal,
                                       constant_limits(planner.robot, motors))
    except TaskError as exc:
        report("baseline", f"no constant-limit profile: {exc}")
        return None, np.zeros(0)
    peer = constant_limit_solution(
        planner.robot, profile, task.mu, motors, planner.constraints, planner.audit_friction,
        options.points_per_segment or MIN_TIME_POINTS_PER_SEGMENT, options.min_points, solver)
    verdict = "passes" if peer.feasible else "fails"
    report("baseline", f"constant-limit profile: T_f = {peer.duration:.4g} s, {verdict} the "
           "audit")
    return peer, profile.pacing_switches


def _seeded(refined: BSplineFamily, peer: Solution, switches: np.ndarray
            ) -> tuple[BSplineFamily, tuple[float, np.ndarray]] | None:
    """Level 1's family and starting guess from the constant-limit profile ``peer``: the family
    refined from level 0 with the phase switches of the joints that set the profile's T
    (``switches``, normalised time) added where they are at least :data:`MIN_SPAN_SECONDS`
    from every breakpoint kept, and the profile projected on it (least squares: the stretched
    joints' switches are left out). With every joint's switches the family grows too large
    for the budget (Panda reach: 35 spans at level 1, no plan better than the profile in 55 s;
    with the pacing joints' only, 7 spans, then 12 and 20: 0.4734 s), and spans of a few μs
    where two joints switch nearly together make the NLP ill-conditioned. None when the
    profile is not a B-spline.
    """
    if not isinstance(peer.spline, BSplineFamily):
        return None
    kept = list(refined.knot_fractions)
    for x in switches:
        if np.min(np.abs(np.asarray(kept) - x)) * peer.duration >= MIN_SPAN_SECONDS:
            kept.append(float(x))
    family = refined.with_breakpoints(np.sort(kept))
    return family, (peer.duration, family.project(peer.spline, peer.waypoints)[1:-1])


def _baseline_summary(peer: Solution, used: bool, seeded: bool) -> dict[str, Any]:
    """``metadata["baseline"]``: the profile's T_f [s], whether it passed the audit, its worst
    ratio to a limit (constraint, joint, ratio), whether level 1 started from it and whether
    it is the plan.
    """
    worst = max(peer.audit.checks, key=lambda c: c.ratio)
    return {"duration": peer.duration, "feasible": peer.feasible, "seeded": seeded, "used": used,
            "worst": {"constraint": worst.constraint, "joint": worst.joint,
                      "ratio": worst.ratio}}


def _label(family: Spline) -> str:
    return "B-spline" if isinstance(family, BSplineFamily) else f"{family.kind} spline"


def _deadline(options: AdaptiveOptions, started: float) -> float | None:
    """The instant (:func:`time.perf_counter`, s) the time budget ends (None: no budget)."""
    return None if options.time_budget is None else started + options.time_budget


def _wall_cap(solver_options: Mapping[str, Any] | None) -> float:
    """IPOPT's ``max_wall_time`` [s] in solver options (inf when unset)."""
    ipopt = (solver_options or {}).get("ipopt") or {}
    return float(ipopt.get("max_wall_time", math.inf))


def _spent(options: AdaptiveOptions, started: float) -> bool:
    """Whether the time budget is used up."""
    return options.time_budget is not None and (
        time.perf_counter() - started >= options.time_budget)


def _refined_options(
    solver: str, solver_options: Mapping[str, Any] | None, options: AdaptiveOptions,
    started: float, floor: float = 0.0,
) -> Mapping[str, Any] | None:
    """A refined level's solver options: :data:`REFINED_IPOPT`, and IPOPT's wall time capped
    at what is left of the time budget, at least ``floor`` [s] (each level has a new NLP, so a
    new cap costs nothing); the caller's options win.
    """
    if solver != "ipopt":
        return solver_options
    ipopt = dict(REFINED_IPOPT)
    if options.time_budget is not None:
        left = options.time_budget - (time.perf_counter() - started)
        ipopt["max_wall_time"] = max(left, floor, MIN_SOLVE_SECONDS)
    return merged({"ipopt": ipopt}, solver_options)


def _intervals(family: Spline, options: AdaptiveOptions, mu: float, density: int = 1) -> int:
    """Grid intervals per span: at least ``points_per_segment`` (by default
    :data:`POINTS_PER_SEGMENT`, :data:`MIN_TIME_POINTS_PER_SEGMENT` at μ = 1), and about
    ``min_points`` in all; ``density`` times that (an even number).
    """
    least = options.points_per_segment or (
        MIN_TIME_POINTS_PER_SEGMENT if mu == 1.0 else POINTS_PER_SEGMENT)
    per_segment = density * max(least, int(np.ceil(options.min_points / family.segments)))
    return per_segment + per_segment % 2


def _event_times(solution: Solution) -> np.ndarray:
    """Times [s] where a joint's current, voltage or current-rate ratio crosses
    :data:`ACTIVE_RATIO` on the dense audit grid, and where each audited ratio peaks.
    """
    t = solution.audit_times()
    signals = solution.evaluate(t)
    motors = solution.motors
    limits = {"current": motors.current_limit, "voltage": motors.voltage_limit,
              "current_rate": motors.current_rate_limit}
    times: list[float] = []
    for name in SWITCHING_LIMITS:
        ratio = np.abs(np.asarray(getattr(signals, name)) / np.asarray(limits[name]))
        active = ratio > ACTIVE_RATIO
        change = np.flatnonzero(np.any(active[1:] != active[:-1], axis=1))
        times.extend(0.5 * (t[change] + t[change + 1]))
    times.extend(c.time for c in solution.audit.checks if not c.over_the_move)
    return np.unique(np.asarray(times, dtype=float))


def _refine(best: Solution, options: AdaptiveOptions) -> BSplineFamily | None:
    """The best level's family with every span that holds a switching event split at its
    middle (None when no span can be split within the budget); the quintic of level 0 as the
    B-spline of the options' degree and continuity on its knots, which holds it exactly.
    """
    family = best.spline
    if not isinstance(family, BSplineFamily):
        family = BSplineFamily(options.degree, family.knot_fractions, options.continuity)
    duration = best.duration
    events = _event_times(best) / duration
    s = family.knot_fractions
    spans = np.unique(np.clip(np.searchsorted(s, events, side="right") - 1, 0,
                              family.segments - 1))
    spans = spans[np.diff(s)[spans] * duration > 2 * MIN_SPAN_SECONDS]
    room = options.max_segments - family.segments
    if room <= 0 or spans.size == 0:
        return None
    if spans.size > room:  # keep the longest spans
        spans = spans[np.argsort(-np.diff(s)[spans], kind="stable")[:room]]
    return family.with_breakpoints(np.union1d(s, 0.5 * (s[spans] + s[spans + 1])))


def _second_stage(
    planner: Planner, task: Task, first_run: FamilyRun, common: dict[str, Any],
    solver_options: Mapping[str, Any] | None, deadline: float | None,
    ceiling: float = math.inf,
) -> tuple[Solution, dict[str, Any]]:
    """Minimise the energy of eq. (12) with T_f in [T*, T* (1 + tolerance)] on the NLP of the
    minimum-time run ``first_run``, started from its primal-dual point and row tightening; its
    plan if that fails the audit or stops after ``deadline`` (:func:`time.perf_counter`, s).
    T_f also stays at most ``ceiling`` [s] (the constant-limit profile's, when it passed the
    audit: a plan within the tolerance of the minimum is never slower than it).
    """
    first = first_run.solution
    bounds = (first.duration, max(first.duration, min(
        first.duration * (1.0 + SECOND_STAGE_TOLERANCE), ceiling)))
    energy_task = dataclasses.replace(task, mu=0.0)
    family = first.spline
    # the same NLP: its row tightening and multipliers hold as they are (the multipliers are
    # those of the minimum-time objective; with them IPOPT stays near the first plan)
    warm: dict[str, Any] = {"row_scale": first_run.row_scale, "lazy_means": not first_run.means,
                            "speed_hull": first_run.speed_hull,
                            "extra_points": first_run.problem.extra_points}
    if first_run.result.lam_x is not None and first_run.result.lam_g is not None:
        warm["multipliers"] = [(first_run.result.lam_x, first_run.result.lam_g)]
    try:
        second = planner.solve_family(
            energy_task, family, first_run.problem.intervals_per_segment,
            [(first.duration, first.waypoints[1:-1])], duration_bounds=bounds,
            solver_options=solver_options, warm=True, deadline=deadline, unfinished=True,
            **(common | warm),
        ).solution
    except InfeasibleTrajectoryError as exc:
        return first, {"applied": False, "reason": str(exc), "tolerance":
                       SECOND_STAGE_TOLERANCE}
    if not second.duration <= bounds[1] * (1.0 + DURATION_BOUND_SLACK):
        return first, {"applied": False, "reason": "T_f left its bound",
                       "tolerance": SECOND_STAGE_TOLERANCE}
    audit = dataclasses.replace(second.audit, cost=second.duration)
    info = {"applied": True, "tolerance": SECOND_STAGE_TOLERANCE,
            "first_stage_duration": first.duration, "first_stage_energy": first.energy,
            "solve_time": second.stats.solve_time, "build_time": second.stats.build_time}
    return dataclasses.replace(second, mu=1.0, cost=second.duration, audit=audit), info
