"""The constraint rows of an NLP, g_lower <= g(x, p) <= g_upper, assembled block by block.

Each block remembers what it is (a constraint of eq. 14 for one joint, continuity equalities,
running sums), so that a strategy can tighten one constraint's bounds after an audit, and carry
multipliers from one mesh to a finer one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..constraints import Constraint, Samples


@dataclass(frozen=True)
class RowBlock:
    """Consecutive rows of g.

    ``kind`` is what a transcription says the rows are (``"grid"``, ``"node"``, ``"inner"``,
    ``"move"``, ``"interval"``, ``"sum"``); ``constraint`` and ``joint`` name the constraint
    family and joint index of a constraint's rows (``""`` and -1 for other rows); ``width`` is
    how many rows make one column (e.g. 3n continuity rows per interval).
    """

    kind: str
    first: int
    last: int
    constraint: str = ""
    joint: int = -1
    width: int = 1
    power: int = 1
    """The row is its constraint's ratio to this power (:attr:`Constraint.row_power`)."""


@dataclass
class RowBuilder:
    """Collects the rows of g with their bounds and blocks."""

    rows: list[Any] = field(default_factory=list)
    lower: list[np.ndarray] = field(default_factory=list)
    upper: list[np.ndarray] = field(default_factory=list)
    blocks: list[RowBlock] = field(default_factory=list)
    size: int = 0

    def add(self, expression: Any, lower: float, upper: float, kind: str, *,
            constraint: str = "", joint: int = -1, width: int = 1, power: int = 1) -> None:
        """Append the column ``expression`` with constant bounds [lower, upper]."""
        n = int(expression.shape[0])
        self.rows.append(expression)
        self.lower.append(np.full(n, float(lower)))
        self.upper.append(np.full(n, float(upper)))
        self.blocks.append(RowBlock(kind, self.size, self.size + n, constraint, joint, width,
                                    power))
        self.size += n

    def add_constraints(
        self, constraints: Sequence[Constraint], samples: Samples, kind: str, *,
        move_kind: str | None = None, keep: Callable[[Constraint, Any], bool] | None = None,
        means: bool = False,
    ) -> None:
        """The rows of every constraint object at the samples' grid, joint by joint.

        ``move_kind`` is the kind of constraints over the whole move (default ``kind``);
        ``keep(constraint, row)`` may leave a row out; with ``means`` a limit over the move that
        has a mean form (:attr:`Constraint.quadrature_row`) takes it
        (:meth:`Constraint.mean_rows`).
        """
        for c in constraints:
            mean = means and c.over_the_move and c.quadrature_row
            triples = c.mean_rows(samples) if mean else c.rows(samples)
            for j in np.flatnonzero(c.applies_to(samples)):
                for ratio, lower, upper in triples:
                    row = ratio[:, int(j)]
                    if keep is not None and not keep(c, row):
                        continue
                    self.add(row, lower, upper,
                             (move_kind or kind) if c.over_the_move else kind,
                             constraint=c.name, joint=int(j),
                             power=c.row_power if mean else 1)

    def g(self) -> Any:
        """Every row, stacked."""
        return ca.vertcat(*self.rows)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The lower and upper bounds of every row."""
        return np.concatenate(self.lower), np.concatenate(self.upper)


def tightened(
    blocks: Sequence[RowBlock], lbg: np.ndarray, ubg: np.ndarray,
    backoff: dict[tuple[str, int], float],
) -> tuple[np.ndarray, np.ndarray]:
    """The bounds with every (constraint name, joint index) in ``backoff`` scaled by its factor
    (a factor on the ratio: to the block's :attr:`~RowBlock.power` on its rows).
    """
    lbg, ubg = lbg.copy(), ubg.copy()
    for block in blocks:
        factor = backoff.get((block.constraint, block.joint), 1.0) ** block.power
        lbg[block.first:block.last] *= factor
        ubg[block.first:block.last] *= factor
    return lbg, ubg


def local_tightening(
    blocks: Sequence[RowBlock], grid: np.ndarray, dense: np.ndarray,
    ratios: dict[str, np.ndarray], tolerance: float, margin: float,
) -> np.ndarray:
    """Factors <= 1, one per row of g, that tighten each grid row only where the dense audit
    found its limit exceeded next to it.

    A violated limit of one joint tightened by one factor over the whole move
    (:func:`tightened`) also lowers it where it binds elsewhere, and costs T_f; when the
    violation is a narrow peak between two grid points, only those points need a lower bound.
    Here the rows of a block of ``kind == "grid"`` at the grid points ``grid`` (normalised
    time, one row per point) are scaled by ``(1 - margin) / ratio²`` where ``ratio`` is the
    largest ratio the audit found at ``dense`` points (normalised time) between a row's two
    neighbouring grid points, and exceeds ``1 + tolerance / 2``; a one-row block (a limit over
    the whole move, the RMS current) by its audited ratio (each factor to the block's
    :attr:`~RowBlock.power`: a row that is the ratio squared takes the factor squared).
    ``ratios`` maps a constraint's name to its audited |ratio| (n_dense, n_joints), or
    (1, n_joints) over the move. The square overshoots the ratio found, so that a peak whose
    height moves with the bound is caught in fewer re-solves.
    """
    size = max((b.last for b in blocks), default=0)
    scale = np.ones(size)
    right = np.clip(np.searchsorted(grid, dense), 0, grid.size - 1)
    left = np.maximum(right - 1, 0)
    for block in blocks:
        if block.constraint not in ratios or block.joint < 0:
            continue
        ratio = ratios[block.constraint][:, block.joint]
        rows = block.last - block.first
        if rows == 1:
            local = np.array([float(ratio.max())])
        elif block.kind == "grid" and rows == grid.size:
            local = np.zeros(rows)
            np.maximum.at(local, left, ratio)
            np.maximum.at(local, right, ratio)
        else:
            continue
        over = local > 1.0 + 0.5 * tolerance
        scale[block.first:block.last] = np.where(
            over, ((1.0 - margin) / np.maximum(local, 1.0) ** 2) ** block.power, 1.0)
    return scale
