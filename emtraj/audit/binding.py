"""Which limits set the plan: the constraints active at the optimum, from the NLP's multipliers.

The dense audit says how close every quantity comes to its limit; the largest ratio is not what
sets T_f, though. On the SCARA the position of joint 2 touches its stop (ratio 1) while the
current is what the optimum trades against T_f. The Lagrange multiplier λ of a constraint row
is the sensitivity of the optimal cost to that row's bound (∂J*/∂bound, first-order
optimality); a row with |λ| > 0 and its value on the bound is *binding*: relaxing it would
lower J (at μ = 1, T_f).

:func:`binding_spans` reads IPOPT's ``lam_g`` at the solution of a transcription whose rows are
:class:`~emtraj.ocp.RowBlock` blocks, maps every row back to its constraint family, joint and
grid time, keeps the rows that are on their bound with a multiplier above
:data:`MULTIPLIER_TOLERANCE` (relative to the largest one), and merges consecutive active grid
points of one family and joint into :class:`BindingSpan` time spans.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..ocp import RowBlock

__all__ = ["BindingSpan", "binding_spans", "describe_binding"]

#: A row counts as binding when |λ| is at least this fraction of the largest |λ| of any
#: constraint row of eq. (14). IPOPT's interior-point multipliers of an inactive row are of the
#: order of its barrier parameter over the slack (≤ 1e-8 at tol = 1e-8), those of an active row
#: of the order of J's sensitivity (1e-3–1 on the SCARA), so 1e-4 separates them by decades.
MULTIPLIER_TOLERANCE = 1e-4

#: ... and when its value is within this of the bound its multiplier pushes against (relative
#: to the bound, the rows being ratios to limits of order 1): IPOPT converges to tol = 1e-8, the
#: slack of an active row is ~1e-8. (An inactive row's barrier multiplier μ/slack can exceed the
#: tolerance above when the slack is small but not zero: measured, an RMS current of 2e-6 of its
#: limit, λ = 5e-6, on the double integrator's mesh.)
ACTIVE_TOLERANCE = 1e-6


@dataclass(frozen=True)
class BindingSpan:
    """One constraint family of one joint active with a non-zero multiplier over a time span."""

    constraint: str
    """The constraint's name (``"current"``, ``"voltage"``, …, :mod:`emtraj.constraints`)."""
    joint: str
    """The joint's name."""
    t_start: float
    """First active grid time [s]."""
    t_end: float
    """Last active grid time [s] (equal to ``t_start`` for one grid point; a constraint over the
    whole move, the RMS current, spans 0 to T_f)."""
    multiplier: float
    """The largest |λ| of the span's rows [s per unit of ratio: ∂J/∂(bound)]."""
    total: float = 0.0
    """Σ |λ| of the span's rows [s per unit of ratio]: to first order, J falls by
    ``total``·ε when every bound of the span is relaxed by ε (a ratio bound 1 -> 1 + ε)."""

    def describe(self) -> str:
        """E.g. ``"current joint1 0.00–0.42 s"``."""
        return f"{self.constraint} {self.joint} {_times(self.t_start, self.t_end)} s"


def binding_spans(
    blocks: Sequence[RowBlock],
    lam_g: np.ndarray,
    g: np.ndarray,
    lbg: np.ndarray,
    ubg: np.ndarray,
    times: Mapping[Any, np.ndarray],
    joint_names: Sequence[str],
    duration: float,
    movable: np.ndarray | None = None,
) -> tuple[BindingSpan, ...]:
    """The binding constraints of a solved NLP, per family, joint and time span.

    Args:
        blocks: The row blocks of g (:class:`~emtraj.ocp.RowBlock`); blocks without a
            constraint name (continuity, running sums) are skipped.
        lam_g: IPOPT's multipliers of g at the solution.
        g: The rows' values at the solution.
        lbg: The rows' lower bounds, as solved (tightened bounds included).
        ubg: The rows' upper bounds, as solved.
        times: For each block kind with one row per grid point, the grid times [s] of its
            rows (e.g. ``{"grid": tau * T_f}``), or under (kind, joint index) for one joint's
            block of that kind (a speed hull's, whose rows differ per joint); a block whose kind
            is missing here, or whose rows do not match, counts as a constraint over the whole
            move (0 to ``duration``).
        joint_names: The joints' names, by index.
        duration: T_f [s].
        movable: Per row, whether any free decision variable moves it. A row that none moves
            (the position at t = 0 and T_f, fixed by eq. 13) cannot bind, whatever multiplier
            the solver leaves on it when it sits on its bound (a goal at a joint stop).

    Returns:
        The spans, sorted by time, then constraint and joint.
    """
    lam_g, g = np.asarray(lam_g, float), np.asarray(g, float)
    lbg, ubg = np.asarray(lbg, float), np.asarray(ubg, float)
    named = [b for b in blocks if b.constraint]
    if not named:
        return ()
    free = np.ones(len(lam_g), bool) if movable is None else np.asarray(movable, dtype=bool)
    largest = max(float(np.max(np.abs(lam_g[b.first:b.last] * free[b.first:b.last]),
                                initial=0.0)) for b in named)
    if not largest > 0:
        return ()
    # (constraint, joint) -> {grid time -> (largest |λ|, Σ |λ|) there}; whole-move rows keyed
    # by None
    active: dict[tuple[str, int], dict[float | None, tuple[float, float]]] = {}
    for block in named:
        rows = slice(block.first, block.last)
        signed, value = lam_g[rows], g[rows]
        lam = np.abs(signed)
        scale = np.maximum(1.0, np.maximum(np.abs(lbg[rows]), np.abs(ubg[rows])))
        scale = np.where(np.isfinite(scale), scale, 1.0)
        # CasADi's sign convention: λ > 0 pushes against the upper bound, λ < 0 the lower
        on_bound = (((signed < 0) & (value - lbg[rows] <= ACTIVE_TOLERANCE * scale))
                    | ((signed > 0) & (ubg[rows] - value <= ACTIVE_TOLERANCE * scale)))
        if movable is not None:
            on_bound &= np.asarray(movable[rows], dtype=bool)
        hits = np.flatnonzero(on_bound & (lam >= MULTIPLIER_TOLERANCE * largest))
        if not len(hits):
            continue
        grid = _row_times(times, block)
        entry = active.setdefault((block.constraint, block.joint), {})
        for i in hits:
            key = None if grid is None or len(grid) != len(lam) else float(grid[i])
            largest_here, total = entry.get(key, (0.0, 0.0))
            entry[key] = (max(largest_here, float(lam[i])), total + float(lam[i]))
    spans: list[BindingSpan] = []
    for (constraint, joint), points in active.items():
        name = joint_names[joint] if 0 <= joint < len(joint_names) else str(joint)
        if None in points:
            spans.append(BindingSpan(constraint, name, 0.0, float(duration), *points.pop(None)))
        spans.extend(_merge(constraint, name, points, _all_times(blocks, times, constraint,
                                                                  joint)))
    return tuple(sorted(spans, key=lambda s: (s.t_start, s.constraint, s.joint)))


