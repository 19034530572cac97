"""Evaluating one candidate: screen it, plan every task, summarise the plans. This is the code
a worker runs; everything it receives is plain picklable data (robot source, motor table as a
dictionary, candidate), because a Planner holding CasADi graphs cannot be pickled.

Reuse: each worker (process or thread) keeps its Planners. :func:`planner_for_drives` is the one
place that decides whether a candidate needs a new NLP: every drive field (gear ratio and rotor
inertia too: the reflected inertia J_m·N² enters eq. 5 through the NLP's parameters) is passed
to :meth:`Planner.plan` as ``motors=``, so only a change of the joints' friction (F_c, F_v, part
of the links' model) builds another Planner. Warm starts: each worker also keeps, per task,
the plans it solved with their normalised parameter vectors (:func:`parameter_point`); a
candidate starts from the nearest one's T_f and control points (:class:`NeighbourStore`).

The warm-start guard: a solve started from one neighbour's plan may converge to a worse local
optimum than the default starts reach (on the SCARA catalogue sweep, 35 % longer on one task),
and nothing in the solver's answer says so. After each warm-started solve, the guard looks for
a witness: each of the :data:`GUARD_NEIGHBOURS` nearest stored plans, its path unchanged and its
time scaled uniformly to T_w / (1 + :data:`GUARD_MARGIN`) (T_w the warm plan's T_f), is audited
densely under this candidate's drives (:func:`~emtraj.audit.dense.audit_trajectory`, the audit every
plan passes). A stretched plan that passes, with J below J_w / (1 + GUARD_MARGIN), is a feasible
trajectory of the same spline family better than the warm plan by more than the margin: proof
that the warm solve stopped in a worse optimum. Only then is the task solved again from the
default starts, and the better audited plan (smaller J) kept. A second, cheaper trigger: the
warm plan's J exceeds the J of the neighbour it started from by more than the margin (a
candidate weaker than its neighbour then pays one cold solve it did not need). The witness
test never fires on a warm plan that is optimal to within the margin, and costs a few dense
audits (no solve) otherwise;
it can miss a worse optimum when no stored path, time-scaled, beats it (the starts the guard
could try are only the solved neighbours').
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import threading
import time
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..audit.dense import audit_trajectory
from ..constraints import DEFAULT_CONSTRAINTS
from ..errors import EmtrajError, InfeasibleTrajectoryError, TaskError
from ..model.motors import Motor, MotorParameters, MotorTable, motor_table_from_dict
from ..model.robot import Robot, load_robot
from ..ocp import PARAMETER_FIELDS
from ..planning.planner import DEFAULT_STARTS, Planner, StartingGuess
from ..planning.solution import Solution
from .candidates import Candidate
from .screening import screen
from .tasks import DesignTask

#: The constraint families whose worst ratio is reported, in the order of eq. (14).
CONSTRAINT_NAMES: tuple[str, ...] = tuple(c.name for c in DEFAULT_CONSTRAINTS)

#: Planners a worker keeps (least recently used dropped first).
PLANNER_CACHE_SIZE = 16

#: The warm-start modes of :attr:`StudySpec.warm_start`.
WARM_STARTS = ("off", "nearest", "add")

#: Solved plans a worker keeps per task for warm starts (oldest dropped first).
NEIGHBOURS_KEPT = 64

#: The warm-start guard's margin (dimensionless, a fraction of J [s]): a warm plan is re-solved
#: from the default starts only when a stored neighbour's path, time-scaled, is feasible and
#: better by more than this. 0.5 %: below the gaps that reorder a catalogue ranking (the SCARA
#: sweep's best candidate lost 0.75 % warm), above the solver's tolerance, so that a neighbour
#: path that merely matches the warm plan never triggers a solve.
GUARD_MARGIN = 0.005

#: How many of the nearest stored plans the guard stretches and audits (one dense audit each).
GUARD_NEIGHBOURS = 4


@dataclass(frozen=True)
class StudySpec:
    """What every evaluation of a study shares."""

    robot_source: str
    motor_table: dict[str, Any]
    """The robot's motor table as ``{"joints": {...}}`` (see :func:`motor_table_to_dict`)."""
    joints: tuple[str, ...]
    """The joints the candidates size."""
    tasks: tuple[DesignTask, ...]
    mu: float = 1.0
    spline: str = "quintic"
    segments: int | tuple[int, ...] | None = 4
    max_duration: float = 10.0
    """T_max [s]: the longest transfer time allowed per task (NLP bound and screening)."""
    reuse: bool = True
    """Keep Planners between candidates (False rebuilds every time: the benchmark's baseline)."""
    warm_start: str = "nearest"
    """Where a task's solve starts (:data:`WARM_STARTS`): ``"off"`` the planner's default
    starts; ``"nearest"`` the nearest solved neighbour's plan alone, the default starts only
    when that fails; ``"add"`` the neighbour's plan and the default starts."""

    @property
    def table_key(self) -> str:
        """SHA-256 of the candidate's motor table (its identity in caches and outputs)."""
        return hashlib.sha256(json.dumps(self.motor_table, sort_keys=True).encode()).hexdigest()


