"""Planning: check the task, solve the NLP from several starts, audit, refine, return a Solution.

:class:`Planner` keeps every NLP it builds (one per spline kind, segments and grid), so that
planning many tasks on one robot pays the build once; :func:`plan` uses one planner per robot.
"""

from __future__ import annotations

import dataclasses
import time
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from . import dynamics
from .audit import audit_trajectory
from .constraints import DEFAULT_CONSTRAINTS, Constraint
from .errors import InfeasibleTrajectoryError, StaticHoldError, TaskError
from .motors import MotorParameters, motor_current
from .problem import RawResult, Task, TrajectoryProblem, default_intervals
from .robot import Robot
from .splines import SPLINE_KINDS, make_spline
from .trajectory import Solution, SolverStats

#: Segment counts tried when ``segments=None``: the paper's results use at most 7 control points.
SEGMENT_SEARCH = {"quintic": (2, 3, 4, 5, 6), "cubic": (3, 4, 5, 6, 7)}

#: IPOPT / sqpmethod return statuses taken as converged.
CONVERGED = {"Solve_Succeeded", "Solved_To_Acceptable_Level", "SOLVER_RET_SUCCESS"}

ProgressCallback = Callable[[str], None]


@dataclass(frozen=True)
class StartingGuess:
    """A deterministic starting point: a shape for the free control points and a transfer time."""

    shape: str
    """``"minimum_jerk"``, ``"linear"`` or ``"perturbed"``."""
    duration_factor: float
    """Multiplies the planner's kinematic estimate of the transfer time."""


#: The paper notes its result depends on the starting guess (sec. IV); emtraj tries these and
#: keeps the best plan that passes the audit.
DEFAULT_STARTS = (
    StartingGuess("minimum_jerk", 1.0),
    StartingGuess("minimum_jerk", 2.0),
    StartingGuess("linear", 1.4),
    StartingGuess("perturbed", 1.2),
)


