"""The paper's SCARA study: Table 2's tasks, Tables 3–4's results, and their reproduction.

Chettibi & Lemoine (2007) plan three transfers of the IRCCyN SCARA (Table 2) for
μ ∈ {0.2, 0.6, 1} with cubic and quintic splines of at most 7 control points, by SQP in MATLAB on
a 1.5 GHz laptop. :func:`reproduce` plans the same 18 cases with emtraj and sets the results
side by side.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from ..model.robot import load_robot
from ..reference.refinement import reference_solution
from .planner import Planner

#: The shipped robot of the paper's SCARA (``robots/scara_irccyn``).
SCARA = "scara_irccyn"

#: Table 2: (start, goal) [rad] of each task.
TASKS: dict[int, tuple[tuple[float, float], tuple[float, float]]] = {
    1: ((0.0, -math.pi / 4), (2 * math.pi / 3, math.pi / 4)),
    2: ((0.0, 0.0), (math.pi, 0.0)),
    3: ((0.0, math.pi / 6), (math.pi / 4, 0.0)),
}


@dataclass(frozen=True)
class PaperResult:
    """One row of Tables 3–4: segments l, cost J [s], transfer time T_f [s], CPU time [s]."""

    segments: int
    cost: float
    duration: float
    cpu_time: float


#: Tables 3 (cubic) and 4 (quintic), keyed by (spline, task, μ).
RESULTS: dict[tuple[str, int, float], PaperResult] = {
    ("cubic", 1, 0.2): PaperResult(3, 0.637, 2.243, 1.1),
    ("cubic", 1, 0.6): PaperResult(3, 1.518, 2.345, 2.0),
    ("cubic", 1, 1.0): PaperResult(6, 1.388, 1.388, 11.3),
    ("cubic", 2, 0.2): PaperResult(3, 0.770, 2.982, 1.5),
    ("cubic", 2, 0.6): PaperResult(3, 1.797, 2.842, 1.4),
    ("cubic", 2, 1.0): PaperResult(5, 1.864, 1.864, 5.7),
    ("cubic", 3, 0.2): PaperResult(4, 0.446, 1.630, 4.6),
    ("cubic", 3, 0.6): PaperResult(3, 0.863, 1.382, 0.8),
    ("cubic", 3, 1.0): PaperResult(6, 0.899, 0.899, 10.1),
    ("quintic", 1, 0.2): PaperResult(2, 0.642, 1.973, 2.1),
    ("quintic", 1, 0.6): PaperResult(2, 1.206, 1.783, 1.4),
    ("quintic", 1, 1.0): PaperResult(4, 1.457, 1.457, 7.4),
    ("quintic", 2, 0.2): PaperResult(2, 0.701, 2.593, 2.7),
    ("quintic", 2, 0.6): PaperResult(2, 1.429, 2.139, 1.9),
    ("quintic", 2, 1.0): PaperResult(5, 1.876, 1.876, 11.1),
    ("quintic", 3, 0.2): PaperResult(2, 0.387, 1.402, 1.3),
    ("quintic", 3, 0.6): PaperResult(3, 1.366, 2.189, 3.8),
    ("quintic", 3, 1.0): PaperResult(5, 0.912, 0.912, 14.9),
}

#: Segment counts searched per spline kind in the reproduction.
REPRODUCTION_SEGMENTS = {"cubic": (3, 4, 5, 6, 7, 8, 9, 10), "quintic": (2, 3, 4, 5, 6, 7, 8)}


@dataclass(frozen=True)
class ReproducedCase:
    """One of the 18 cases, the paper's figures next to ours."""

    spline: str
    task: int
    mu: float
    paper: PaperResult
    segments: int
    cost: float
    duration: float
    solve_time: float
    """Solver wall time [s] over every start, refinement and segment count searched."""
    build_time: float
    """Time [s] spent building NLPs for this case (0 when built for an earlier case)."""
    worst_ratio: float
    """The largest audited ratio to any limit [-]."""
    binding: str
    """Which limit and joint that is."""
    reference_duration: float | None = None
    reference_cost: float | None = None


def reproduce(
    cases: list[tuple[str, int, float]] | None = None,
    *,
    reference: bool = True,
    progress: Callable[[str], None] | None = None,
) -> list[ReproducedCase]:
    """Plan the paper's cases (all 18 by default) on the shipped SCARA."""
    robot = load_robot(SCARA)
    planner = Planner(robot)
    rows = []
    for key in cases or list(RESULTS):
        kind, task, mu = key
        start, goal = TASKS[task]
        if progress:
            progress(f"task {task}, μ = {mu}, {kind}")
        solution = planner.plan(
            start, goal, mu=mu, spline=kind, segments=REPRODUCTION_SEGMENTS[kind]
        )
        worst = solution.audit.worst()
        ref_t = ref_j = None
        if reference:
            ref = reference_solution(robot, start, goal, mu, initial=solution)
            ref_t, ref_j = ref.duration, ref.cost
        rows.append(ReproducedCase(
            spline=kind, task=task, mu=mu, paper=RESULTS[key], segments=solution.segments,
            cost=solution.cost, duration=solution.duration,
            solve_time=solution.stats.solve_time, build_time=solution.stats.build_time,
            worst_ratio=worst.ratio,
            binding=f"{worst.constraint} {worst.joint}", reference_duration=ref_t,
            reference_cost=ref_j,
        ))
    return rows


def markdown_table(rows: list[ReproducedCase]) -> str:
    """The reproduction as a Markdown table (paper vs emtraj vs the fine-mesh reference)."""
    lines = [
        "| spline | task | μ | paper l | paper J [s] | paper T_f [s] | paper CPU [s] "
        "| emtraj l | emtraj J [s] | emtraj T_f [s] | solve [s] | reference T_f [s] "
        "| reference J [s] | worst ratio (limit) |",
        "|" + "---|" * 14,
    ]
    for r in rows:
        ref_t = f"{r.reference_duration:.3f}" if r.reference_duration is not None else "–"
        ref_j = f"{r.reference_cost:.3f}" if r.reference_cost is not None else "–"
        lines.append(
            f"| {r.spline} | {r.task} | {r.mu:g} | {r.paper.segments} | {r.paper.cost:.3f} "
            f"| {r.paper.duration:.3f} | {r.paper.cpu_time:.1f} | {r.segments} | {r.cost:.3f} "
            f"| {r.duration:.3f} | {r.solve_time:.2f} | {ref_t} | {ref_j} "
            f"| {r.worst_ratio:.4f} ({r.binding}) |"
        )
    return "\n".join(lines)
