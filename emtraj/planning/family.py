"""One spline family solved to an audited plan: solve every guess, audit, repair, re-solve.

:class:`FamilySolve` is the loop of one family, its state in its fields and its run a short
sequence of named steps::

    solve the guesses
    loop:  audit the converged runs
           put the limits over the move into the NLP if one comes near its bound   (re-solve)
           a run passes the audit                                        -> the plan
           the repairs are over (count or deadline) -> slowed down in time, or an error
           repair what the audit found between grid points, and re-solve the two best runs

How it solves is a :class:`SolveSettings`; where it starts from (another run's multipliers, row
tightening, speed hull, grid points) a :class:`WarmStart`. The repairs themselves are in
:mod:`.repairs`.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from ..audit.dense import Audit
from ..constraints import Constraint, MotorSpeed
from ..errors import InfeasibleTrajectoryError, TaskError
from ..model.friction import FrictionModel
from ..model.motors import MotorParameters
from ..model.robot import Robot
from ..ocp import Task
from ..splines.polynomial import SPLINE_KINDS, Spline
from ..support import clock
from ..support.progress import report
from ..transcription import RawResult, SplineTranscription
from ..transcription.carry import carried_row_scale
from ..transcription.deadline import CONVERGED, REPAIR_RISE, VALUE_SETTLED
from ..transcription.hull import NO_HULL, SpeedHull
from . import repairs
from .solution import Solution, SolverStats
from .starts import StartingGuess

if TYPE_CHECKING:
    from ..audit.binding import BindingSpan

#: IPOPT statuses of a run cut short by its iteration or wall-time cap: its last iterate is
#: audited like a converged plan where the caller allows it (``unfinished=True``).
UNFINISHED = frozenset({"Maximum_Iterations_Exceeded", "Maximum_WallTime_Exceeded",
                        "User_Requested_Stop"})

#: Tightenings of a joint's motor speed within one family's repairs after which its next excess
#: between grid points takes a speed hull (:mod:`emtraj.transcription.hull`; the figures behind
#: the value: ``docs/adaptive.md``).
HULL_AFTER_TIGHTENINGS = 1

#: With ``lazy_means``, a limit over the whole move (the RMS current) whose audited ratio
#: exceeds this joins the NLP [-].
MEANS_ACTIVE_RATIO = 0.97

#: Every this many repairs of :attr:`Tightening.CONSTRAINT`, grid points are also added where
#: the limits were exceeded.
REFINE_AFTER = 3


class Tightening(enum.Enum):
    """How a limit exceeded between grid points is tightened on the grid."""

    CONSTRAINT = "constraint"
    """By the ratio found over the whole move, one factor per constraint and joint, and every
    :data:`REFINE_AFTER` rounds with grid points added where it was exceeded."""
    LOCAL = "local"
    """Each grid row by the ratio found next to it (:func:`emtraj.ocp.local_tightening`); at
    μ = 1 on a B-spline family, with a grid point where each limit but the motor speed
    peaked."""


@dataclass(frozen=True)
class SolveSettings:
    """How every run of one family is solved and repaired."""

    solver: str = "ipopt"
    """``"ipopt"`` or ``"sqp"``."""
    derivatives: str = "auto"
    """As in :meth:`~emtraj.planning.planner.Planner.plan`."""
    solver_options: Mapping[str, Any] | None = None
    """CasADi ``nlpsol`` options over emtraj's defaults."""
    max_refinements: int = 6
    """Audit failures to repair before giving up."""
    tightening: Tightening = Tightening.CONSTRAINT
    """How a limit exceeded between grid points is tightened."""
    lazy_means: bool = False
    """Leave the limits over the whole move (the RMS current, eq. 14f) out of the NLP until the
    audit finds one above :data:`MEANS_ACTIVE_RATIO` of its bound (they are always audited):
    each couples every control point, which makes the Hessian dense and its build slow."""
    duration_bounds: tuple[float, float] | None = None
    """Bounds on T_f [s] (None: the planner's)."""
    warm: bool = False
    """Re-solve after a repair from the last run's primal and dual point (IPOPT with
    :data:`~emtraj.ocp.options.WARM_START_OPTIONS`)."""
    deadline: float | None = None
    """Every IPOPT run stops at this instant (:mod:`emtraj.support.clock`, s), and no re-solve
    starts after it (the plan then counts as failing its audit)."""
    unfinished: bool = False
    """Audit the last iterate of a run its cap cut short (:data:`UNFINISHED`) like a
    converged one."""
    hull_after: int | None = HULL_AFTER_TIGHTENINGS
    """Tightenings of a joint's motor speed after which a new excess between grid points of a
    B-spline family is repaired by a speed hull (0: at the first; None: never)."""
    settle: float | None = None
    """End every IPOPT run once T (μ = 1) or J has stayed within this relative tolerance over
    10 iterations at a feasible iterate (:class:`~emtraj.transcription.deadline.Settled`)."""
    stretch: float = 0.0
    """When the repairs end with no run passing the audit, the best two runs are slowed down
    in time, the first that passes at a factor in (1, 1 + ``stretch``] (T_f within its bounds;
    :func:`.repairs.stretched`) is the plan; 0: never."""

    def __post_init__(self) -> None:
        """Accept the tightening by its name."""
        if not isinstance(self.tightening, Tightening):
            try:
                object.__setattr__(self, "tightening", Tightening(self.tightening))
            except ValueError:
                raise TaskError(f"unknown tightening {self.tightening!r}; use 'constraint' or "
                                "'local'") from None