class Planner:
    """Plans point-to-point moves for one robot, building each NLP once."""

    def __init__(
        self,
        robot: Robot,
        *,
        constraints: Sequence[Constraint] = DEFAULT_CONSTRAINTS,
        duration_bounds: tuple[float, float] = (0.01, 60.0),
    ):
        robot.require_motors()
        low, high = (float(b) for b in duration_bounds)
        if not 0 < low < high < np.inf:
            raise TaskError(
                f"duration bounds {duration_bounds}: expected 0 < lower < upper < inf [s]"
            )
        self.robot = robot
        self.constraints = tuple(constraints)
        self.duration_bounds = (low, high)
        self._problems: dict[tuple, TrajectoryProblem] = {}

    def problem(
        self, spline: str, segments: int, intervals_per_segment: int,
        extra_points: tuple[float, ...] = (),
    ) -> TrajectoryProblem:
        """The NLP for a spline kind, number of segments and grid, built on first use."""
        key = (spline, segments, intervals_per_segment, extra_points)
        if key not in self._problems:
            if extra_points:  # task-specific: keep only the latest such refinement
                for old in [k for k in self._problems if k[3]]:
                    del self._problems[old]
            self._problems[key] = TrajectoryProblem(
                self.robot, make_spline(spline, segments), intervals_per_segment, extra_points,
                self.constraints, self.duration_bounds,
            )
        return self._problems[key]

    def plan(
        self,
        start,
        goal,
        *,
        mu: float = 1.0,
        spline: str = "quintic",
        segments: int | Sequence[int] | None = None,
        intervals_per_segment: int | None = None,
        solver: str = "ipopt",
        starts: Sequence[StartingGuess] = DEFAULT_STARTS,
        motors: MotorParameters | None = None,
        max_refinements: int = 6,
        progress: ProgressCallback | None = None,
    ) -> Solution:
        """The optimal trajectory from ``start`` to ``goal`` [rad or m] (eqs. 12–15).

        ``segments`` is the number of spline segments l, a list of them to search, or None for
        :data:`SEGMENT_SEARCH`; the plan with the lowest audited J is kept. Raises
        :class:`~emtraj.errors.TaskError` for a bad task and
        :class:`~emtraj.errors.InfeasibleTrajectoryError` when no plan passes the audit.
        """
        motors = motors or self.robot.motor_parameters
        gear_ratio = self.robot.motor_parameters.gear_ratio
        if not np.array_equal(np.asarray(motors.gear_ratio), gear_ratio):
            raise TaskError(
                "motors= changes the gear ratios, which are part of the mechanical model (the "
                "reflected inertia J_m·N²); load the robot with the new motor table instead"
            )
        task = self.check_task(start, goal, mu, motors)
        kind = _check_spline(spline)
        if solver not in ("ipopt", "sqp"):
            raise TaskError(f"unknown solver {solver!r}; use 'ipopt' or 'sqp' (CasADi's sqpmethod)")
        candidates = _segment_candidates(kind, segments)
        best: Solution | None = None
        failures: list[str] = []
        solve_time = build_time = 0.0
        for l_segments in candidates:
            if progress:
                progress(f"{kind} spline, {l_segments} segments")
            try:
                intervals = intervals_per_segment or default_intervals(l_segments)
                solution = self._plan_segments(
                    task, kind, l_segments, intervals, solver, starts, motors,
                    max_refinements,
                )
            except InfeasibleTrajectoryError as exc:
                failures.append(f"{l_segments} segments: {exc}")
                continue
            solve_time += solution.stats.solve_time
            build_time += solution.stats.build_time
            if best is None or solution.cost < best.cost:
                best = solution
        if best is None:
            raise InfeasibleTrajectoryError(
                "no feasible trajectory found; " + "; ".join(failures)
                + ". Try more segments, another μ, or a longer bound on the transfer time"
            )
        # The times of the whole search, not only of the segment count kept.
        stats = dataclasses.replace(best.stats, solve_time=solve_time, build_time=build_time,
                                    segments_tried=len(candidates))
        return dataclasses.replace(best, stats=stats)

    # -- the task ------------------------------------------------------------------------------

    def check_task(self, start, goal, mu: float, motors: MotorParameters) -> Task:
        """Validate a task: shapes, joint limits, μ in [0, 1], and that the motors hold its ends."""
        robot = self.robot
        ends = {}
        for name, value in (("start", start), ("goal", goal)):
            array = np.asarray(value, dtype=float).ravel()
            if array.shape != (robot.dof,):
                raise TaskError(
                    f"the {name} has {array.size} joint values; {robot.name} has {robot.dof} "
                    f"joints ({', '.join(robot.joint_names)})"
                )
            if not np.all(np.isfinite(array)):
                raise TaskError(f"the {name} has a value that is not a finite number: {array}")
            for j, joint in enumerate(robot.joint_names):
                if not robot.lower[j] <= array[j] <= robot.upper[j]:
                    raise TaskError(
                        f"the {name} puts joint '{joint}' at {array[j]:.6g}, outside its limits "
                        f"[{robot.lower[j]:.6g}, {robot.upper[j]:.6g}] (eq. 14a)"
                    )
            ends[name] = array
        if isinstance(mu, bool) or not (isinstance(mu, (int, float)) and 0.0 <= mu <= 1.0):
            raise TaskError(f"μ must be in [0, 1] (eq. 12), got {mu!r}")
        if np.allclose(ends["start"], ends["goal"], rtol=0.0, atol=1e-12):
            raise TaskError("the start and the goal are the same configuration: nothing to plan")
        for name, q in ends.items():
            self._check_static_hold(name, q, motors)
        return Task(start=ends["start"], goal=ends["goal"], mu=float(mu))

    def _check_static_hold(self, where: str, q: np.ndarray, motors: MotorParameters) -> None:
        current = motor_current(motors, self.robot.gravity_torque(q))
        for j, joint in enumerate(self.robot.joint_names):
            for limit, limit_name in (
                (float(np.asarray(motors.current_limit)[j]), "current bound Ī"),
                (float(np.asarray(motors.continuous_current)[j]), "continuous current Ī_c"),
            ):
                if abs(current[j]) > limit:
                    raise StaticHoldError(where, joint, float(current[j]), limit, limit_name)

    # -- solving -------------------------------------------------------------------------------

    def _plan_segments(
        self, task, kind, l_segments, intervals, solver, starts, motors, max_refinements
    ) -> Solution:
        problem, build_time = self._problem_timed(kind, l_segments, intervals, (), solver)
        guesses = [self._guess(problem, task, motors, s, i) for i, s in enumerate(starts)]
        results = [
            problem.solve(task, duration, free, method=solver, motors=motors, start_index=i)
            for i, (duration, free) in enumerate(guesses)
        ]
        solve_time = sum(r.solve_time for r in results)
        refinements = 0
        backoff: dict[tuple[str, int], float] = {}
        while True:
            converged = [r for r in results if r.status in CONVERGED]
            if not converged:
                statuses = ", ".join(sorted({r.status for r in results}))
                what = (f"{len(results)} starting guesses" if not refinements
                        else f"the {len(results)} re-solves after grid refinement {refinements}")
                raise InfeasibleTrajectoryError(
                    f"the {solver} solver did not converge from {what} on a grid of "
                    f"{problem.n_points} points (status {statuses})"
                )
            audited = sorted(
                (self._audit(problem, task, r, motors) + (r,) for r in converged),
                key=lambda a: a[0].cost,
            )
            feasible = [a for a in audited if a[0].feasible]
            if feasible:
                audit, waypoints, result = feasible[0]
                break
            audit = audited[0][0]
            if refinements >= max_refinements:
                worst = audit.violations[0]
                raise InfeasibleTrajectoryError(
                    f"the best plan exceeds the {worst.constraint} limit (eq. {worst.equation}) "
                    f"of joint '{worst.joint}' by {100 * (worst.ratio - 1):.2f} % at "
                    f"t = {worst.time:.3f} s on the dense audit grid, after {refinements} grid "
                    "refinements"
                )
            # The limits were exceeded between grid points: tighten those limits on the grid by
            # what the audit found (cheap: the NLP is kept), and after REFINE_AFTER such rounds
            # also add grid points where they were exceeded (a new NLP).
            refinements += 1
            for check in audit.violations:
                key = (check.constraint, self.robot.joint_names.index(check.joint))
                backoff[key] = backoff.get(key, 1.0) * (1.0 - BACKOFF_MARGIN) / check.ratio
            if refinements % REFINE_AFTER == 0:
                extra = _points_near_violations(audit, problem, audited[0][2].duration)
                problem, seconds = self._problem_timed(kind, l_segments, intervals, extra, solver)
                build_time += seconds
            results = [
                problem.solve(task, r.duration, r.free_points, method=solver, motors=motors,
                              start_index=r.start_index, backoff=backoff)
                for _, _, r in audited[:2]
            ]
            solve_time += sum(r.solve_time for r in results)
        stats = SolverStats(
            solver=solver, status=result.status, iterations=result.iterations,
            solve_time=solve_time, build_time=build_time, starts=len(guesses),
            grid_points=problem.n_points, refinements=refinements,
        )
        return Solution(
            robot=self.robot, spline_kind=kind, knot_fractions=problem.spline.knot_fractions.copy(),
            waypoints=waypoints, duration=result.duration, cost=audit.cost, mu=task.mu,
            motors=motors, audit=audit, stats=stats, energy=audit.energy,
            metadata={"optimiser_cost": result.cost, "start_index": result.start_index},
        )

    def _problem_timed(self, kind, l_segments, intervals, extra, solver: str):
        """The problem with its solver, and the seconds spent building them now (0 if cached)."""
        started = time.perf_counter()
        problem = self.problem(kind, l_segments, intervals, extra)
        problem.solver(solver)
        return problem, time.perf_counter() - started

    def _audit(self, problem: TrajectoryProblem, task: Task, result: RawResult, motors):
        waypoints = _waypoints(task, result.free_points)
        audit, _ = audit_trajectory(
            self.robot, motors, problem.spline, waypoints, result.duration, task.mu,
            problem.n_points, self.constraints,
        )
        return audit, waypoints

    def _guess(self, problem, task: Task, motors: MotorParameters, start: StartingGuess, index):
        """Free control points and T_f [s] for one starting guess."""
        fractions = problem.spline.waypoint_fractions[1:-1]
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

    def estimate_duration(self, task: Task, motors: MotorParameters) -> float:
        """A kinematic estimate of T_f [s] for a minimum-jerk move: the slowest joint under its
        torque (with the inertia at the start), motor-speed and back-EMF bounds."""
        robot = self.robot
        config = dynamics.configuration_from_angles(robot.model, task.start)
        inertia = np.diag(pin.crba(robot.model, robot.model.createData(), config))
        distance = np.abs(task.goal - task.start)
        gear = np.asarray(motors.gear_ratio)
        torque = (np.asarray(motors.torque_constant) * np.asarray(motors.current_limit) * gear
                  * np.asarray(motors.gear_efficiency))
        hold = np.maximum(np.abs(robot.gravity_torque(task.start)),
                          np.abs(robot.gravity_torque(task.goal)))
        available = np.maximum(torque - hold - robot.coulomb_friction, 0.1 * torque)
        speed = np.minimum(
            np.asarray(motors.max_motor_speed) / gear,
            np.asarray(motors.voltage_limit) / (np.asarray(motors.torque_constant) * gear),
        )
        t_accel = np.sqrt(5.7735 * distance * inertia / available)
        t_speed = 1.875 * distance / speed
        return float(max(np.max(np.maximum(t_accel, t_speed)), 0.05))


