"""The paper's strategy: one uniform spline family per segment count, the best audited plan.

Chettibi & Lemoine (sec. III) plan with a C4 quintic (or C2 cubic) on l uniform segments, eq.
(15); :class:`SegmentSearch` solves each count of a list (:data:`SEGMENT_SEARCH` by default) from
the starting guesses (:mod:`.family`) and keeps the plan of lowest audited J; what ``emtraj
reproduce`` plans.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

from ..audit.dense import Audit
from ..errors import InfeasibleTrajectoryError
from ..model.motors import MotorParameters
from ..ocp import Task
from ..splines.grids import default_intervals
from ..splines.polynomial import make_spline
from ..support.progress import report
from .family import FamilySolver, SolveSettings, WarmStart
from .solution import Solution
from .starts import StartingGuess

#: Segment counts tried when ``segments=None``: the paper's results use at most 7 control points.
SEGMENT_SEARCH = {"quintic": (2, 3, 4, 5, 6), "cubic": (3, 4, 5, 6, 7)}


@dataclass
class SegmentSearch:
    """The search over segment counts of one paper's family: its best plan so far and what the
    failed counts left (their messages, statuses and best audit).
    """

    planner: FamilySolver
    task: Task
    motors: MotorParameters
    kind: str
    """``"quintic"`` or ``"cubic"``."""
    starts: Sequence[StartingGuess]
    settings: SolveSettings
    intervals_per_segment: int | None = None
    """Grid intervals per segment (None: :func:`~emtraj.splines.grids.default_intervals`)."""
    best: Solution | None = field(init=False, default=None)
    failures: list[str] = field(init=False, default_factory=list)
    statuses: list[str] = field(init=False, default_factory=list)
    best_failed: Audit | None = field(init=False, default=None)
    solve_time: float = field(init=False, default=0.0)
    build_time: float = field(init=False, default=0.0)

    def run(self, candidates: Sequence[int]) -> Solution:
        """The best audited plan over ``candidates`` segment counts, with the whole search's
        times.

        Raises:
            InfeasibleTrajectoryError: No count gives a plan that passes the audit.
        """
        for i, segments in enumerate(candidates):
            report("segments", f"{self.kind} spline, {segments} segments"
                   + (f" ({i + 1} of {len(candidates)})" if len(candidates) > 1 else ""),
                   i / len(candidates) if len(candidates) > 1 else None)
            try:
                solution = self.solve(segments)
            except InfeasibleTrajectoryError as exc:
                self.failed(segments, exc)
                continue
            self.solve_time += solution.stats.solve_time
            self.build_time += solution.stats.build_time
            if self.best is None or solution.cost < self.best.cost:
                self.best = solution
        return self.finish(len(candidates))

    def solve(self, segments: int) -> Solution:
        """The plan of one segment count, from every starting guess."""
        spline = make_spline(self.kind, segments)
        intervals = self.intervals_per_segment or default_intervals(segments)
        guesses = [self.planner.starting_guess(spline, self.task, self.motors, s, i)
                   for i, s in enumerate(self.starts)]
        return self.planner.solve_family(self.task, spline, intervals, guesses, self.settings,
                                         WarmStart(), motors=self.motors).solution

    def failed(self, segments: int, error: InfeasibleTrajectoryError) -> None:
        """Keep what a count without a plan left: its message, statuses and best audit."""
        self.failures.append(f"{segments} segments: {error}")
        self.statuses.extend(error.statuses)
        if error.best_audit is not None and (
            self.best_failed is None or error.best_audit.cost < self.best_failed.cost
        ):
            self.best_failed = error.best_audit

    def finish(self, tried: int) -> Solution:
        """The best plan with the times of the whole search, not only of the count kept.

        Raises:
            InfeasibleTrajectoryError: No count gave a plan.
        """
        if self.best is None:
            raise InfeasibleTrajectoryError(
                "no feasible trajectory found; " + "; ".join(self.failures)
                + ". Try more segments, another μ, or a longer bound on the transfer time",
                best_audit=self.best_failed, statuses=self.statuses,
            )
        stats = dataclasses.replace(self.best.stats, solve_time=self.solve_time,
                                    build_time=self.build_time, segments_tried=tried)
        return dataclasses.replace(self.best, stats=stats)