@dataclass(frozen=True)
class WarmStart:
    """Where a family's solve starts from, besides its guesses: what another run left."""

    multipliers: tuple[tuple[np.ndarray, np.ndarray] | None, ...] = ()
    """Per guess, (``lam_x``, ``lam_g``) of this family's NLP (None or missing: cold)."""
    row_scale: np.ndarray | None = None
    """Per-row tightening factors (<= 1) of this family's NLP (:attr:`Tightening.LOCAL`)."""
    speed_hull: SpeedHull = NO_HULL
    """Where the motor-speed limit holds on p'(τ)'s control points from the start."""
    extra_points: tuple[float, ...] = ()
    """Further grid points in [0, 1] from the start."""


#: The fields of :class:`SolveSettings` and :class:`WarmStart`, for keyword calls.
SETTINGS_FIELDS = frozenset(f.name for f in dataclasses.fields(SolveSettings))
WARM_START_FIELDS = frozenset(f.name for f in dataclasses.fields(WarmStart))


def split_options(options: Mapping[str, Any]) -> tuple[SolveSettings, WarmStart]:
    """Keyword options of :meth:`~emtraj.planning.planner.Planner.solve_family` as the two
    objects (``motors`` excluded by the caller).

    Raises:
        TypeError: An option that is neither.
    """
    unknown = set(options) - SETTINGS_FIELDS - WARM_START_FIELDS
    if unknown:
        raise TypeError(f"solve_family() got unexpected options {sorted(unknown)}")
    warm = {k: v for k, v in options.items() if k in WARM_START_FIELDS}
    if "multipliers" in warm:
        warm["multipliers"] = tuple(warm["multipliers"])
    if "extra_points" in warm:
        warm["extra_points"] = tuple(warm["extra_points"])
    return (SolveSettings(**{k: v for k, v in options.items() if k in SETTINGS_FIELDS}),
            WarmStart(**warm))


