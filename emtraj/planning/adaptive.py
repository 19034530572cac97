"""The adaptive strategy: a B-spline family that grows where the motors switch.

The paper's families (a C4 quintic or C2 cubic on a few uniform knots) cannot follow the
minimum-time optimum of an electro-mechanical arm: it is bang-bang in current, with ramps of a
few ms under the current-rate bound (eq. 14e) and arcs on the voltage bound (eq. 14d). This
strategy plans with a :class:`~emtraj.splines.bspline.BSplineFamily` (by default a quintic only
C2 at its breakpoints, so that jerk, current rate and voltage may jump) and refines it by
levels, each solved and audited like a fixed family (:mod:`.family`):

1. level 0 is the paper's quintic on a few uniform segments, solved from the first starting
   guess (from the others when it gives no audited plan); a C4 quintic *is* a C2 quintic
   B-spline on the same breakpoints, so the next level starts from it exactly;
2. each next level splits, at its middle, every span in which a limit of eq. (14) changes
   activity or where the audit found a joint's largest ratio (:func:`refined_family`), and
   starts from the last level's plan projected on it (inserting breakpoints only enlarges a
   B-spline space, Boehm 1980) and its multipliers (:mod:`emtraj.transcription.carry`);
3. it stops at the first level whose audited J of eq. (12) improves on the best by less than
   the tolerance, or at a budget (:class:`StopReason`), and returns the best audited plan of
   all levels: never worse than level 0.

A refined level left without an audited plan is solved again on a denser grid; at μ = 1 the
constant-limit baseline (:mod:`.baseline`) may seed level 1 or be the plan, and a second stage
(:mod:`.second_stage`) minimises the energy with T_f within a tolerance of the minimum, so that
idle joints stay still. :class:`AdaptivePlan` holds the levels' state; its transitions are named
(:meth:`~AdaptivePlan.after_failure`, :meth:`~AdaptivePlan.after_success`,
:meth:`~AdaptivePlan.next_family`, :meth:`~AdaptivePlan.finish`). It talks to a
:class:`FamilySolver` (the planner, or a test's stand-in), never to the planner's internals.
Why the constants have their values: ``docs/adaptive.md``.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from ..errors import InfeasibleTrajectoryError, TaskError
from ..model.motors import MotorParameters
from ..model.robot import Robot
from ..ocp import Task
from ..ocp.options import merged
from ..splines.bspline import MIN_CONTINUITY, BSplineFamily
from ..splines.polynomial import Spline, make_spline
from ..support import clock
from ..support.parsing import check_number
from ..support.progress import report
from ..transcription.carry import carried_multipliers
from .baseline import constant_limit_solution, constant_limits, jerk_limited_profile
from .family import FamilyRun, FamilySolver, SolveSettings, Tightening, WarmStart
from .second_stage import SECOND_STAGE_TOLERANCE, second_stage, wall_cap
from .solution import Solution
from .starts import StartingGuess

#: A joint's ratio to its current, voltage or current-rate limit above this counts as the
#: limit being active [-]; a span in which activity changes is split.
ACTIVE_RATIO = 0.98

#: Spans shorter than this [s] are not split further (the SCARA's current ramps take 1–2 ms).
MIN_SPAN_SECONDS = 2.5e-4

#: The limits whose switches drive the refinement (eq. 14c, d, e).
SWITCHING_LIMITS = ("current", "voltage", "current_rate")

#: IPOPT iterations allowed at a refined level (it starts from the previous level's optimum).
REFINED_MAX_ITER = 1000

#: Audit failures repaired within a refined level (level 0 gets the planner's
#: ``max_refinements``).
REFINED_MAX_REFINEMENTS = 6

#: Refined levels in a row that may be worse than the best before the refinement stops.
WORSE_LEVELS = 1

#: A limit over the whole move (the RMS current, eq. 14f) whose audited ratio on the best level
#: exceeds this joins the next level's NLP from its start [-] (below it, only when that level's
#: own audit finds it near its bound): the RMS current grows as a finer family cuts T_f.
MEANS_EAGER_RATIO = 0.5

#: Grid intervals per span by default (at μ < 1).
POINTS_PER_SEGMENT = 4

#: Grid intervals per span by default at μ = 1, where the plan rides its limits nearly
#: everywhere and their peaks between grid points call for more repairs.
MIN_TIME_POINTS_PER_SEGMENT = 6

#: A refined level whose repairs end without an audited plan is solved once more on this many
#: times its grid intervals per span, as are the levels after it; a second failure ends the
#: refinement.
DENSER_GRID = 2

#: The least wall time [s] a refined solve is given when the time budget is nearly spent.
MIN_SOLVE_SECONDS = 1.0

#: The share of the time budget kept for the second stage at μ = 1 [-]: the levels stop at the
#: rest, so that the whole plan ends within the budget.
SECOND_STAGE_SHARE = 0.15

#: When a refined level's repairs end with no plan passing the audit, its best run slowed down
#: in time by at most this fraction [-] may pass instead (not level 0, which tries its other
#: starting guesses, nor the second stage, which keeps its first plan otherwise).
LEVEL_STRETCH = 0.03

#: The least wall time [s] a second stage is given when the levels ran past their share.
SECOND_STAGE_MIN_SECONDS = 1.0

#: IPOPT options of the refined levels, which start from the previous level's optimum: also
#: stop where the objective has changed by less than 1e-4 (relative) in each of 10 iterations
#: at an overall error below 1e-2 and an iterate feasible to 1e-6 (IPOPT's own acceptable
#: violation, 1e-2, would hand the audit a plan 1 % over a limit).
REFINED_IPOPT: Mapping[str, Any] = MappingProxyType({
    "max_iter": REFINED_MAX_ITER, "acceptable_tol": 1e-2, "acceptable_obj_change_tol": 1e-4,
    "acceptable_constr_viol_tol": 1e-6, "acceptable_iter": 10,
})

#: A refined level's IPOPT runs (and their repairs) also end once T (μ = 1) or J has stayed
#: within this fraction over 10 iterations at an iterate feasible to 1e-6 [-]
#: (:class:`~emtraj.transcription.deadline.Settled`).
LEVEL_SETTLE_RTOL = 3e-4

#: Level 0's runs at μ = 1 also end once T has settled so [-] (at μ < 1 they run to IPOPT's
#: end: a run from a starting guess can rest far above the optimum of J). Level 0 only seeds
#: the finer levels, which go on from where it stopped.
INITIAL_SETTLE_RTOL = LEVEL_SETTLE_RTOL

#: The default relative improvement of J below which refinement stops [-].
DEFAULT_TOLERANCE = 2e-3

#: The default segment budget.
DEFAULT_MAX_SEGMENTS = 48

#: The default time budget [s] of the plan (:meth:`~emtraj.planning.planner.Planner.plan`'s
#: ``time_budget``), a safety cap on the wall time.
DEFAULT_TIME_BUDGET = 55.0

#: Level 0 on the paper's quintic (:attr:`AdaptiveOptions.initial_family`): it solves in a
#: fraction of the time of uniform B-spline spans, and the finer levels end as close to the
#: optimum.
INITIAL_QUINTIC = "quintic"

#: The families level 0 may take.
INITIAL_FAMILIES = (INITIAL_QUINTIC, "bspline")

#: The ``spline`` argument that selects this strategy (``emtraj plan --spline adaptive``).
ADAPTIVE = "adaptive"


class StopReason(enum.StrEnum):
    """Why the refinement stopped (``metadata["stopped_by"]``, written as its value)."""

    TOLERANCE = "tolerance"
    """A level improved J by less than the tolerance."""
    MAX_SEGMENTS = "max_segments"
    """The next level would exceed the segment budget."""
    TIME_BUDGET = "time_budget"
    """The wall-time cap was reached."""
    LEVELS = "levels"
    """Every level of :attr:`AdaptiveOptions.max_levels` was solved."""
    NO_SPLIT = "no_split"
    """No span holds a switching event longer than twice :data:`MIN_SPAN_SECONDS`."""
    NO_GAIN = "no_gain"
    """:data:`WORSE_LEVELS` + 1 levels in a row were worse than the best."""
    INFEASIBLE_LEVEL = "infeasible_level"
    """A refined level passed no audit, also on :data:`DENSER_GRID` times its grid."""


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
    """At μ = 1, audit the constant-limit profile (:mod:`.baseline`); when it passes, start
    level 1 from it if it is faster than level 0, return it if it is faster than every level,
    and keep the second stage's T_f at or below it."""

    def check(self) -> None:
        """Raise TaskError naming the option that is out of range."""
        if self.initial_family not in INITIAL_FAMILIES:
            raise TaskError(f"initial_family {self.initial_family!r}: use "
                            + " or ".join(repr(f) for f in INITIAL_FAMILIES))
        if self.initial_family == INITIAL_QUINTIC and self.degree < 5:
            raise TaskError(f"initial_family 'quintic' needs degree >= 5 (got {self.degree}): a "
                            "B-spline of lower degree cannot hold a quintic; use "
                            "initial_family='bspline'")
        check_number(self.tolerance, "tolerance (the refinement tolerance, a fraction such as "
                     "0.002 for 0.2 %; 0 or less can never be reached)", TaskError, low=0.0,
                     low_open=True)
        if isinstance(self.max_segments, bool) or not isinstance(self.max_segments, int) or (
            self.max_segments < self.initial_segments
        ):
            raise TaskError(
                f"max_segments {self.max_segments!r}: the segment budget must be an integer "
                f">= {self.initial_segments} (the spans of the first level)"
            )
        if self.time_budget is not None:
            check_number(self.time_budget, "time_budget", TaskError, low=0.0, low_open=True,
                         unit="s")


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


