"""The speed hull: the motor-speed limit (eq. 14b) on the control points of p'(τ).

A B-spline's derivative is a B-spline of one degree less on the inner knots, whose control
points are scaled differences of the curve's (de Boor, *A Practical Guide to Splines*, ch. X):
d_k = p (c_{k+1} − c_k) / (u_{k+p+1} − u_{k+1}). On every span p'(τ) is a convex combination of
the d_k whose basis functions are non-zero there, so bounding those d_k bounds the speed on the
whole span, between grid points too, as the control points within the stops bound the position
(eq. 14a). A cruise at the speed limit (a flat p') meets the bound exactly; where p' curves the
hull is conservative, by O(h²) in the span length h. So the hull is taken on the same curve
with every span split into :data:`SUBDIVISION` equal parts (knot insertion keeps the curve,
Boehm 1980; its control points are a fixed linear map of the old ones): the excess shrinks by
the square of that.

The grid rows of eq. (14b) see the speed at the grid points only; on a speed-bound move the
solver lets it bulge between them, the audit finds it exceeded, and a tightened grid slows the
cruise below the limit (slower than a constant-limit trapezoid: ``docs/adaptive.md``, M7). So
where the audit finds a joint's motor speed exceeded again after one tightening (the mark of a
cruise: the excess moves with the bound), or finds it exceeded on a joint that has a hull
elsewhere, the spans that hold the excess take the hull (:meth:`SpeedHull.widened`,
:meth:`emtraj.planning.planner.Planner.solve_family`): only there, since on a coarse level the
hull of a span where the move accelerates may cost T_f, and a single narrow peak is repaired by
one tightening as any limit is.

The hull is kept as intervals of normalised time per joint, so that it carries over to a finer
family of the same move (its spans inside the intervals take the hull).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ..errors import SolverOptionError
from ..splines.bspline import MIN_SPAN, BSplineFamily

#: The hull of a span is that of the same curve on this many equal sub-spans: on the spans' own
#: control points it costs T_f, on four sub-spans it is as tight as a tightened grid
#: (``benchmarks/benchmark_speed_hull.py``, measured in ``docs/benchmarks.md``).
SUBDIVISION = 4


@dataclass(frozen=True)
class HullBasis:
    """The control points of p'(τ) of one family's curve, on its sub-spans
    (:data:`SUBDIVISION`): a linear map of the waypoints, and where each one acts.
    """

    matrix: np.ndarray
    """(n_hull, n_waypoints): p'(τ)'s control points [per unit of normalised time] from the
    waypoints; only those the waypoints move (the rest-to-rest ends of eq. 13 fix the first two
    and last two at 0)."""
    support: np.ndarray
    """(n_hull, 2): the interval of normalised time where each one's basis function is
    non-zero."""
    greville: np.ndarray
    """(n_hull,): each one's Greville abscissa [-] (where its multiplier sits, for a warm start
    and the binding spans)."""

    @classmethod
    def of(cls, family: BSplineFamily) -> HullBasis:
        """The basis of ``family``: its curve as a member of the family with every span split
        into :data:`SUBDIVISION` parts (exact: the finer family holds it), then that family's
        :attr:`~emtraj.splines.bspline.BSplineFamily.derivative_control_matrix`.
        """
        s = family.knot_fractions
        parts = np.linspace(0.0, 1.0, SUBDIVISION + 1)[1:-1]
        wide = np.diff(s) / SUBDIVISION > MIN_SPAN
        inner = (s[:-1, None] + np.diff(s)[:, None] * parts[None, :])[wide].ravel()
        fine = family.with_breakpoints(np.union1d(s, inner))
        # the finer family's waypoints of the same curve, column by column: a linear map
        to_fine = fine.project(family, np.eye(family.n_waypoints))
        matrix = fine.derivative_control_matrix @ to_fine
        u, degree = fine.knot_vector[1:-1], fine.degree
        k = np.arange(matrix.shape[0])
        # basis k of degree p − 1 on the inner knots u is non-zero on (u_k, u_{k+p})
        support = np.column_stack([u[k], u[k + degree]])
        greville = np.array([u[i + 1:i + degree].mean() for i in k])
        moved = np.any(np.abs(matrix) > 1e-12 * np.max(np.abs(matrix)), axis=1)
        return cls(matrix[moved], support[moved], greville[moved])


@dataclass(frozen=True)
class SpeedHull:
    """Where a B-spline NLP bounds joints' motor speed on p'(τ)'s control points: per joint,
    closed intervals of normalised time, merged and sorted (empty: nowhere).
    """

    intervals: tuple[tuple[int, float, float], ...] = ()
    """(joint index, τ_start, τ_end) [-], sorted by joint, then time; disjoint per joint."""

    def __bool__(self) -> bool:
        """Whether the hull holds anywhere."""
        return bool(self.intervals)

    @property
    def joints(self) -> tuple[int, ...]:
        """The joints (indices) with a hull somewhere, sorted."""
        return tuple(sorted({j for j, _, _ in self.intervals}))

    def covers(self, joint: int, tau: np.ndarray) -> np.ndarray:
        """Per point of ``tau`` (normalised time), whether a hull interval of ``joint`` holds
        it (its end points included: p' at a breakpoint is in the hull of either span's
        control points).
        """
        tau = np.asarray(tau, dtype=float)
        inside = np.zeros(tau.shape, dtype=bool)
        for j, lo, hi in self.intervals:
            if j == joint:
                inside |= (tau >= lo) & (tau <= hi)
        return inside

    def rows(self, basis: HullBasis, joint: int) -> tuple[np.ndarray, np.ndarray]:
        """The rows of ``basis`` this hull bounds for ``joint`` (those whose basis function is
        non-zero on one of its intervals), and their Greville abscissae [-].
        """
        wanted = np.zeros(basis.matrix.shape[0], dtype=bool)
        for j, lo, hi in self.intervals:
            if j == joint:
                wanted |= (basis.support[:, 0] < hi) & (basis.support[:, 1] > lo)
        return basis.matrix[wanted], basis.greville[wanted]

    def widened(self, breakpoints: np.ndarray, joint: int, tau: Iterable[float]) -> SpeedHull:
        """This hull and, for ``joint``, every span of ``breakpoints`` (normalised time) that
        holds a point of ``tau`` (where the audit found the motor speed exceeded).
        """
        s = np.asarray(breakpoints, dtype=float)
        points = np.asarray(list(tau), dtype=float)
        spans = np.unique(np.clip(np.searchsorted(s, points, side="right") - 1, 0, s.size - 2))
        added = [(int(joint), float(s[i]), float(s[i + 1])) for i in spans]
        return SpeedHull(_merged(self.intervals + tuple(added)))

    @classmethod
    def checked(cls, hull: SpeedHull | None, dof: int, bspline: bool, motor_speed: bool
                ) -> SpeedHull:
        """``hull`` (None: none), checked for an NLP of ``dof`` joints: a B-spline family (its
        control points bound it; the paper's families interpolate their waypoints) with the
        motor-speed limit among its constraints.
        """
        hull = hull or cls()
        if not hull:
            return hull
        if not bspline:
            raise SolverOptionError("speed_hull needs a B-spline family (the paper's splines "
                                    "interpolate their waypoints; they are not control points)")
        if not motor_speed:
            raise SolverOptionError("speed_hull: the problem has no motor-speed limit (eq. 14b)")
        for joint, lo, hi in hull.intervals:
            if not 0 <= joint < dof or not 0.0 <= lo < hi <= 1.0:
                raise SolverOptionError(
                    f"speed_hull interval {(joint, lo, hi)}: a joint index in 0 .. {dof - 1} "
                    "and 0 <= start < end <= 1 (normalised time)")
        return cls(_merged(hull.intervals))


#: No hull anywhere (the default of every NLP).
NO_HULL = SpeedHull()


def _merged(intervals: tuple[tuple[int, float, float], ...]) -> tuple[tuple[int, float, float],
                                                                        ...]:
    """The intervals sorted, those of one joint that touch or overlap joined."""
    out: list[tuple[int, float, float]] = []
    for joint, lo, hi in sorted(intervals):
        if out and out[-1][0] == joint and lo <= out[-1][2]:
            out[-1] = (joint, out[-1][1], max(out[-1][2], hi))
        else:
            out.append((joint, lo, hi))
    return tuple(out)