@dataclass(frozen=True)
class FamilyRun:
    """What one family's solve found: the plan, and the NLP, solver run and row tightening it
    came from (for a warm start of the next, finer family).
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


class ProblemSource(Protocol):
    """What a family's solve needs of its planner: the robot, limits and NLP cache."""

    @property
    def robot(self) -> Robot:
        """The robot planned for."""

    @property
    def constraints(self) -> tuple[Constraint, ...]:
        """The limits every plan keeps."""

    audit_friction: FrictionModel

    def family_problem(self, spline: Spline, intervals_per_segment: int,
                       extra_points: tuple[float, ...] = (), *, means: bool = True,
                       speed_hull: SpeedHull = NO_HULL) -> SplineTranscription:
        """The NLP of a family and grid (cached)."""


class FamilySolver(ProblemSource, Protocol):
    """What a strategy asks of a planner: solve this family from this start (the adaptive
    levels, the second stage; a test's stand-in may answer instead).
    """

    def solve_family(self, task: Task, spline: Spline, intervals: int,
                     guesses: Sequence[tuple[float, np.ndarray]],
                     settings: SolveSettings | None = None, start: WarmStart | None = None, *,
                     motors: MotorParameters | None = None) -> FamilyRun:
        """The best audited plan of one family (:meth:`FamilySolve.run`)."""

    def starting_guess(self, spline: Spline, task: Task, motors: MotorParameters,
                       start: StartingGuess, index: int) -> tuple[float, np.ndarray]:
        """T_f [s] and free control points of one starting guess."""


#: One audited run: its audit, waypoints [rad or m], dense kinematics and the run.
Audited = tuple[Audit, np.ndarray, dict[str, np.ndarray], RawResult]