@dataclass(frozen=True)
class TaskOutcome:
    """One task's plan for one candidate."""

    name: str
    duration: float = math.nan
    """T_f [s]."""
    cost: float = math.nan
    """J of eq. (12) [s]."""
    worst: dict[str, tuple[float, str]] = field(default_factory=dict)
    """Constraint family -> (worst ratio to its limit, joint)."""
    rms: dict[str, float] = field(default_factory=dict)
    """Joint -> I_rms / Ī_c over the move (eq. 14f)."""
    error: str | None = None
    resolved: bool = False
    """Whether the task was solved again from the default starts after a warm-started solve
    (because it failed, or because the guard found a better stretched neighbour)."""


@dataclass(frozen=True)
class Evaluation:
    """What a worker returns for one candidate."""

    label: str
    status: str
    """``feasible``, ``infeasible`` (a task has no plan), ``rejected`` (a necessary test failed
    before solving) or ``error`` (the candidate's data are invalid)."""
    reason: str = ""
    tasks: tuple[TaskOutcome, ...] = ()
    plans: int = 0
    """Plans attempted."""
    wall_time: float = 0.0
    """[s] in the worker."""
    built: bool = False
    """Whether a new Planner had to be built for this candidate."""

    @property
    def resolved(self) -> int:
        """Tasks solved again from the default starts after their warm-started solve."""
        return sum(o.resolved for o in self.tasks)


def motor_table_to_dict(table: MotorTable) -> dict[str, Any]:
    """A motor table as the dictionary :func:`~emtraj.model.motors.motor_table_from_dict` reads."""
    joints = {}
    for m in table.motors:
        row = {k: v for k, v in dataclasses.asdict(m).items()
               if k not in ("joint", "amplifier") and v is not None}
        row["amplifier"] = dataclasses.asdict(m.amplifier)
        joints[m.joint] = row
    return {"joints": joints}


def full_motors(spec: StudySpec, candidate: Candidate, base: Robot) -> tuple[Motor, ...]:
    """Every planned joint's row, in the robot's joint order: the candidate's for its joints,
    the robot's own table for the others.
    """
    chosen = {m.joint: m for m in candidate.motors}
    table = base.require_motors()
    return tuple(chosen.get(j, table[j]) for j in base.joint_names)


def mechanical_key(motors: Sequence[Motor]) -> tuple:
    """The drive data that are part of the links' model (a new NLP when they change): the
    joints' friction. Gear ratio and rotor inertia are NLP parameters (:mod:`emtraj.ocp`).
    """
    return tuple((m.joint, m.coulomb_friction, m.viscous_friction) for m in motors)


def parameter_point(params: MotorParameters) -> np.ndarray:
    """A candidate's place in parameter space: the log of every NLP motor parameter of every
    joint (:data:`~emtraj.ocp.PARAMETER_FIELDS`), so that distances compare ratios; a zero
    (rotor inertia, inductance) is taken as 1e-12 of its unit.
    """
    return np.concatenate([np.log(np.maximum(np.asarray(getattr(params, f), dtype=float), 1e-12))
                           for f in PARAMETER_FIELDS])