#: After an audit failure a violated limit is tightened on the grid by the ratio found, and by
#: this much more [-].
BACKOFF_MARGIN = 2e-4

#: Every this many refinements, grid points are also added where the limits were exceeded.
REFINE_AFTER = 3

#: Offsets in normalised time of the grid points added around a limit exceeded between points.
REFINEMENT_OFFSETS = (-0.01, -0.004, -0.0015, 0.0, 0.0015, 0.004, 0.01)


def _points_near_violations(audit, problem: TrajectoryProblem, duration: float):
    """The problem's extra grid points, and a cluster around every instant a limit was exceeded."""
    extra = set(problem.extra_points)
    for check in audit.violations:
        if not check.over_the_move:
            tau = check.time / duration
            extra.update(float(np.clip(tau + d, 0.0, 1.0)) for d in REFINEMENT_OFFSETS)
    return tuple(sorted(extra))


def _waypoints(task: Task, free: np.ndarray) -> np.ndarray:
    return np.vstack([task.start, np.asarray(free).reshape(-1, len(task.start)), task.goal])


def _check_spline(kind: str) -> str:
    if kind not in SEGMENT_SEARCH:
        raise TaskError(f"unknown spline kind {kind!r}; use 'quintic' or 'cubic'")
    return kind


def _segment_candidates(kind: str, segments) -> tuple[int, ...]:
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


def plan(robot: Robot, start, goal, *, mu: float = 1.0, spline: str = "quintic",
         segments: int | Sequence[int] | None = None, **options) -> Solution:
    """Plan an optimal point-to-point trajectory (eqs. 12–15); see :meth:`Planner.plan`."""
    return planner_for(robot).plan(start, goal, mu=mu, spline=spline, segments=segments, **options)


