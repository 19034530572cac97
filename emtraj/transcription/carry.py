"""What one spline NLP's solution tells the next, finer one: its multipliers.

The adaptive strategy (:mod:`emtraj.planning.adaptive`) solves a family, splits some of its spans
and solves again from the old trajectory, which the finer family holds exactly. IPOPT started
from that primal point alone re-centres from a large barrier and wanders off it for hundreds of
iterations; started from a primal *and* dual point it stays near the old optimum. The rows of
the two NLPs are the same constraints of eq. (14) on two grids (:class:`~emtraj.ocp.RowBlock`
of ``kind == "grid"``, one row per grid point), so a row's multiplier is carried as a mass per
unit of normalised time: the old rows' multipliers are spread over their cells (half-way to
their neighbours) and each new row takes what falls in its own cell; the rows of a speed hull
(:mod:`emtraj.transcription.hull`: one per control point of p'(τ)) likewise, placed at their
Greville abscissae. The limits over the whole move (one row) keep theirs; the bound multiplier
of T_f is kept, those of the control points (which the knot insertion mixes) start at 0.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ..ocp import RowBlock
from .spline import SplineTranscription


def carried_multipliers(
    new: SplineTranscription, old: SplineTranscription, lam_x: np.ndarray, lam_g: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """``old``'s multipliers (lam_x, lam_g) at its solution, carried to ``new`` (module
    docstring); rows of ``new`` without a counterpart in ``old`` start at 0.
    """
    new_lam_g = np.zeros(_rows(new))
    for mine, other in _matched(new, old):
        old_values = np.asarray(lam_g[other.first:other.last], dtype=float)
        size = mine.last - mine.first
        if mine.kind == "grid" and size == new.n_points and other.last - other.first == (
            old.n_points
        ):
            new_lam_g[mine.first:mine.last] = _redistributed(old.tau, old_values, new.tau)
        elif mine.kind == "hull" and size == new.hull_tau(mine.joint).size and (
            other.last - other.first == old.hull_tau(other.joint).size
        ):
            new_lam_g[mine.first:mine.last] = _redistributed(old.hull_tau(other.joint),
                                                             old_values, new.hull_tau(mine.joint))
        elif size == other.last - other.first:
            new_lam_g[mine.first:mine.last] = old_values
    # rows the new NLP leaves unbounded (grid rows of the motor speed under a hull) hold none
    bounds = new.bounds()
    new_lam_g[np.isinf(bounds["lbg"]) & np.isinf(bounds["ubg"])] = 0.0
    new_lam_x = np.zeros(1 + new.n_free)
    new_lam_x[0] = lam_x[0]
    return new_lam_x, new_lam_g


def carried_row_scale(new: SplineTranscription, old: SplineTranscription,
                      scale: np.ndarray, added: float | None = None) -> np.ndarray:
    """``old``'s per-row tightening factors on ``new``: a grid row takes the factor of the old
    row of its block nearest in normalised time (``added``, if given, where ``new`` has a grid
    point that ``old`` has not), a block of the same size its rows' own, and rows without a
    counterpart 1 (untightened).
    """
    out = np.ones(_rows(new))
    for mine, other in _matched(new, old):
        values = np.asarray(scale[other.first:other.last], dtype=float)
        size = mine.last - mine.first
        if mine.kind == "grid" and size == new.n_points and values.size == old.n_points:
            right = np.clip(np.searchsorted(old.tau, new.tau), 1, old.tau.size - 1)
            nearer_left = new.tau - old.tau[right - 1] <= old.tau[right] - new.tau
            out[mine.first:mine.last] = values[np.where(nearer_left, right - 1, right)]
            if added is not None:
                out[mine.first:mine.last][~np.isin(new.tau, old.tau)] = added
        elif size == values.size:
            out[mine.first:mine.last] = values
    return out


def _redistributed(old_tau: np.ndarray, values: np.ndarray, new_tau: np.ndarray) -> np.ndarray:
    """Point masses ``values`` at ``old_tau`` spread over their cells and gathered into the
    cells of ``new_tau`` (the total is kept; a zero-width cell of a doubled point gets none).
    """
    old_edges = _cell_edges(old_tau)
    cumulative = np.concatenate([[0.0], np.cumsum(values)])
    # a doubled point has a cell of zero width: its mass sits at one edge (keep the sum past it)
    last = np.concatenate([old_edges[1:] != old_edges[:-1], [True]])
    at_new_edges = np.interp(_cell_edges(new_tau), old_edges[last], cumulative[last])
    return np.diff(at_new_edges)


def _cell_edges(tau: np.ndarray) -> np.ndarray:
    """The edges of each point's cell: 0, the midpoints between neighbours, 1."""
    return np.concatenate([[tau[0]], 0.5 * (tau[1:] + tau[:-1]), [tau[-1]]])


def _rows(problem: SplineTranscription) -> int:
    return max((b.last for b in problem.blocks), default=0)


def _matched(new: SplineTranscription, old: SplineTranscription
             ) -> Iterator[tuple[RowBlock, RowBlock]]:
    """Each block of ``new`` with its counterpart in ``old`` (those without one are left out)."""
    theirs = _keyed(old.blocks)
    for key, mine in _keyed(new.blocks).items():
        other = theirs.get(key)
        if other is not None:
            yield mine, other


def _keyed(blocks: tuple[RowBlock, ...]) -> dict[tuple[str, str, int, int], RowBlock]:
    """Blocks by (kind, constraint, joint, occurrence): a constraint may give a joint several
    blocks (e.g. the current on both sides of the friction envelope), in the same order in
    every NLP of one problem.
    """
    seen: dict[tuple[str, str, int], int] = {}
    out = {}
    for block in blocks:
        key = (block.kind, block.constraint, block.joint)
        seen[key] = seen.get(key, -1) + 1
        out[key + (seen[key],)] = block
    return out
