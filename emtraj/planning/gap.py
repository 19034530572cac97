"""The optimality gap of a plan: how far its T_f (or J) lies above the fine-mesh optimum.

:func:`optimality_gap` solves the fine-mesh reference (:func:`emtraj.reference_solution`) for the
plan's own task, robot, motor data and constraint objects, warm-started from the plan, and
compares: at μ = 1 the transfer time T_f, at μ < 1 the cost J of eq. (12). The mesh is doubled
from :data:`FIRST_INTERVALS` until the compared value changes by less than ``rel_tol`` between
two meshes, up to ``max_intervals`` intervals or until the next mesh would not fit in the time
budget ``max_wall_time``.

How far to trust the figure (``docs/reference.md`` has the measurements):

- The reference keeps its constraints at the nodes only, so it may be optimistic against the
  continuous-time problem: the gap then comes out a little too large.
- A finite mesh lies above its limit by O(h) (the current cannot jump), so the reference
  overestimates the optimum: the gap comes out too small, and can be slightly negative for a
  plan already near the optimum. :attr:`OptimalityGap.tolerance_percent` is the first-order
  estimate of that bias, the change between the two finest meshes: a gap of −tolerance or more
  is consistent with a plan at the optimum. :attr:`OptimalityGap.extrapolated` estimates the
  mesh limit (2 V_N − V_(N/2)) and :attr:`OptimalityGap.extrapolated_gap_percent` the gap to it.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..errors import EmtrajError, InfeasibleTrajectoryError
from ..ocp.options import REFINED_MESH_IPOPT_OPTIONS, merged
from ..reference.refinement import ReferenceSolution, reference_solution

if TYPE_CHECKING:  # annotations only: trajectory imports this module lazily
    from .solution import Solution

__all__ = ["FIRST_INTERVALS", "MAX_INTERVALS", "MAX_WALL_TIME", "OptimalityGap",
           "OptimalityGapError", "optimality_gap"]

#: The first mesh of the gap's reference [intervals]: coarse, since it starts from the plan.
FIRST_INTERVALS = 20

#: The finest mesh by default [intervals]. On the SCARA's task 3 (μ = 1) T changes by 0.3 %
#: from 160 to 320 intervals (docs/reference.md); on a 6-joint UR5 move a mesh of 80 intervals
#: takes ~30 s on a loaded 2-core machine, and the time budget stops the doubling first.
MAX_INTERVALS = 320

#: The default time budget [s] of the reference: a mesh is not started when the time it would
#: take (estimated as :data:`~emtraj.reference.refinement.REFINEMENT_GROWTH` times the last mesh's)
#: would
#: pass it, and a run still going at its end is stopped and dropped. On the long UR5 moves a
#: mesh of 80 intervals ends 45–80 s after the start (benchmarks/benchmark_gap.py), 160 does not
#: fit; on the SCARA the mesh converges to 0.1 % well within it.
MAX_WALL_TIME = 120.0


class OptimalityGapError(EmtrajError):
    """The fine-mesh reference of a plan failed, so no gap can be given (the plan stands)."""

    exit_code = 1


@dataclass(frozen=True)
class OptimalityGap:
    """How far a plan is from the estimated optimum of the same problem (eqs. 12–14)."""

    quantity: str
    """``"T_f"`` (μ = 1: minimum time) or ``"J"`` (μ < 1: the cost of eq. 12)."""
    plan_value: float
    """The plan's T_f or J [s]."""
    reference_value: float
    """The reference's T_f or J [s] on its finest mesh: the estimated optimum."""
    reference_duration: float
    """The reference's T_f [s]."""
    reference_cost: float
    """The reference's J [s] of eq. (12)."""
    gap_percent: float
    """100 (plan / reference − 1) [%]: ≥ −:attr:`tolerance_percent` up to the solver."""
    nodes: int
    """Nodes of the finest mesh solved (intervals + 1)."""
    converged: bool
    """True when the last refinement changed the value by less than the asked tolerance."""
    mesh_change_percent: float | None
    """100 |V_N − V_(N/2)| / V_(N/2) [%] between the two finest meshes (None for one mesh)."""
    extrapolated: float | None
    """The mesh limit 2 V_N − V_(N/2) [s] if V converges at first order in h (None for one
    mesh); an estimate, not a bound."""
    wall_time: float
    """Seconds spent (every mesh's build and solve)."""
    history: tuple[tuple[int, float], ...] = ()
    """(N intervals, V [s]) of every mesh solved, coarsest first."""
    note: str = ""
    """Why the refinement stopped before converging: ``"mesh cap"`` (``max_intervals``
    reached), ``"time budget"``, or the warning of a finer mesh that failed; empty when
    converged."""

    @property
    def tolerance_percent(self) -> float | None:
        """How far below 0 the gap may lie for a plan at the optimum [%]: the finest mesh lies
        above its limit by about its last change (first-order convergence); None for one mesh.
        """
        return self.mesh_change_percent

    @property
    def extrapolated_gap_percent(self) -> float | None:
        """100 (plan / extrapolated − 1) [%], or None."""
        if self.extrapolated is None or not self.extrapolated > 0:
            return None
        return 100.0 * (self.plan_value / self.extrapolated - 1.0)

    def describe(self) -> str:
        """One line for the plan's printout, e.g. ``"T_f within 7.62 % of the estimated optimum
        (321 nodes, mesh converged to 0.15 %)"``.
        """
        if self.mesh_change_percent is None:
            how = "one mesh, convergence unknown"
        elif self.converged:
            how = f"mesh converged to {self.mesh_change_percent:.2f} %"
        else:
            how = (f"mesh not converged: the last refinement changed {self.quantity} by "
                   f"{self.mesh_change_percent:.2f} %")
        if self.gap_percent >= 0:
            head = f"{self.quantity} within {self.gap_percent:.2f} % of the estimated optimum"
        else:
            head = (f"{self.quantity} {-self.gap_percent:.2f} % below the estimated optimum "
                    "(at the optimum within the mesh's tolerance)"
                    if self.tolerance_percent is not None
                    and -self.gap_percent <= self.tolerance_percent
                    else f"{self.quantity} {-self.gap_percent:.2f} % below the estimated optimum")
        tail = ""
        if self.extrapolated_gap_percent is not None:
            tail = (f"; {self.extrapolated_gap_percent:+.2f} % to the extrapolated mesh limit "
                    f"{self.extrapolated:.4f} s")
        stopped = f"; stopped by the {self.note}" if self.note in ("mesh cap", "time budget") \
            else (f"; {self.note}" if self.note else "")
        return (f"{head} ({self.nodes} nodes, {how}; reference {self.reference_value:.4f} s"
                f"{tail}; {self.wall_time:.1f} s{stopped})")

    def to_dict(self) -> dict[str, Any]:
        """The fields for a JSON summary (units in the names)."""
        return {
            "quantity": self.quantity,
            "plan_s": self.plan_value,
            "reference_s": self.reference_value,
            "reference_duration_s": self.reference_duration,
            "reference_cost_s": self.reference_cost,
            "gap_percent": self.gap_percent,
            "tolerance_percent": self.tolerance_percent,
            "nodes": self.nodes,
            "converged": self.converged,
            "mesh_change_percent": self.mesh_change_percent,
            "extrapolated_s": self.extrapolated,
            "extrapolated_gap_percent": self.extrapolated_gap_percent,
            "wall_s": self.wall_time,
            "history": [{"intervals": n, "value_s": v} for n, v in self.history],
            "note": self.note,
        }