@dataclass
class FamilySolve:
    """The solve → audit → repair loop of one spline family (module docstring)."""

    source: ProblemSource
    task: Task
    spline: Spline
    intervals: int
    guesses: Sequence[tuple[float, np.ndarray]]
    motors: MotorParameters
    settings: SolveSettings = SolveSettings()
    start: WarmStart = WarmStart()
    # the loop's state
    problem: SplineTranscription = field(init=False)
    solved_on: SplineTranscription = field(init=False)
    """The NLP the runs in :attr:`results` solved."""
    results: list[RawResult] = field(init=False, default_factory=list)
    statuses: list[str] = field(init=False, default_factory=list)
    solve_time: float = field(init=False, default=0.0)
    build_time: float = field(init=False, default=0.0)
    refinements: int = field(init=False, default=0)
    means: bool = field(init=False, default=True)
    hull: SpeedHull = field(init=False, default=NO_HULL)
    row_scale: np.ndarray | None = field(init=False, default=None)
    backoff: dict[tuple[str, int], float] = field(init=False, default_factory=dict)
    speed_tightened: dict[int, int] = field(init=False, default_factory=dict)
    """Tightenings of each joint's motor speed in this solve."""
    best_audit: Audit | None = field(init=False, default=None)

    def run(self) -> FamilyRun:
        """The best audited plan of the family.

        Raises:
            InfeasibleTrajectoryError: No run converged, or none passed the audit after the
                repairs.
        """
        self.solve_guesses()
        while True:
            audited = self.audit_converged()
            if self.join_means(audited):
                continue
            passed = next((a for a in audited if a[0].feasible), None)
            if passed is not None:
                return self.finish(passed)
            self.best_audit = audited[0][0]
            late = clock.passed(self.settings.deadline)
            if self.refinements >= self.settings.max_refinements or late:
                return self.finish(*self.slowed_down(audited, late))
            self.repair(audited)
            self.resolve(audited)

    # -- the steps ---------------------------------------------------------------------------

    def __post_init__(self) -> None:
        """The loop starts from the settings and the warm start."""
        self.means = not self.settings.lazy_means
        self.hull = self.start.speed_hull
        self.row_scale = self.start.row_scale

    def solve_guesses(self) -> None:
        """Build the NLP and solve it from every guess."""
        duals = [self.start.multipliers[i] if i < len(self.start.multipliers) else None
                 for i in range(len(self.guesses))]
        self.rebuild(self.start.extra_points, warm=any(d is not None for d in duals))
        if self.row_scale is not None and len(self.row_scale) != self.problem.blocks[-1].last:
            raise TaskError(f"row_scale has {len(self.row_scale)} rows; the NLP has "
                            f"{self.problem.blocks[-1].last}")
        results = []
        for i, (duration, free) in enumerate(self.guesses):
            report("start", f"{self.spline.segments} segments: start {i + 1} of "
                   f"{len(self.guesses)} (T_f ≈ {duration:.3g} s)", i / len(self.guesses))
            results.append(self.problem.solve(self.task, duration, free, start_index=i,
                                              row_scale=self.row_scale,
                                              multipliers=duals[i], **self.how()))
        self.record(results)

    def audit_converged(self) -> list[Audited]:
        """The converged runs audited, best audited J first.

        Raises:
            InfeasibleTrajectoryError: No run converged.
        """
        converged = [r for r in self.results
                     if r.status in CONVERGED or r.status == VALUE_SETTLED
                     or (self.settings.unfinished and r.status in UNFINISHED)]
        if not converged:
            what = (f"{len(self.results)} starting guesses" if not self.refinements else
                    f"the {len(self.results)} re-solves after grid refinement {self.refinements}")
            raise InfeasibleTrajectoryError(
                f"the {self.settings.solver} solver did not converge from {what} on a grid of "
                f"{self.problem.n_points} points (status "
                f"{', '.join(sorted({r.status for r in self.results}))})",
                best_audit=self.best_audit, statuses=self.statuses,
            )
        return sorted((self.audit(r) + (r,) for r in converged), key=lambda a: a[0].cost)

    def join_means(self, audited: list[Audited]) -> bool:
        """Whether a limit over the whole move came near its bound while out of the NLP: then
        it joins the NLP, and the two best runs are re-solved from their primal and dual points
        (the new rows' duals 0).
        """
        if self.means or not any(c.over_the_move and c.ratio > MEANS_ACTIVE_RATIO
                                 for a in audited for c in a[0].checks):
            return False
        self.means = True
        self.rebuild(self.problem.extra_points, warm=self.settings.warm)
        self.row_scale = None
        self.record([self.problem.solve(
            self.task, r.duration, r.free_points, start_index=r.start_index,
            multipliers=(repairs.warm_duals(r, self.problem, self.solved_on)
                         if self.settings.warm else None),
            rise=REPAIR_RISE, **self.how()) for *_, r in audited[:2]])
        return True

    def slowed_down(self, audited: list[Audited], late: bool) -> tuple[Audited, float]:
        """The repairs are over (``late``: by the deadline): the best runs slowed down in time
        until one passes (at most by :attr:`SolveSettings.stretch`), with the factor.

        Raises:
            InfeasibleTrajectoryError: None passes.
        """
        longest = (self.settings.duration_bounds or self.problem.duration_bounds)[1]
        for result in [a[3] for a in audited[:2]]:
            most = min(self.settings.stretch, longest / result.duration - 1.0)
            if not most > 0.0:
                continue

            def audit_at(duration: float, result: RawResult = result) -> Audit:
                return self.audit(repairs.with_duration(result, duration))[0]
            found = repairs.stretched(audit_at, result.duration, most)
            if found is not None:
                duration, audit = found
                factor = duration / result.duration
                report("refine", f"{self.spline.segments} segments: the repairs ended; the "
                       f"plan slowed down by {100 * (factor - 1):.2f} % passes the audit")
                waypoints = repairs.waypoints(self.task, result.free_points, self.robot)
                return (audit, waypoints, {}, repairs.with_duration(result, duration)), factor
        audit = audited[0][0]
        worst = audit.violations[0]
        raise InfeasibleTrajectoryError(
            f"the best plan exceeds the {worst.constraint} limit (eq. {worst.equation}) "
            f"of joint '{worst.joint}' by {100 * (worst.ratio - 1):.2f} % at "
            f"t = {worst.time:.3f} s on the dense audit grid, after {self.refinements} grid "
            "refinements" + (" (the time budget ended the repairs)" if late else ""),
            best_audit=audit, statuses=self.statuses,
        )

    def repair(self, audited: list[Audited]) -> None:
        """Tighten (and where due, hull or refine) what the best run's audit found exceeded
        between grid points.
        """
        audit, _, kinematics, best = audited[0]
        self.refinements += 1
        worst = audit.violations[0]
        report("refine", f"{self.spline.segments} segments: refinement {self.refinements} of "
               f"at most {self.settings.max_refinements} ({worst.constraint} of joint "
               f"'{worst.joint}' exceeded by {100 * (worst.ratio - 1):.2f} % between grid "
               "points)")
        wider, changed = self.widened_hull(audit, kinematics, best.duration)
        if self.settings.tightening is Tightening.LOCAL:
            self.tighten_rows(audit, kinematics, best.duration, wider)
        else:
            self.tighten_limits(audit, best.duration, wider, changed)

    def widened_hull(self, audit: Audit, kinematics: dict[str, np.ndarray], duration: float
                     ) -> tuple[SpeedHull, set[int]]:
        """The speed hull with the spans of every joint whose motor speed was exceeded again
        after a tightening (or under a hull elsewhere), and the joints whose hull changed
        (:mod:`emtraj.transcription.hull`); the others count one more speed tightening.
        """
        names = self.robot.joint_names
        speed = {names.index(c.joint) for c in audit.violations
                 if c.constraint == MotorSpeed.name and not c.over_the_move}
        after = self.settings.hull_after
        due = {j for j in speed if after is not None and (
            j in self.hull.joints or self.speed_tightened.get(j, 0) >= after)}
        wider = repairs.widened_hull(self.problem, kinematics, duration, self.motors, due)
        changed = {j for j, _, _ in set(wider.intervals) ^ set(self.hull.intervals)}
        for j in speed - changed:
            self.speed_tightened[j] = self.speed_tightened.get(j, 0) + 1
        return wider, changed

    def tighten_rows(self, audit: Audit, kinematics: dict[str, np.ndarray], duration: float,
                     wider: SpeedHull) -> None:
        """:attr:`Tightening.LOCAL`: the rows beside each excess tightened on this NLP; a new
        NLP, once, for a wider speed hull or (μ = 1, B-spline) the peaks as grid points, its
        row tightening carried (``docs/adaptive.md``: why the peaks).
        """
        scale = repairs.local_scale(self.source, self.problem, kinematics, duration,
                                    self.motors)
        self.row_scale = scale if self.row_scale is None else self.row_scale * scale
        extra = self.problem.extra_points
        if self.spline.kind not in SPLINE_KINDS and self.task.mu == 1.0:
            extra = repairs.peak_points(audit, self.problem, duration)
        if wider != self.hull or extra != self.problem.extra_points:
            old, self.hull = self.problem, wider
            self.rebuild(extra, warm=self.settings.warm)
            self.row_scale = carried_row_scale(self.problem, old, self.row_scale,
                                               added=1.0 - repairs.BACKOFF_MARGIN)

    def tighten_limits(self, audit: Audit, duration: float, wider: SpeedHull,
                       changed: set[int]) -> None:
        """:attr:`Tightening.CONSTRAINT`: a wider speed hull on a new NLP; each violated limit
        tightened by what the audit found (the NLP kept), and every :data:`REFINE_AFTER`
        rounds grid points added where they were exceeded (a new NLP).
        """
        if wider != self.hull:
            old, self.hull = self.problem, wider
            self.rebuild(self.problem.extra_points, warm=self.settings.warm)
            if self.row_scale is not None:
                self.row_scale = carried_row_scale(self.problem, old, self.row_scale)
        for check in audit.violations:
            key = (check.constraint, self.robot.joint_names.index(check.joint))
            if key[0] == MotorSpeed.name and key[1] in changed:
                continue  # the hull repairs it
            self.backoff[key] = (self.backoff.get(key, 1.0) * (1.0 - repairs.BACKOFF_MARGIN)
                                 / check.ratio)
        if self.refinements % REFINE_AFTER == 0:
            self.rebuild(repairs.points_near_violations(audit, self.problem, duration),
                         warm=False)

    def resolve(self, audited: list[Audited]) -> None:
        """Re-solve the two best runs on the repaired NLP, from where they ended."""
        self.record([
            self.problem.solve(
                self.task, r.duration, r.free_points, start_index=r.start_index,
                backoff=self.backoff, row_scale=self.row_scale,
                multipliers=(repairs.warm_duals(r, self.problem, self.solved_on)
                             if self.settings.warm else None),
                rise=REPAIR_RISE, **self.how())
            for *_, r in audited[:2]
        ])

    def finish(self, passed: Audited, factor: float = 1.0) -> FamilyRun:
        """The plan of the run that passed (slowed down by ``factor``), with its stats."""
        audit, waypoints, _, result = passed
        problem = self.problem
        stats = SolverStats(
            solver=self.settings.solver, status=result.status, iterations=result.iterations,
            solve_time=self.solve_time, build_time=self.build_time, starts=len(self.guesses),
            grid_points=problem.n_points, refinements=self.refinements,
        )
        binding: tuple[BindingSpan, ...] = ()
        if factor == 1.0:  # a plan slowed down has every limit the solver held inside its bound
            binding = repairs.binding(problem, result, self.task, self.motors)
        solution = Solution(
            robot=self.robot, spline_kind=self.spline.kind,
            knot_fractions=problem.spline.knot_fractions.copy(),
            waypoints=waypoints, duration=result.duration, cost=audit.cost, mu=self.task.mu,
            motors=self.motors, audit=audit, stats=stats, energy=audit.energy,
            metadata={"optimiser_cost": result.cost, "start_index": result.start_index}
            | ({"stretched": factor} if factor > 1.0 else {}),
            constraints=self.source.constraints, binding=binding,
            family=self.spline if self.spline.kind not in SPLINE_KINDS else None,
        )
        return FamilyRun(solution, problem, result, self.row_scale, self.means, self.hull)

    # -- helpers -----------------------------------------------------------------------------

    @property
    def robot(self) -> Robot:
        """The robot planned for."""
        return self.source.robot

    def how(self) -> dict[str, Any]:
        """The keyword arguments of every :meth:`SplineTranscription.solve` of this family."""
        s = self.settings
        return {"method": s.solver, "motors": self.motors, "derivatives": s.derivatives,
                "solver_options": s.solver_options, "duration_bounds": s.duration_bounds,
                "deadline": s.deadline, "settle": s.settle}

    def rebuild(self, extra: tuple[float, ...], *, warm: bool) -> None:
        """Take the NLP of this family with ``extra`` grid points, the current means and hull,
        and its (warm-start) solver, counting the time spent building them now (0 if cached).
        """
        started = clock.now()
        self.problem = self.source.family_problem(self.spline, self.intervals, extra,
                                                  means=self.means, speed_hull=self.hull)
        self.problem.solver(self.settings.solver, derivatives=self.settings.derivatives,
                            options=self.settings.solver_options, warm=warm)
        self.build_time += clock.now() - started

    def record(self, results: list[RawResult]) -> None:
        """Keep the latest runs (on the current NLP), their statuses and solve time."""
        self.results = results
        self.solved_on = self.problem
        self.statuses.extend(r.status for r in results)
        self.solve_time += sum(r.solve_time for r in results)

    def audit(self, result: RawResult) -> tuple[Audit, np.ndarray, dict[str, np.ndarray]]:
        """A run's dense audit, waypoints and dense kinematics."""
        return repairs.audited(self.source, self.problem, self.task, result, self.motors)