def _all_times(blocks: Sequence[RowBlock], times: Mapping[Any, np.ndarray], constraint: str,
               joint: int) -> np.ndarray:
    """Every grid time of a family and joint's rows, sorted: what "consecutive" refers to."""
    mine = [(b, _row_times(times, b)) for b in blocks
            if b.constraint == constraint and b.joint == joint]
    grids = [g for b, g in mine if g is not None and len(g) == b.last - b.first]
    return np.unique(np.concatenate(grids)) if grids else np.zeros(0)


def _row_times(times: Mapping[Any, np.ndarray], block: RowBlock) -> np.ndarray | None:
    """The times [s] of a block's rows: under (kind, joint) when its joint's rows of that
    kind have their own (a speed hull's), else under its kind (None: none).
    """
    own = times.get((block.kind, block.joint))
    return own if own is not None else times.get(block.kind)


def _merge(constraint: str, joint: str, points: Mapping[float | None, tuple[float, float]],
           grid: np.ndarray) -> list[BindingSpan]:
    """Spans of grid points that are consecutive on ``grid`` (their family's sorted times)."""
    spans: list[BindingSpan] = []
    if not points:
        return spans
    timed = sorted((t, lam) for t, lam in points.items() if t is not None)
    index = np.searchsorted(grid, [t for t, _ in timed])
    start = 0
    for k in range(1, len(timed) + 1):
        if k == len(timed) or index[k] > index[k - 1] + 1:
            chunk = timed[start:k]
            spans.append(BindingSpan(constraint, joint, chunk[0][0], chunk[-1][0],
                                     max(lam[0] for _, lam in chunk),
                                     sum(lam[1] for _, lam in chunk)))
            start = k
    return spans


#: :func:`describe_binding` prints times with this many decimals of a second, and joins the
#: spans of one constraint and joint whose printed times are at most one such step apart (a
#: refined plan binds on many short spans).
PRINTED_DECIMALS = 2

#: One printed step of :func:`describe_binding` [s].
PRINTED_RESOLUTION = 10.0 ** -PRINTED_DECIMALS


def describe_binding(spans: Sequence[BindingSpan]) -> str:
    """One line, grouped by constraint and joint, the largest multiplier first: ``"current
    joint1 0.00–0.42, 0.61 s; voltage joint2 0.18 s"`` (``"none reported"`` without spans);
    spans of a group whose printed times are at most :data:`PRINTED_RESOLUTION` apart print as
    one.
    """
    if not spans:
        return "none reported"
    groups: dict[tuple[str, str], list[BindingSpan]] = {}
    for span in spans:
        groups.setdefault((span.constraint, span.joint), []).append(span)
    order = sorted(groups.items(), key=lambda item: -max(s.multiplier for s in item[1]))
    return "; ".join(
        f"{constraint} {joint} " + ", ".join(_times(a, b) for a, b in _joined(members)) + " s"
        for (constraint, joint), members in order
    )


def _joined(spans: Sequence[BindingSpan]) -> list[tuple[float, float]]:
    """The spans' [t_start, t_end] in time order, those whose printed times are at most
    PRINTED_RESOLUTION apart joined.
    """
    out: list[tuple[float, float]] = []
    for span in sorted(spans, key=lambda s: s.t_start):
        printed_gap = (round(span.t_start, PRINTED_DECIMALS)
                       - round(out[-1][1], PRINTED_DECIMALS)) if out else math.inf
        if printed_gap <= PRINTED_RESOLUTION + 1e-9:
            out[-1] = (out[-1][0], max(out[-1][1], span.t_end))
        else:
            out.append((span.t_start, span.t_end))
    return out


def _times(t_start: float, t_end: float) -> str:
    start, end = f"{t_start:.{PRINTED_DECIMALS}f}", f"{t_end:.{PRINTED_DECIMALS}f}"
    return start if start == end else f"{start}–{end}"