@dataclass
class NeighbourStore:
    """The plans a worker solved for one study and task, by parameter point."""

    points: list[np.ndarray] = field(default_factory=list)
    solutions: list[Solution] = field(default_factory=list)

    def add(self, point: np.ndarray, solution: Solution) -> None:
        """Keep ``solution`` as a warm start for candidates near ``point``."""
        self.points.append(point)
        self.solutions.append(solution)
        if len(self.points) > NEIGHBOURS_KEPT:
            del self.points[0], self.solutions[0]

    def nearest_plans(self, point: np.ndarray, count: int = 1) -> list[Solution]:
        """The ``count`` plans solved nearest to ``point`` (Euclidean in
        :func:`parameter_point`), nearest first.
        """
        distances = [float(np.linalg.norm(p - point)) for p in self.points]
        return [self.solutions[i] for i in np.argsort(distances, kind="stable")[:count]]

    def nearest(self, point: np.ndarray) -> StartingGuess | None:
        """The starting guess of the plan solved nearest to ``point``."""
        plans = self.nearest_plans(point)
        return StartingGuess.from_solution(plans[0]) if plans else None

    def witness(self, point: np.ndarray, robot: Robot, params: MotorParameters, mu: float,
                warm: Solution) -> Solution | None:
        """A stored plan near ``point``, time-scaled to T_w / (1 + :data:`GUARD_MARGIN`), that
        passes the dense audit under ``params`` with J at most J_w / (1 + GUARD_MARGIN) (T_w, J_w
        [s] of the ``warm`` plan); None when none of the :data:`GUARD_NEIGHBOURS` nearest does.
        """
        duration = warm.duration / (1.0 + GUARD_MARGIN)
        for plan in self.nearest_plans(point, GUARD_NEIGHBOURS):
            stretched = dataclasses.replace(plan, robot=robot, duration=duration, motors=params)
            audit = audit_trajectory(robot, stretched, params, plan.constraints, mu=mu)
            if audit.feasible and audit.cost <= warm.cost / (1.0 + GUARD_MARGIN):
                return dataclasses.replace(stretched, audit=audit, cost=audit.cost)
        return None


class _WorkerCache(threading.local):
    """Per-thread caches (Dask may run several tasks in threads of one process)."""

    def __init__(self) -> None:
        self.robots: dict[tuple[str, str], Robot] = {}
        self.planners: OrderedDict[tuple, Planner] = OrderedDict()
        self.neighbours: dict[tuple, NeighbourStore] = {}


_CACHE = _WorkerCache()


def base_robot(spec: StudySpec) -> Robot:
    """The robot with its own table, loaded once per worker."""
    key = (spec.robot_source, spec.table_key)
    if key not in _CACHE.robots:
        table = motor_table_from_dict(spec.motor_table, source=f"{spec.robot_source} table")
        _CACHE.robots[key] = load_robot(spec.robot_source, motors=table)
    return _CACHE.robots[key]


def planner_for_drives(spec: StudySpec, motors: tuple[Motor, ...]) -> tuple[Planner, bool]:
    """The Planner for these drives and whether it was built now. Every drive field (gear
    ratio, rotor inertia, electrical data, limits) is an NLP parameter passed to
    :meth:`Planner.plan` as ``motors=``: a worker builds one Planner per study, another only for
    drives with other joint friction. With ``spec.reuse`` False every call loads the robot with
    the candidate's table and builds a Planner (the benchmark's baseline).
    """
    key = (spec.robot_source, spec.table_key, mechanical_key(motors), spec.max_duration)
    if spec.reuse and key in _CACHE.planners:
        _CACHE.planners.move_to_end(key)
        return _CACHE.planners[key], False
    base = base_robot(spec)
    if spec.reuse and mechanical_key(motors) == mechanical_key(base.require_motors().motors):
        robot = base
    else:
        table = MotorTable(source=f"{spec.robot_source} (design candidate)", motors=motors)
        robot = load_robot(spec.robot_source, motors=table)
    planner = Planner(robot, duration_bounds=(0.01, spec.max_duration))
    if spec.reuse:
        _CACHE.planners[key] = planner
        while len(_CACHE.planners) > PLANNER_CACHE_SIZE:
            _CACHE.planners.popitem(last=False)
    return planner, True


def neighbours(spec: StudySpec, task: DesignTask) -> NeighbourStore:
    """This worker's solved plans of ``task`` in the study ``spec``."""
    key = (spec.robot_source, spec.table_key, spec.mu, spec.spline, spec.segments,
           spec.max_duration, task.name, tuple(task.start), tuple(task.goal))
    return _CACHE.neighbours.setdefault(key, NeighbourStore())


