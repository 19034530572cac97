"""The second stage of a minimum-time plan: least energy within a tolerance of the minimum T_f.

Minimum time (μ = 1) has many optima: joints that do not set T_f may move anyhow. The second
stage keeps T_f within :data:`SECOND_STAGE_TOLERANCE` of the first stage's and minimises the
electrical energy of eq. (12) (μ = 0) on the same NLP, started from the first stage's
primal-dual point and row tightening, so that idle joints stay still unless moving them
shortens the move.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from ..errors import InfeasibleTrajectoryError
from ..ocp import Task
from .family import FamilyRun, FamilySolver, SolveSettings, WarmStart
from .solution import Solution

#: The second stage at μ = 1 keeps T_f within this fraction above the first stage's [-].
SECOND_STAGE_TOLERANCE = 1e-3

#: How far [-] the solver may leave the second stage's bound on T_f (its bound relaxation).
DURATION_BOUND_SLACK = 1e-7


def wall_cap(solver_options: Mapping[str, Any] | None) -> float:
    """IPOPT's ``max_wall_time`` [s] in solver options (inf when unset)."""
    ipopt = (solver_options or {}).get("ipopt") or {}
    return float(ipopt.get("max_wall_time", math.inf))


def second_stage(planner: FamilySolver, task: Task, first_run: FamilyRun,
                 settings: SolveSettings, ceiling: float = math.inf,
                 ) -> tuple[Solution, dict[str, Any]]:
    """Minimise the energy of eq. (12) with T_f in [T*, T* (1 + tolerance)] on the NLP of the
    minimum-time run ``first_run``, started from its primal-dual point and row tightening
    (``settings``: the solver, its options and deadline); the first plan if that fails the
    audit. T_f also stays at most ``ceiling`` [s] (the constant-limit profile's, when it passed
    the audit: a plan within the tolerance of the minimum is never slower than it). Returns the
    plan and ``metadata["second_stage"]``.
    """
    first = first_run.solution
    bounds = (first.duration, max(first.duration, min(
        first.duration * (1.0 + SECOND_STAGE_TOLERANCE), ceiling)))
    energy_task = dataclasses.replace(task, mu=0.0)
    # the same NLP: its row tightening and multipliers hold as they are (the multipliers are
    # those of the minimum-time objective; with them IPOPT stays near the first plan)
    result = first_run.result
    start = WarmStart(
        multipliers=(((result.lam_x, result.lam_g),)
                     if result.lam_x is not None and result.lam_g is not None else ()),
        row_scale=first_run.row_scale, speed_hull=first_run.speed_hull,
        extra_points=first_run.problem.extra_points)
    settings = dataclasses.replace(settings, lazy_means=not first_run.means,
                                   duration_bounds=bounds)
    try:
        second = planner.solve_family(
            energy_task, first.spline, first_run.problem.intervals_per_segment,
            [(first.duration, first.waypoints[1:-1])], settings, start, motors=first.motors,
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
