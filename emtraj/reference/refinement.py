"""A fine-mesh direct optimal-control reference for the spline planner (eqs. 5, 7, 12–14).

The spline planner searches a small family: l ≤ 7 polynomial segments. The reference solves the
*same* optimal-control problem (:class:`~emtraj.ocp.OptimalControlProblem`: dynamics, motor
model, cost, boundary conditions and constraint objects) in a much richer family, the jerk on a
fine mesh (:mod:`emtraj.transcription.mesh`), so that a user can see how far a spline plan is
from the optimum. This module is the strategy over that transcription: mesh refinement doubles N
(20, 40, 80, … up to a cap) and warm-starts each mesh from the previous one
(:mod:`emtraj.reference.warm_start`) until T changes by less than ``rel_tol`` between two meshes.
IPOPT solves each mesh; for μ near 1 it minimises (1 − ε) T + ε E with
ε = :data:`MIN_TIME_REGULARISATION`, which makes the minimum-time solution unique and costs at
most ε·E in T.

The reference is an approximate lower bound, not a certified one: its constraints hold at the
nodes only, and a finite mesh lies above its limit by O(h). ``docs/reference.md`` gives the
measurements on the SCARA.

>>> ref = reference_solution(robot, [0, np.pi / 6], [np.pi / 4, 0], mu=1.0)   # doctest: +SKIP
>>> ref.duration, ref.history                                                 # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import warnings
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..audit.binding import BindingSpan, binding_spans
from ..constraints import DEFAULT_CONSTRAINTS, Constraint
from ..errors import InfeasibleTrajectoryError, TaskError
from ..model.motors import MotorParameters
from ..model.robot import Robot
from ..model.signals import evaluate_signals
from ..ocp import DURATION_BOUNDS, OptimalControlProblem, Task
from ..ocp.options import merged
from ..support import clock
from ..transcription import MeshRun, MeshTranscription, evaluate_piecewise
from ..transcription.deadline import CONVERGED, VALUE_SETTLED
from .warm_start import (
    MeshGuess,
    minimum_jerk_guess,
    resample,
    trajectory_guess,
    transfer_multipliers,
)

__all__ = [
    "MeshResult", "ReferenceProblem", "ReferenceSolution", "reference_problem",
    "reference_solution",
]

#: For μ near 1 the NLP minimises (1 − ε) T + ε E (E: the electrical term of eq. 12) with this
#: ε instead of T alone. A minimum-time optimum is not unique where a joint is not limiting (any
#: motion of it that stays within its limits is optimal), and IPOPT then wanders along those flat
#: directions on fine meshes. It raises T by at most ε / (1 − ε) · E (both measured in
#: ``docs/reference.md``); ``regularisation=0`` in :func:`reference_solution` solves for T
#: alone.
MIN_TIME_REGULARISATION = 1e-4

#: The statuses of a mesh run that the reference takes: IPOPT's converged ones, and a run ended
#: once T (μ = 1) or J (μ < 1) had settled at a feasible iterate (``settle=True``).
MESH_CONVERGED = frozenset(CONVERGED | {VALUE_SETTLED})

#: A refined mesh (2N intervals) is not started within a time budget when the time spent plus
#: this many times the last mesh's would exceed it: twice the points per iteration. A mesh's
#: iterations vary from run to run, so a mesh may still be cut by the budget; a larger factor
#: stops after a slow cold first mesh whose successor would have fit (``docs/reference.md``).
REFINEMENT_GROWTH = 2.0

#: The former name of the mesh transcription.
ReferenceProblem = MeshTranscription


@dataclass(frozen=True)
class MeshResult:
    """What one mesh's IPOPT run gave."""

    intervals: int
    """N."""
    duration: float
    """T [s]."""
    cost: float
    """J [s] of eq. (12)."""
    energy: float
    """The electrical term ∫ Σ (U I / (Ū Ī))² dt [s] of eq. (12) (trapezoid of every interval
    with its own jerk)."""
    status: str
    """IPOPT's return status."""
    iterations: int
    build_time: float
    """Seconds spent building this mesh's NLP and solver now (0 when cached)."""
    solve_time: float
    """Seconds in IPOPT."""
    warm_start: bool
    """True when started from the previous mesh's primal and dual solution."""