def plan_task(spec: StudySpec, planner: Planner, task: DesignTask,
              params: MotorParameters) -> tuple[Solution, bool]:
    """One task's plan for one candidate, warm-started as ``spec.warm_start`` says, and whether
    it was solved again from the default starts after the warm start (failed, or the guard of
    the module docstring found a witness).
    """
    store = neighbours(spec, task) if spec.warm_start != "off" else None
    point = parameter_point(params)
    guess = store.nearest(point) if store is not None else None

    def solve(starts: Sequence[StartingGuess]) -> Solution:
        return planner.plan(task.start, task.goal, mu=spec.mu, spline=spec.spline,
                            segments=spec.segments, motors=params, starts=starts)

    resolved = False
    if store is None or guess is None:
        solution = solve(DEFAULT_STARTS)
    elif spec.warm_start == "add":
        solution = solve((guess, *DEFAULT_STARTS))
    else:
        try:
            solution = solve((guess,))
        except InfeasibleTrajectoryError:
            solution, resolved = solve(DEFAULT_STARTS), True
        else:
            source = store.nearest_plans(point)[0]
            if (solution.cost > source.cost * (1.0 + GUARD_MARGIN)
                    or store.witness(point, planner.robot, params, spec.mu, solution) is not None):
                resolved = True
                try:
                    cold = solve(DEFAULT_STARTS)
                except InfeasibleTrajectoryError:
                    cold = solution
                if cold.cost < solution.cost:
                    solution = cold
    if store is not None:
        store.add(point, solution)
    return solution, resolved


def evaluate(spec: StudySpec, candidate: Candidate) -> Evaluation:
    """Screen, plan every task, summarise (the worker's entry point)."""
    return solve_candidate(spec, candidate)[0]


def solve_candidate(spec: StudySpec, candidate: Candidate,
                    keep: bool = False) -> tuple[Evaluation, dict[str, Solution]]:
    """The evaluation and, when ``keep``, the solutions by task name (for plots)."""
    started = time.perf_counter()
    solutions: dict[str, Solution] = {}
    try:
        base = base_robot(spec)
        motors = full_motors(spec, candidate, base)
        reason = screen(base, motors, spec.tasks, spec.max_duration)
        if reason:
            return Evaluation(candidate.label, "rejected", reason,
                              wall_time=time.perf_counter() - started), solutions
        planner, built = planner_for_drives(spec, motors)
    except EmtrajError as exc:
        return Evaluation(candidate.label, "error", str(exc),
                          wall_time=time.perf_counter() - started), solutions
    params = MotorParameters.from_motors(motors)
    outcomes = []
    failure = ""
    for task in spec.tasks:
        try:
            solution, resolved = plan_task(spec, planner, task, params)
        except (InfeasibleTrajectoryError, TaskError) as exc:
            outcomes.append(TaskOutcome(task.name, error=str(exc)))
            failure = failure or f"task '{task.name}': {exc}"
            continue
        worst = {name: (c.ratio, c.joint)
                 for name, c in solution.audit.worst_by_constraint().items()}
        rms = {c.joint: c.ratio for c in solution.audit.checks if c.constraint == "rms_current"}
        outcomes.append(TaskOutcome(task.name, solution.duration, solution.cost, worst, rms,
                                    resolved=resolved))
        if keep:
            solutions[task.name] = solution
    status = "infeasible" if failure else "feasible"
    evaluation = Evaluation(candidate.label, status, failure, tuple(outcomes),
                            plans=len(spec.tasks), wall_time=time.perf_counter() - started,
                            built=built)
    return evaluation, solutions


def worst_ratios(evaluation: Evaluation) -> dict[str, tuple[float, str]]:
    """Per constraint family, the worst ratio over every task and the joint reaching it."""
    out: dict[str, tuple[float, str]] = {}
    for outcome in evaluation.tasks:
        for name, (ratio, joint) in outcome.worst.items():
            if name not in out or ratio > out[name][0]:
                out[name] = (ratio, joint)
    return out


def rms_ratios(evaluation: Evaluation, joints: Sequence[str]) -> dict[str, float]:
    """Per joint, the largest I_rms / Ī_c over the tasks (NaN when no task was planned)."""
    return {j: max((o.rms[j] for o in evaluation.tasks if j in o.rms), default=math.nan)
            for j in joints}


def cycle_time(evaluation: Evaluation, tasks: Sequence[DesignTask]) -> float:
    """Σ w·T_f [s] over the tasks (NaN unless every task was planned)."""
    by_name = {o.name: o for o in evaluation.tasks}
    if evaluation.status != "feasible":
        return math.nan
    return float(sum(t.weight * by_name[t.name].duration for t in tasks))


def weighted_cost(evaluation: Evaluation, tasks: Sequence[DesignTask]) -> float:
    """Σ w·J [s] over the tasks (NaN unless every task was planned)."""
    by_name = {o.name: o for o in evaluation.tasks}
    if evaluation.status != "feasible":
        return math.nan
    return float(sum(t.weight * by_name[t.name].cost for t in tasks))

