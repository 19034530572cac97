"""The repairs of a family's plan that the dense audit found exceeding a limit between grid
points: where to add grid points, the speed hull to widen, the rows to tighten, the multipliers
carried to the repaired NLP, and a plan slowed down in time when the repairs are over.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..audit.binding import BindingSpan, binding_spans
from ..audit.dense import (
    KINEMATICS,
    Audit,
    KinematicsAt,
    audit_spline,
    constraint_ratios,
    trajectory_samples,
)
from ..constraints import MotorSpeed
from ..model.motors import MotorParameters
from ..model.robot import Robot
from ..ocp import Task, local_tightening
from ..splines.polynomial import SPLINE_KINDS
from ..transcription import RawResult, SplineTranscription
from ..transcription.carry import carried_multipliers
from ..transcription.hull import SpeedHull

if TYPE_CHECKING:
    from .family import ProblemSource

#: After an audit failure a violated limit is tightened on the grid by the ratio found, and by
#: this much more [-].
BACKOFF_MARGIN = 2e-4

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


def with_duration(result: RawResult, duration: float) -> RawResult:
    """A solver run with its T_f [s] replaced (the first entry of its decision vector too)."""
    x = None if result.x is None else np.concatenate(([duration], result.x[1:]))
    return dataclasses.replace(result, duration=duration, x=x)


def points_near_violations(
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


def peak_points(audit: Audit, problem: SplineTranscription, duration: float
                 ) -> tuple[float, ...]:
    """The problem's extra grid points and the instant of every grid limit exceeded between
    grid points but the motor speed's (the speed hull holds that one), in normalised time.
    """
    return points_near_violations(audit, problem, duration, (0.0,), (MotorSpeed.name,))


def widened_hull(problem: SplineTranscription, kinematics: dict[str, np.ndarray],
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


def warm_duals(result: RawResult, problem: SplineTranscription,
               solved_on: SplineTranscription) -> tuple[np.ndarray, np.ndarray] | None:
    """A run's multipliers for the next run on ``problem``: as they are on the NLP it ran on,
    carried by block to an NLP of the same grid with other rows (a speed hull's, the RMS
    current's; theirs start at 0), none after new grid points.
    """
    found = duals(result)
    if found is None or problem is solved_on:
        return found
    if problem.n_points != solved_on.n_points or problem.extra_points != solved_on.extra_points:
        if problem.spline is not solved_on.spline or problem.spline.kind in SPLINE_KINDS:
            return None
        # the same B-spline family with more grid points: the rows' multipliers carried to
        # the new grid, the control points' bound multipliers kept
        return found[0], carried_multipliers(problem, solved_on, *found)[1]
    return carried_multipliers(problem, solved_on, *found)


def duals(result: RawResult) -> tuple[np.ndarray, np.ndarray] | None:
    """A run's (lam_x, lam_g), to warm-start the next run of the same NLP (None if absent)."""
    if result.lam_x is None or result.lam_g is None:
        return None
    return result.lam_x, result.lam_g


def binding(problem: SplineTranscription, result: RawResult, task: Task,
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


def waypoints(task: Task, free: np.ndarray, robot: Robot) -> np.ndarray:
    """Start, free control points, goal; the free ones clipped onto the joint stops, which the
    solver keeps only to its bound tolerance (a B-spline then lies within the stops exactly).
    """
    free = np.clip(np.asarray(free).reshape(-1, len(task.start)), robot.lower, robot.upper)
    # C order, as a file reads it back: a matrix product's rounding depends on the layout
    return np.ascontiguousarray(np.vstack([task.start, free, task.goal]))


def audited(source: ProblemSource, problem: SplineTranscription, task: Task, result: RawResult,
            motors: MotorParameters) -> tuple[Audit, np.ndarray, dict[str, np.ndarray]]:
    """A run's dense audit under the planner's limits and audit friction, its waypoints and
    the dense kinematics the audit evaluated.
    """
    points = waypoints(task, result.free_points, source.robot)
    audit, kinematics, exact = audit_spline(
        source.robot, problem.spline, points, result.duration, problem.n_points, motors,
        source.constraints, mu=task.mu, friction=source.audit_friction)
    return audit, points, with_peaks(kinematics, audit, exact)


def with_peaks(kinematics: dict[str, np.ndarray], audit: Audit, exact: KinematicsAt
               ) -> dict[str, np.ndarray]:
    """The audit grid's kinematics with the instant of every limit exceeded between its samples
    added (the refined peaks, :mod:`emtraj.audit.peaks`), so that a repair that reads the grid
    sees them.
    """
    t = kinematics["t"]
    peaks = np.setdiff1d([c.time for c in audit.violations if not c.over_the_move], t)
    if peaks.size == 0:
        return kinematics
    # all of them evaluated again, in one batch: the spline's values at a time depend on the
    # batch by the last bit, and the repairs' figures (docs/benchmarks.md) are those of this
    times = np.union1d(t, peaks)
    return {"t": times} | dict(zip(KINEMATICS, exact(times), strict=True))


def local_scale(source: ProblemSource, problem: SplineTranscription,
                kinematics: dict[str, np.ndarray], duration: float, motors: MotorParameters
                ) -> np.ndarray:
    """Per-row tightening factors from a dense audit's kinematics (``Tightening.LOCAL``)."""
    samples = trajectory_samples(source.robot, kinematics, motors,
                                 friction=source.audit_friction)
    ratios = {r.constraint.name: r.ratio for r in constraint_ratios(samples, problem.constraints)}
    tolerance = min(c.tolerance for c in problem.constraints)
    return local_tightening(problem.blocks, problem.tau, kinematics["t"] / duration, ratios,
                            tolerance, BACKOFF_MARGIN)