@dataclass(frozen=True)
class Carried:
    """What the next level's solve takes from the best run so far (:func:`carried`)."""

    lazy_means: bool = True
    start: WarmStart = WarmStart()


@dataclass(frozen=True)
class Peer:
    """The constant-limit profile as an audited plan, and the phase switches [normalised time]
    of the joints that set its T (:func:`baseline_peer`).
    """

    solution: Solution
    pacing: np.ndarray


def plan_adaptive(
    planner: FamilySolver,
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
    when a budget stopped the refinement first), ``"stopped_by"`` (a :class:`StopReason`),
    ``"stretched"`` when the best level's plan passed the audit only slowed down (the factor,
    :data:`LEVEL_STRETCH`; after a second stage, that of its first stage), and at μ = 1
    ``"second_stage"`` and ``"baseline"`` (:func:`baseline_summary`; when ``"used"``, the plan
    is that profile, with ``stats.status`` :data:`~emtraj.planning.baseline.BASELINE_STATUS`).

    Raises:
        TaskError: An option out of range.
        InfeasibleTrajectoryError: Level 0 gives no plan that passes the audit.
    """
    options.check()
    base = SolveSettings(solver=solver, derivatives=derivatives,
                         solver_options=solver_options, max_refinements=max_refinements,
                         tightening=Tightening.LOCAL, lazy_means=True)
    return AdaptivePlan(planner, task, motors, options, base, starts).run()


@dataclass
class AdaptivePlan:
    """The levels of one adaptive plan: their state in the fields, the run a loop over named
    transitions (module docstring).
    """

    planner: FamilySolver
    task: Task
    motors: MotorParameters
    options: AdaptiveOptions
    base: SolveSettings
    """The settings every solve shares (the caller's solver, derivatives, options)."""
    starts: Sequence[StartingGuess]
    budget: clock.Budget = field(init=False)
    levels_budget: clock.Budget = field(init=False)
    """The levels' share of the budget (at μ = 1 the second stage has the rest)."""
    family: Spline = field(init=False)
    guesses: list[tuple[float, np.ndarray]] = field(init=False)
    peer: Peer | None = field(init=False, default=None)
    levels: list[RefinementLevel] = field(init=False, default_factory=list)
    best: FamilyRun | None = field(init=False, default=None)
    best_options: Mapping[str, Any] | None = field(init=False, default=None)
    """The solver options the best level was solved with (the second stage reuses its NLP)."""
    stopped_by: StopReason = field(init=False, default=StopReason.LEVELS)
    carried: Carried = field(init=False, default=Carried())
    worse: int = field(init=False, default=0)
    """Levels in a row worse than the best."""
    first_starts: int = field(init=False, default=0)
    """The starting guesses level 0 was solved from."""
    density: int = field(init=False, default=1)
    """Grid intervals per span, times :func:`intervals_per_span`'s (:data:`DENSER_GRID`
    after a failure)."""
    unseeded: tuple[Spline, list[tuple[float, np.ndarray]]] | None = field(init=False,
                                                                            default=None)
    """The level refined from level 0, while a level seeded from the peer runs."""
    seeded_from_peer: bool = field(init=False, default=False)
    slowed: tuple[FamilyRun, Mapping[str, Any] | None] | None = field(init=False, default=None)
    """A failed level's plan slowed down, and its solver options: a candidate at the end."""

    def run(self) -> Solution:
        """Solve level after level until a :class:`StopReason`, then :meth:`finish`."""
        self.start()
        for level in range(self.options.max_levels + 1):
            report("level", f"adaptive refinement, level {level}: {label(self.family)}, "
                   f"{self.family.segments} segments")
            run, level_options, failure = self.solve_level(level)
            if failure:
                stop = self.after_failure()
            else:
                assert run is not None
                stop = (self.after_success(level, run, level_options)
                        or self.next_family(level, run))
            if stop is not None:
                self.stopped_by = stop
                break
        return self.finish()

    # -- the transitions ---------------------------------------------------------------------

    def start(self) -> None:
        """Level 0's family and guesses, the budget, and at μ = 1 the constant-limit peer."""
        self.budget = clock.Budget.start(self.options.time_budget)
        self.levels_budget = (self.budget.share(1 - SECOND_STAGE_SHARE)
                              if self.second_stage_due() else self.budget)
        options = self.options
        self.family = (
            make_spline(INITIAL_QUINTIC, options.initial_segments)
            if options.initial_family == INITIAL_QUINTIC
            else BSplineFamily.uniform(options.initial_segments, options.degree,
                                       options.continuity))
        self.guesses = [self.planner.starting_guess(self.family, self.task, self.motors, s, i)
                        for i, s in enumerate(self.starts)]
        if self.task.mu == 1.0 and options.baseline:
            self.peer = baseline_peer(self.planner, self.task, self.motors, options,
                                      self.base.solver)

    def solve_level(self, level: int
                    ) -> tuple[FamilyRun | None, Mapping[str, Any] | None, str]:
        """Solve the current family: its run, its solver options and why it counts as failed
        (empty: it did not); a level without a plan is recorded here.

        Raises:
            InfeasibleTrajectoryError: Level 0 gives no audited plan.
        """
        level_options, settings = self.level_settings(level)
        intervals = intervals_per_span(self.family, self.options, self.task.mu, self.density)
        settings = dataclasses.replace(settings, lazy_means=self.carried.lazy_means)
        try:
            run = self.solve_family(settings, intervals, first=level == 0)
        except InfeasibleTrajectoryError as exc:
            if self.best is None:
                raise
            self.levels.append(RefinementLevel(self.family.segments, math.inf, math.nan, False,
                                               0.0, 0.0, str(exc), intervals=intervals))
            return None, level_options, str(exc)
        factor = run.solution.metadata.get("stretched")
        if factor is not None and self.best is not None and (
                self.unseeded is not None or self.density == 1
        ) and not self.levels_budget.spent():
            # its repairs ran out before the budget did: the level counts as failed (the
            # unseeded level or the denser grid runs next, from the best so far), its plan
            # slowed down is a candidate at the end
            failure = (f"passed the audit only slowed down by {100 * (factor - 1):.2f} % "
                       "(its repairs ran out)")
            self.levels.append(level_record(self.planner.robot, run, intervals, failure))
            if self.slowed is None or run.solution.cost < self.slowed[0].solution.cost:
                self.slowed = (run, level_options)
            return run, level_options, failure
        return run, level_options, ""

    def after_failure(self) -> StopReason | None:
        """A level gave no plan that counts: the unseeded level, else the same family on a
        denser grid, else stop (the best stands).
        """
        assert self.best is not None  # level 0 without a plan raised; a slowed one is a plan
        if self.levels_budget.spent():
            return StopReason.TIME_BUDGET
        if self.unseeded is not None:
            self.family, self.guesses = self.unseeded
            self.unseeded = None
            report("level", f"the seeded level passed no audit; {self.family.segments} "
                   "segments refined from level 0")
            self.carry(self.family)
            return None
        if self.density == 1:
            # its peaks between grid points outran the repairs: the same family again, on a
            # denser grid (and the levels after it), from the same start
            intervals = intervals_per_span(self.family, self.options, self.task.mu)
            self.density = DENSER_GRID
            denser = intervals_per_span(self.family, self.options, self.task.mu, self.density)
            report("level", f"{self.family.segments} segments: no audited plan on {intervals} "
                   f"grid intervals per span; again on {denser}")
            self.carry(self.family)
            return None
        return StopReason.INFEASIBLE_LEVEL

    def after_success(self, level: int, run: FamilyRun,
                      level_options: Mapping[str, Any] | None) -> StopReason | None:
        """Record a level's plan, keep it if it is the best, and say whether to stop."""
        self.unseeded = None
        outcome = run.solution
        if level == 0:
            self.first_starts = outcome.stats.starts
        intervals = intervals_per_span(self.family, self.options, self.task.mu, self.density)
        self.levels.append(level_record(self.planner.robot, run, intervals))
        previous = self.best
        if previous is None or outcome.cost < previous.solution.cost:
            self.best, self.best_options = run, level_options
        gain = math.inf if previous is None else (
            (previous.solution.cost - outcome.cost) / abs(previous.solution.cost))
        # a level worse than the best is refined once more, from the best plan: only a second
        # one stops; a level cut short by its cap has not shown what its family gains
        self.worse = self.worse + 1 if gain < 0.0 else 0
        if 0.0 <= gain < self.options.tolerance and not run.cut_short:
            return StopReason.TOLERANCE
        if self.worse > WORSE_LEVELS:
            return StopReason.NO_GAIN
        if self.levels_budget.spent():
            return StopReason.TIME_BUDGET
        return None

    def next_family(self, level: int, run: FamilyRun) -> StopReason | None:
        """The next level's family and guess: the family of the best plan (of ``run``'s, the
        level just solved, when it was worse than the best: it is refined once more) split
        where its limits switch; after level 0, possibly seeded from the constant-limit profile.
        """
        assert self.best is not None
        best = self.best.solution
        source = run.solution if self.worse else best
        refined = refined_family(source, self.options)
        if refined is None:
            return (StopReason.MAX_SEGMENTS if source.segments >= self.options.max_segments
                    else StopReason.NO_SPLIT)
        self.guesses = [(best.duration, refined.project(best.spline, best.waypoints)[1:-1])]
        peer = self.peer
        if level == 0 and peer is not None and peer.solution.feasible and (
                peer.solution.cost < best.cost):
            # a speed-bound move: level 1 starts from the profile, which level 0 could not reach
            seeded = seeded_family(refined, peer)
            if seeded is not None and seeded[0].segments <= self.options.max_segments:
                report("level", f"level 1 seeded from the constant-limit profile "
                       f"({peer.solution.duration:.4g} s; level 0: {best.duration:.4g} s)")
                self.unseeded = (refined, self.guesses)
                refined, self.guesses = seeded[0], [seeded[1]]
                self.seeded_from_peer = True
        self.carry(refined)
        self.family = refined
        return None

    def finish(self) -> Solution:
        """The best plan (or the slowed level's, or the peer), after the second stage, with the
        levels' metadata and times.
        """
        assert self.best is not None
        if self.slowed is not None and self.slowed[0].solution.cost < self.best.solution.cost:
            self.best, self.best_options = self.slowed
        metadata: dict[str, Any] = {
            "levels": [dataclasses.asdict(level) for level in self.levels],
            "tolerance": self.options.tolerance,
            "tolerance_reached": self.stopped_by is StopReason.TOLERANCE,
            "stopped_by": self.stopped_by,
        }
        solve_time = sum(level.solve_time for level in self.levels)
        build_time = sum(level.build_time for level in self.levels)
        solution = self.best.solution
        second = self.second_stage_due()
        if self.peer is not None:
            peer = self.peer.solution
            used = peer.feasible and peer.cost < solution.cost
            metadata["baseline"] = baseline_summary(peer, used=used,
                                                    seeded=self.seeded_from_peer)
            if used:
                report("baseline", f"the constant-limit profile ({peer.duration:.4g} s) is "
                       f"faster than the refinement's best ({solution.duration:.4g} s): it is "
                       "the plan")
                solution, second = peer, False
                metadata["second_stage"] = {"applied": False, "reason": "the plan is the "
                                            "constant-limit profile", "tolerance":
                                            SECOND_STAGE_TOLERANCE}
        if second:
            solution, info = self.run_second_stage()
            metadata["second_stage"] = info
            if "stretched" in self.best.solution.metadata:
                # the plan stays within the tolerance of a first stage that was slowed down
                metadata["stretched"] = self.best.solution.metadata["stretched"]
            solve_time += info.get("solve_time", 0.0)
            build_time += info.get("build_time", 0.0)
        stats = dataclasses.replace(
            solution.stats, solve_time=solve_time, build_time=build_time,
            segments_tried=len(self.levels), starts=self.first_starts,
        )
        return dataclasses.replace(solution, stats=stats, metadata=solution.metadata | metadata)

    # -- the steps within them ---------------------------------------------------------------

    def second_stage_due(self) -> bool:
        """Whether the plan gets a second stage (μ = 1 and the option)."""
        return self.task.mu == 1.0 and self.options.second_stage

    def level_settings(self, level: int) -> tuple[Mapping[str, Any] | None, SolveSettings]:
        """A level's solver options and settings: the refined levels' IPOPT options and caps,
        settle and stretch; level 0's settle at μ = 1.
        """
        base = dataclasses.replace(self.base, warm=True, unfinished=level > 0)
        if level > 0:
            level_options = refined_options(self.base.solver, self.base.solver_options,
                                            self.levels_budget)
            return level_options, dataclasses.replace(
                base, solver_options=level_options, deadline=self.levels_budget.deadline,
                max_refinements=min(self.base.max_refinements, REFINED_MAX_REFINEMENTS),
                settle=LEVEL_SETTLE_RTOL, stretch=LEVEL_STRETCH)
        if self.task.mu == 1.0:
            base = dataclasses.replace(base, settle=INITIAL_SETTLE_RTOL)
        return self.base.solver_options, base

    def solve_family(self, settings: SolveSettings, intervals: int, *, first: bool
                     ) -> FamilyRun:
        """One level's solve. Level 0 (``first``) is solved from the first starting guess
        alone, and from the others only when that gives no audited plan.
        """
        def solve(guesses: Sequence[tuple[float, np.ndarray]]) -> FamilyRun:
            return self.planner.solve_family(self.task, self.family, intervals, guesses,
                                             settings, self.carried.start, motors=self.motors)
        if not first or len(self.guesses) < 2:
            return solve(self.guesses)
        try:
            return solve(self.guesses[:1])
        except InfeasibleTrajectoryError:
            report("start", "level 0: no audited plan from the first starting guess; "
                   f"trying the other {len(self.guesses) - 1}")
            return solve(self.guesses[1:])

    def carry(self, family: Spline) -> None:
        """What the next solve of ``family`` takes from the best run (:func:`carried`)."""
        assert self.best is not None
        intervals = intervals_per_span(family, self.options, self.task.mu, self.density)
        self.carried = carried(self.planner, self.best, family, intervals)

    def run_second_stage(self) -> tuple[Solution, dict[str, Any]]:
        """The μ = 1 second stage on the best level's NLP (:func:`.second_stage.second_stage`),
        within what is left of the budget (at least :data:`SECOND_STAGE_MIN_SECONDS`).
        """
        assert self.best is not None
        floor = SECOND_STAGE_MIN_SECONDS
        options = self.best_options
        # on the best level's NLP and solver (no rebuild) if its IPOPT wall-time cap fits in
        # what is left of the budget, else rebuilt with that cap (level 0's solver has none)
        if self.budget.seconds is not None and not wall_cap(options) <= max(
                floor, self.budget.left()):
            options = refined_options(self.base.solver, self.base.solver_options, self.budget,
                                      floor)
        deadline = self.budget.deadline
        if deadline is not None:
            deadline = max(deadline, clock.now() + floor)
        peer = self.peer.solution if self.peer is not None else None
        ceiling = peer.duration if peer is not None and peer.feasible else math.inf
        settings = dataclasses.replace(self.base, solver_options=options, warm=True,
                                       deadline=deadline, unfinished=True)
        return second_stage(self.planner, self.task, self.best, settings, ceiling)


def level_record(robot: Robot, run: FamilyRun, intervals: int, failure: str = ""
                 ) -> RefinementLevel:
    """The record of a level whose run gave a plan (``failure``: why it still counts as
    failed).
    """
    plan = run.solution
    return RefinementLevel(
        plan.segments, plan.cost, plan.duration, True, plan.stats.solve_time,
        plan.stats.build_time, failure,
        speed_hull=tuple(robot.joint_names[j] for j in run.speed_hull.joints),
        intervals=intervals, stretched=plan.metadata.get("stretched", 1.0))


def carried(planner: FamilySolver, run: FamilyRun, family: Spline, intervals: int) -> Carried:
    """What the next level's solve takes from the best run so far: its limits over the move
    (once they joined the NLP they stay; they join now if one of them reached
    :data:`MEANS_EAGER_RATIO`), its speed hull (it stays too) and its multipliers, carried to
    the new grid (:func:`~emtraj.transcription.carry.carried_multipliers`). Its row tightening
    is not carried: on the finer grid the old peaks between points are mostly grid points.
    """
    means = run.means or any(c.over_the_move and c.ratio > MEANS_EAGER_RATIO
                             for c in run.solution.audit.checks)
    problem = planner.family_problem(family, intervals, means=means, speed_hull=run.speed_hull)
    multipliers: tuple[tuple[np.ndarray, np.ndarray] | None, ...] = ()
    if run.result.lam_x is not None and run.result.lam_g is not None:
        multipliers = (carried_multipliers(problem, run.problem, run.result.lam_x,
                                           run.result.lam_g),)
    return Carried(lazy_means=not means,
                   start=WarmStart(multipliers=multipliers, speed_hull=run.speed_hull))


def baseline_peer(planner: FamilySolver, task: Task, motors: MotorParameters,
                  options: AdaptiveOptions, solver: str) -> Peer | None:
    """The constant-limit profile of the task as an audited plan (None when no constant
    acceleration limit exists: a joint's peak torque does not cover its worst gravity torque
    and friction).
    """
    try:
        profile = jerk_limited_profile(task.start, task.goal,
                                       constant_limits(planner.robot, motors))
    except TaskError as exc:
        report("baseline", f"no constant-limit profile: {exc}")
        return None
    peer = constant_limit_solution(
        planner.robot, profile, task.mu, motors, planner.constraints, planner.audit_friction,
        options.points_per_segment or MIN_TIME_POINTS_PER_SEGMENT, options.min_points, solver)
    verdict = "passes" if peer.feasible else "fails"
    report("baseline", f"constant-limit profile: T_f = {peer.duration:.4g} s, {verdict} the "
           "audit")
    return Peer(peer, profile.pacing_switches)


def seeded_family(refined: BSplineFamily, peer: Peer
                  ) -> tuple[BSplineFamily, tuple[float, np.ndarray]] | None:
    """Level 1's family and starting guess from the constant-limit profile: the family refined
    from level 0 with the phase switches of the joints that set the profile's T added where
    they are at least :data:`MIN_SPAN_SECONDS` from every breakpoint kept, and the profile
    projected on it (least squares). Only the pacing joints' switches: every joint's make the
    family too large, and spans of a few μs ill-condition the NLP. None when the profile is not
    a B-spline.
    """
    plan = peer.solution
    if not isinstance(plan.spline, BSplineFamily):
        return None
    kept = list(refined.knot_fractions)
    for x in peer.pacing:
        if np.min(np.abs(np.asarray(kept) - x)) * plan.duration >= MIN_SPAN_SECONDS:
            kept.append(float(x))
    family = refined.with_breakpoints(np.sort(kept))
    return family, (plan.duration, family.project(plan.spline, plan.waypoints)[1:-1])


def baseline_summary(peer: Solution, used: bool, seeded: bool) -> dict[str, Any]:
    """``metadata["baseline"]``: the profile's T_f [s], whether it passed the audit, its worst
    ratio to a limit (constraint, joint, ratio), whether level 1 started from it and whether
    it is the plan.
    """
    worst = max(peer.audit.checks, key=lambda c: c.ratio)
    return {"duration": peer.duration, "feasible": peer.feasible, "seeded": seeded, "used": used,
            "worst": {"constraint": worst.constraint, "joint": worst.joint,
                      "ratio": worst.ratio}}


def label(family: Spline) -> str:
    """How progress reports name a family."""
    return "B-spline" if isinstance(family, BSplineFamily) else f"{family.kind} spline"


def refined_options(solver: str, solver_options: Mapping[str, Any] | None,
                    budget: clock.Budget, floor: float = 0.0) -> Mapping[str, Any] | None:
    """A refined level's solver options: :data:`REFINED_IPOPT`, and IPOPT's wall time capped
    at what is left of the budget, at least ``floor`` [s] (each level has a new NLP, so a new
    cap costs nothing); the caller's options win.
    """
    if solver != "ipopt":
        return solver_options
    ipopt = dict(REFINED_IPOPT)
    if budget.seconds is not None:
        ipopt["max_wall_time"] = max(budget.left(), floor, MIN_SOLVE_SECONDS)
    return merged({"ipopt": ipopt}, solver_options)


def intervals_per_span(family: Spline, options: AdaptiveOptions, mu: float, density: int = 1
                       ) -> int:
    """Grid intervals per span: at least ``points_per_segment`` (by default
    :data:`POINTS_PER_SEGMENT`, :data:`MIN_TIME_POINTS_PER_SEGMENT` at μ = 1), and about
    ``min_points`` in all; ``density`` times that (an even number).
    """
    least = options.points_per_segment or (
        MIN_TIME_POINTS_PER_SEGMENT if mu == 1.0 else POINTS_PER_SEGMENT)
    per_segment = density * max(least, int(np.ceil(options.min_points / family.segments)))
    return per_segment + per_segment % 2


def event_times(solution: Solution) -> np.ndarray:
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


def refined_family(best: Solution, options: AdaptiveOptions) -> BSplineFamily | None:
    """The plan's family with every span that holds a switching event split at its middle
    (None when no span can be split within the budget); the quintic of level 0 as the
    B-spline of the options' degree and continuity on its knots, which holds it exactly.
    """
    family = best.spline
    if not isinstance(family, BSplineFamily):
        family = BSplineFamily(options.degree, family.knot_fractions, options.continuity)
    duration = best.duration
    events = event_times(best) / duration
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