def optimality_gap(
    solution: Solution,
    *,
    max_intervals: int = MAX_INTERVALS,
    first_intervals: int = FIRST_INTERVALS,
    rel_tol: float = 1e-3,
    max_wall_time: float | None = MAX_WALL_TIME,
    solver_options: Mapping[str, Any] | None = None,
) -> OptimalityGap:
    """The gap of ``solution`` to the fine-mesh optimum of its own task (see the module).

    Args:
        solution: A plan (:func:`emtraj.plan`): its robot, start, goal, μ, motor data and
            constraint objects define the problem.
        max_intervals: The finest mesh allowed [intervals].
        first_intervals: The first mesh [intervals].
        rel_tol: Stop refining when the compared value changes by less than this (relative).
        max_wall_time: Do not start a mesh that would end past this many seconds, and stop an
            IPOPT run there (None: no budget).
        solver_options: CasADi ``nlpsol`` options of the reference's IPOPT
            (:func:`emtraj.ocp.options.reference_nlpsol_options`).

    Raises:
        TaskError: A bad option.
        OptimalityGapError: The reference failed on its first mesh (the message says why).
    """
    started = time.perf_counter()
    if max_wall_time is not None:
        solver_options = merged({"ipopt": {"max_wall_time": float(max_wall_time)}},
                                solver_options)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", RuntimeWarning)
            ref = reference_solution(
                solution.robot, solution.start, solution.goal, solution.mu, initial=solution,
                first_intervals=first_intervals, max_intervals=max_intervals, rel_tol=rel_tol,
                motors=solution.motors, constraints=solution.constraints,
                solver_options=solver_options, max_wall_time=max_wall_time,
                compare="duration" if solution.mu >= 1.0 else "cost",
                refined_solver_options={"ipopt": REFINED_MESH_IPOPT_OPTIONS},
            )
    except InfeasibleTrajectoryError as exc:
        if {"Maximum_WallTime_Exceeded", "User_Requested_Stop"} & set(exc.statuses):
            raise OptimalityGapError(
                f"no optimality gap: the fine-mesh reference's first mesh ({first_intervals} "
                f"intervals) did not finish within the time budget of {max_wall_time:g} s. The "
                "plan itself is unaffected; raise the budget (max_wall_time=, emtraj plan "
                "--gap-budget SECONDS) to get the gap"
            ) from exc
        raise OptimalityGapError(
            f"no optimality gap: the fine-mesh reference failed ({exc}). The plan itself is "
            "unaffected; a larger solver budget (solver_options) or a smaller first mesh may "
            "let the reference converge"
        ) from exc
    note = "; ".join(str(w.message) for w in caught if issubclass(w.category, RuntimeWarning))
    if not note and not ref.converged:
        note = "mesh cap" if 2 * ref.intervals > max_intervals else "time budget"
    return gap_from_reference(solution, ref, time.perf_counter() - started, rel_tol, note)