@dataclass(frozen=True, eq=False)
class ReferenceSolution:
    """The fine-mesh optimum of eqs. (12)–(14); arrays are (nodes, joints) of the finest mesh."""

    duration: float
    """T [s] on the finest mesh."""
    cost: float
    """J [s] of eq. (12) on the finest mesh, with the weight μ asked for (not the regularised
    one; the electrical term by the trapezoid of every interval with its own jerk)."""
    intervals: int
    """N, the number of jerk intervals of the finest mesh."""
    history: tuple[tuple[int, float, float], ...]
    """(N, T [s], J [s]) for every mesh solved, coarsest first."""
    solve_time: float
    """Total wall time [s] of :func:`reference_solution`: NLP builds (when not cached), every
    IPOPT run and the guesses."""
    converged: bool
    """True when T changed by less than ``rel_tol`` (relative) on the last refinement."""
    t: np.ndarray
    """Node times [s], shape (N + 1,)."""
    q: np.ndarray
    """Joint positions at the nodes [rad or m]."""
    qd: np.ndarray
    """Joint velocities at the nodes [rad/s or m/s]."""
    qdd: np.ndarray
    """Joint accelerations at the nodes [rad/s² or m/s²]."""
    qddd: np.ndarray
    """Jerk of the interval starting at each node (the last node: the last interval's)."""
    current: np.ndarray
    """Motor currents I at the nodes [A] (eq. 7b)."""
    voltage: np.ndarray
    """Motor voltages U at the nodes [V] (eq. 7a), with the jerk convention above."""
    meshes: tuple[MeshResult, ...] = ()
    """Every mesh tried, including one that failed after the first (then the result is that of
    the last mesh that succeeded, and ``converged`` is False)."""
    binding: tuple[BindingSpan, ...] = ()
    """The limits active with a non-zero multiplier on the finest mesh, per constraint, joint
    and time span (:mod:`emtraj.audit.binding`): what sets T at the optimum."""

    @property
    def extrapolated_duration(self) -> float:
        """2 T_N − T_(N/2): the mesh limit of T if T converges at first order in h, as it does
        while the mesh cannot resolve the current's rises (see the module docstring); T_N
        itself on a single mesh. An estimate, not a bound.
        """
        if len(self.history) < 2:
            return self.duration
        (n_coarse, t_coarse, _), (n_fine, t_fine, _) = self.history[-2:]
        ratio = n_fine / n_coarse
        return (ratio * t_fine - t_coarse) / (ratio - 1.0)

    def evaluate(self, t: Any) -> dict[str, np.ndarray]:
        """q, q̇, q̈, q⃛ (keys ``q qd qdd qddd``, rows = times) of the piecewise cubic at times
        t [s], exactly; t is clipped to [0, T].
        """
        tau = np.clip(np.atleast_1d(np.asarray(t, dtype=float)) / self.duration, 0.0, 1.0)
        q, qd, qdd, qddd = evaluate_piecewise(self.t / self.duration, *self.normalised(), tau)
        T = self.duration
        return {"q": q, "qd": qd / T, "qdd": qdd / T**2, "qddd": qddd / T**3}

    def normalised(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Node states p, p', p'' (N + 1, n) and interval jerks (N, n) in normalised time."""
        T = self.duration
        return self.q, self.qd * T, self.qdd * T**2, self.qddd[:-1] * T**3


_PROBLEMS: weakref.WeakKeyDictionary[Robot, dict[tuple, MeshTranscription]] = (
    weakref.WeakKeyDictionary()
)


def reference_problem(
    robot: Robot, intervals: int, constraints: Sequence[Constraint] = DEFAULT_CONSTRAINTS
) -> MeshTranscription:
    """The NLP for a robot and mesh, built on first use and kept while the robot lives."""
    cache = _PROBLEMS.setdefault(robot, {})
    key = (int(intervals), tuple(constraints))
    if key not in cache:
        ocp = OptimalControlProblem(robot, tuple(constraints), DURATION_BOUNDS)
        cache[key] = MeshTranscription(ocp, intervals)
    return cache[key]


def _initial_guess(mesh: MeshTranscription, task: Task, motors: MotorParameters,
                   initial: Any) -> MeshGuess:
    """T, Z, W on the first mesh: from ``initial`` (a spline Solution or a ReferenceSolution),
    else the minimum-jerk profile with the kinematic estimate of T.
    """
    if initial is None:
        return minimum_jerk_guess(mesh, task, motors)
    if isinstance(initial, ReferenceSolution):
        return resample(initial.t / initial.duration, initial.duration, initial.normalised(),
                        mesh.nodes)
    return trajectory_guess(mesh, initial)


def _result(mesh: MeshTranscription, run: MeshRun, cost: float,
            motors: MotorParameters, task: Task) -> ReferenceSolution:
    n = mesh.robot.dof
    duration, z, w = mesh.unpack(run.x)
    t = mesh.nodes * duration
    q = z[:n].T
    qd = z[n:2 * n].T / duration
    qdd = z[2 * n:].T / duration**2
    qddd = np.vstack([w.T, w.T[-1:]]) / duration**3
    signals = evaluate_signals(mesh.robot, motors, t, q, qd, qdd, qddd)
    binding = () if run.g is None else binding_spans(
        mesh.blocks, run.lam_g, run.g, *mesh.row_bounds,
        {"node": t, "inner": t[1:-1]}, mesh.robot.joint_names, duration,
        movable=mesh.movable_rows(task.start, task.goal),
    )
    return ReferenceSolution(
        duration=duration, cost=cost, intervals=mesh.intervals, history=(),
        solve_time=0.0, converged=False, t=t, q=q, qd=qd, qdd=qdd, qddd=qddd,
        current=signals.current, voltage=signals.voltage, binding=binding,
    )


# -- the refinement loop -------------------------------------------------------------------------


def reference_solution(
    robot: Robot,
    start: Any,
    goal: Any,
    mu: float = 1.0,
    *,
    initial: Any = None,
    first_intervals: int = 20,
    max_intervals: int = 320,
    rel_tol: float = 1e-3,
    motors: MotorParameters | None = None,
    constraints: Sequence[Constraint] = DEFAULT_CONSTRAINTS,
    regularisation: float = MIN_TIME_REGULARISATION,
    solver_options: Mapping[str, Any] | None = None,
    max_wall_time: float | None = None,
    compare: str = "duration",
    settle: bool = True,
    refined_solver_options: Mapping[str, Any] | None = None,
) -> ReferenceSolution:
    """The fine-mesh optimum of the planner's problem (eqs. 12–14) from ``start`` to ``goal``.

    Meshes of ``first_intervals``, twice, four times … as many intervals (at most
    ``max_intervals``) are solved in turn, each warm-started from the previous, until T changes
    by less than ``rel_tol`` (relative) between two meshes. ``initial`` is a spline
    :class:`~emtraj.Solution` (or a :class:`ReferenceSolution`) to start the first mesh from;
    without it, a minimum-jerk profile with the planner's estimate of T. ``motors`` replaces the
    robot's motor data (not its gear ratios) as in :func:`emtraj.plan`; ``constraints`` defaults
    to eq. (14); ``regularisation`` is the ε of :data:`MIN_TIME_REGULARISATION` (0: T alone);
    ``solver_options`` are CasADi ``nlpsol`` options merged over the defaults
    (:func:`emtraj.ocp.options.reference_nlpsol_options`). ``max_wall_time`` [s] is a budget: a
    finer mesh is not started when it would end past it (its time estimated as
    :data:`REFINEMENT_GROWTH` times the last mesh's), and a run still going when it ends is
    stopped there and dropped; the result then has ``converged=False``. ``compare`` is what must
    settle, ``"duration"`` (T) or ``"cost"`` (J).
    With ``settle`` (the default) an IPOPT run ends once T (μ = 1) or J (μ < 1) has stayed
    within 1e-9 (relative) for 10 iterations at an iterate feasible to 1e-6
    (:class:`~emtraj.transcription.deadline.Settled`: a minimum-time optimum is degenerate in the
    joints that do not set T, and IPOPT otherwise spends most of its iterations moving them);
    ``settle=False`` runs IPOPT to its own tolerance. ``refined_solver_options`` are merged under
    ``solver_options`` on the meshes after the first (warm-started), e.g.
    :data:`~emtraj.ocp.options.REFINED_MESH_IPOPT_OPTIONS` as :func:`emtraj.optimality_gap` does.

    Raises:
        TaskError: A bad task or option.
        InfeasibleTrajectoryError: IPOPT fails on the first mesh. If a finer mesh fails, the
            last mesh that succeeded is returned with ``converged=False`` (and a RuntimeWarning).
    """
    budget = clock.Budget.start(max_wall_time)
    first_intervals, max_intervals = int(first_intervals), int(max_intervals)
    _check_refinement(first_intervals, max_intervals, rel_tol, max_wall_time, compare,
                      regularisation)
    ocp = OptimalControlProblem(robot, tuple(constraints), DURATION_BOUNDS)
    motors = ocp.motors(motors)
    task = ocp.task(start, goal, mu, motors)
    refinement = _Refinement(
        robot=robot, constraints=constraints, task=task, motors=motors,
        weight=min(task.mu, 1.0 - regularisation), initial=initial,
        solver_options=solver_options, refined_solver_options=refined_solver_options,
        settle=settle, compare=compare, rel_tol=rel_tol, budget=budget,
    )
    return refinement.refine(first_intervals, max_intervals)


def _check_refinement(first_intervals: int, max_intervals: int, rel_tol: float,
                      max_wall_time: float | None, compare: str, regularisation: float) -> None:
    """A :class:`TaskError` for a bad option of :func:`reference_solution`."""
    if first_intervals < 2:
        raise TaskError(f"first_intervals must be >= 2, got {first_intervals}")
    if max_intervals < first_intervals:
        raise TaskError(
            f"max_intervals ({max_intervals}) must be >= first_intervals ({first_intervals})"
        )
    if not rel_tol > 0:
        raise TaskError(f"rel_tol must be > 0, got {rel_tol}")
    if max_wall_time is not None and not max_wall_time > 0:
        raise TaskError(f"max_wall_time must be > 0 s, got {max_wall_time}")
    if compare not in ("duration", "cost"):
        raise TaskError(f"compare must be 'duration' or 'cost', got {compare!r}")
    if not 0.0 <= regularisation < 1.0:
        raise TaskError(f"regularisation must be in [0, 1), got {regularisation}")


@dataclass
class _Refinement:
    """The state of :func:`reference_solution`'s mesh refinement: what it solves, with what, and
    every mesh tried so far. :meth:`refine` is the loop: :meth:`solve_mesh`, then :meth:`keep`
    its run, until one of them or :meth:`next_mesh_fits` ends it; :meth:`finish` gives the result.
    """

    robot: Robot
    constraints: Sequence[Constraint]
    task: Task
    motors: MotorParameters
    weight: float
    """The weight of T in the NLP's objective: μ, at most 1 − ε (the regularisation)."""
    initial: Any
    solver_options: Mapping[str, Any] | None
    refined_solver_options: Mapping[str, Any] | None
    settle: bool
    compare: str
    rel_tol: float
    budget: clock.Budget
    """``max_wall_time`` from the call's start (its deadline stops every IPOPT run)."""
    meshes: list[MeshResult] = field(default_factory=list)
    """Every mesh tried, coarsest first."""
    best: ReferenceSolution | None = None
    """The finest mesh's solution so far."""
    previous: tuple[MeshTranscription, MeshRun] | None = None
    """The finest mesh solved and its run (the next mesh's warm start)."""
    converged: bool = False

    def refine(self, first_intervals: int, max_intervals: int) -> ReferenceSolution:
        """Solve meshes of ``first_intervals``, twice, four times … as many intervals (at most
        ``max_intervals``) until one fails, T or J settles, or the next would end past the
        budget; then :meth:`finish`.
        """
        intervals = first_intervals
        while intervals <= max_intervals:
            if not self.keep(*self.solve_mesh(intervals)):
                break
            intervals *= 2
            if not self.next_mesh_fits():
                break
        return self.finish()

    def start_point(self, mesh: MeshTranscription) -> tuple[Any, Any, Any, Any]:
        """x0, λ_x0, λ_g0 and the solver options of ``mesh``: the first mesh from
        :func:`_initial_guess` (no multipliers), a finer one warm-started from the finest solved.
        """
        lam_x0 = lam_g0 = None
        if self.previous is None or self.best is None:
            duration, z, w = _initial_guess(mesh, self.task, self.motors, self.initial)
        else:
            best, previous = self.best, self.previous
            duration, z, w = resample(best.t / best.duration, best.duration, best.normalised(),
                                      mesh.nodes)
            lam_x0, lam_g0 = transfer_multipliers(
                mesh, previous[0], previous[1].lam_x, previous[1].lam_g
            )
        x0 = mesh.pack(duration, z, w, self.task.mu, self.motors)
        options = (self.solver_options if lam_x0 is None
                   else merged(self.refined_solver_options or {}, self.solver_options))
        return x0, lam_x0, lam_g0, options

    def solve_mesh(self, intervals: int) -> tuple[MeshTranscription, MeshRun, MeshResult]:
        """Build (or reuse) the mesh of ``intervals`` intervals and run IPOPT on it, recorded in
        :attr:`meshes`.
        """
        built = clock.now()
        mesh = reference_problem(self.robot, intervals, self.constraints)
        build_time = clock.now() - built
        x0, lam_x0, lam_g0, options = self.start_point(mesh)
        task = self.task
        run = mesh.solve(task, self.weight, self.motors, x0, lam_x0, lam_g0, options,
                         settle=self.settle, deadline=self.budget.deadline)
        cost = float(task.mu * run.x[0] + (1.0 - task.mu) * run.energy)
        result = MeshResult(
            intervals=intervals, duration=float(run.x[0]), cost=cost, energy=run.energy,
            status=run.status, iterations=run.iterations,
            build_time=run.build_time + build_time, solve_time=run.solve_time,
            warm_start=run.warm_start,
        )
        self.meshes.append(result)
        return mesh, run, result

    def keep(self, mesh: MeshTranscription, run: MeshRun, result: MeshResult) -> bool:
        """Take a mesh's run as the finest solution; False when the refinement ends with it
        (it failed, or T or J settled), True to refine on.

        Raises:
            InfeasibleTrajectoryError: The first mesh failed.
        """
        if run.status not in MESH_CONVERGED:
            if self.best is None:
                raise InfeasibleTrajectoryError(
                    f"the reference NLP (jerk on {result.intervals} intervals, eq. 14 at the "
                    f"nodes) did not converge: IPOPT status {result.status} after "
                    f"{result.iterations} iterations. Check that the task is feasible: plan it "
                    "with emtraj.plan first and pass the plan as initial=",
                    statuses=[m.status for m in self.meshes],
                )
            if clock.passed(self.budget.deadline):
                return False  # the budget ended this mesh: the coarser one stands, not converged
            warnings.warn(
                f"the reference NLP on {result.intervals} intervals did not converge (IPOPT "
                f"status {result.status}); returning the {self.best.intervals}-interval result",
                RuntimeWarning, stacklevel=4,  # reference_solution's caller (via refine)
            )
            return False
        coarser = self.best
        self.best = _result(mesh, run, result.cost, self.motors, self.task)
        self.previous = (mesh, run)
        if coarser is not None:
            new, old = getattr(self.best, self.compare), getattr(coarser, self.compare)
            if abs(new - old) < self.rel_tol * abs(old):
                self.converged = True
                return False
        return True

    def next_mesh_fits(self) -> bool:
        """Whether a mesh twice as fine as the last is expected to end within the budget (its
        time :data:`REFINEMENT_GROWTH` times the last mesh's); always without a budget.
        """
        deadline = self.budget.deadline
        if deadline is None:
            return True
        last = self.meshes[-1].build_time + self.meshes[-1].solve_time
        return not clock.now() + REFINEMENT_GROWTH * last > deadline

    def finish(self) -> ReferenceSolution:
        """The finest solution, with the history of every mesh and the total wall time."""
        if self.best is None:  # max_intervals >= first_intervals: a mesh was tried
            raise InfeasibleTrajectoryError("the reference solved no mesh")
        history = tuple((m.intervals, m.duration, m.cost) for m in self.meshes
                        if m.status in MESH_CONVERGED)
        return dataclasses.replace(
            self.best, history=history, solve_time=clock.now() - self.budget.started,
            converged=self.converged, meshes=tuple(self.meshes),
        )