def gap_from_reference(solution: Solution, ref: ReferenceSolution, wall_time: float,
                       rel_tol: float = 1e-3, note: str = "") -> OptimalityGap:
    """The gap of ``solution`` to a reference already solved for its task."""
    minimum_time = solution.mu >= 1.0
    column = 1 if minimum_time else 2
    history = tuple((n, values[column - 1]) for n, *values in ref.history)
    reference_value = ref.duration if minimum_time else ref.cost
    plan_value = solution.duration if minimum_time else solution.cost
    change = extrapolated = None
    converged = False
    if len(history) >= 2:
        (n_coarse, coarse), (n_fine, fine) = history[-2:]
        change = 100.0 * abs(fine - coarse) / abs(coarse)
        converged = change < 100.0 * rel_tol
        ratio = n_fine / n_coarse
        extrapolated = (ratio * fine - coarse) / (ratio - 1.0)
    return OptimalityGap(
        quantity="T_f" if minimum_time else "J", plan_value=plan_value,
        reference_value=reference_value, reference_duration=ref.duration,
        reference_cost=ref.cost, gap_percent=100.0 * (plan_value / reference_value - 1.0),
        nodes=ref.intervals + 1, converged=converged, mesh_change_percent=change,
        extrapolated=extrapolated, wall_time=wall_time, history=history, note=note,
    )
