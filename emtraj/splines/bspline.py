"""Clamped B-splines of chosen degree and continuity: the family the adaptive planner refines.

The paper's families (:mod:`emtraj.splines.polynomial`) interpolate waypoints with a C4 quintic or
a C2 cubic: every coefficient depends on every waypoint (a global linear system), and the jerk — so
the current rate dI/dt and, through L·dI/dt, the voltage of eq. (7a) — cannot jump. The
minimum-time optimum of the SCARA is bang-bang in current with ramps of 1–2 ms under the
current-rate bound, which such a family reaches only with many segments.

:class:`BSplineFamily` is a clamped B-spline of degree ``p`` on the breakpoints
``0 = s_0 < ... < s_l = 1`` (normalised time τ = t/T), each interior breakpoint repeated
``p - r`` times so that the spline is C^r there (``r >= 2``: the current stays continuous, its
rate may jump when ``r = 2``). With the full knot vector ``u`` (``p + 1`` copies of 0 and of 1
around the repeated breakpoints) and ``n`` control points ``c_0 ... c_{n-1}``::

    p(τ) = Σ_k c_k N_{k,p}(τ),     n = len(u) - p - 1 = p + 1 + Σ_k (p - r_k),

with the Cox–de Boor basis ``N_{k,p}`` (de Boor, *A Practical Guide to Splines*, 1978, ch. IX).
Each ``N_{k,p}`` is nonzero on at most ``p + 1`` knot spans, so a control point moves the
trajectory only locally: the NLP's constraint Jacobian is banded.

Rest-to-rest ends (eq. 13b, 13c): for a clamped spline ``p'(0) ∝ c_1 - c_0`` and ``p''(0)`` is a
combination of ``c_0, c_1, c_2`` that vanishes, once ``c_1 = c_0``, iff ``c_2 = c_1``; so
``c_0 = c_1 = c_2 = q_i`` and ``c_{n-3} = c_{n-2} = c_{n-1} = q_f`` give eq. (13) exactly. The
*waypoints* of this family (in the sense of :class:`emtraj.splines.polynomial.Spline`: the rows
``W`` the trajectory is linear in) are ``q_i``, the free control points ``c_3 ... c_{n-4}`` and
``q_f``; :attr:`BSplineFamily.control_point_expansion` maps them to ``c``. Their
:attr:`~BSplineFamily.waypoint_fractions` are the Greville abscissae
``(u_{k+1} + ... + u_{k+p}) / p`` of those control points, where the control polygon lies close to
the curve (used for starting guesses).

Position limits (eq. 14a) hold exactly: a B-spline lies in the convex hull of its control
points (de Boor, ch. IX), so control points within the joint stops — the NLP's variable bounds,
which IPOPT keeps exactly — keep the whole trajectory within them, between grid points too.

Evaluation goes through the same piecewise-polynomial form as the paper's families, so that the
transcription, the audit and :class:`emtraj.Solution` treat both alike: on every span the
B-spline basis is expanded once, exactly, into powers of ``v = (τ - s_i) / h_i`` by the
Cox–de Boor recursion carried out on polynomials in ``v``. No linear system is solved, so
:attr:`~BSplineFamily.condition_number` is 1.

Refining a family by inserting breakpoints (:meth:`BSplineFamily.with_breakpoints`) gives a
family that contains the old one (its knot vector is a superset, Boehm 1980); the old
trajectory's control points in the new family (:meth:`BSplineFamily.project`) are then exact.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.polynomial import polynomial as P

from ..errors import SplineError
from .polynomial import Spline

__all__ = ["BSplineFamily", "MIN_CONTINUITY"]

#: The lowest continuity at a breakpoint: C2 keeps the current (∝ q̈ through eq. 5) continuous,
#: which a finite current-rate bound (eq. 14e) requires.
MIN_CONTINUITY = 2

#: Degrees a family may have.
DEGREES = (3, 4, 5, 6, 7)

#: Breakpoint fractions closer than this [normalised time] are refused (a span of zero length).
MIN_SPAN = 1e-9


class BSplineFamily(Spline):
    """A clamped B-spline of ``degree`` that is C^``continuity`` at every interior breakpoint,
    rest-to-rest at both ends (eq. 13); see the module docstring.

    Attributes (besides those of :class:`~emtraj.splines.polynomial.Spline`):
        continuity: (l - 1,) ints, the order of continuity at every interior breakpoint.
        knot_vector: (n_control + degree + 1,), the full clamped knot vector ``u``.
        n_control: ``n``, the number of B-spline control points.
        control_point_expansion: (n_control, n_waypoints), maps the waypoints ``W`` (start, free
            control points, goal) to the B-spline control points ``c``.
    """

    kind = "bspline"
    degree = 5
    min_segments = 1

    def __init__(self, degree: int, breakpoints: Any, continuity: Any = MIN_CONTINUITY):
        """The family of ``degree`` (3 .. 7) on ``breakpoints`` (``0 = s_0 < ... < s_l = 1``,
        normalised time), C^``continuity`` at each interior breakpoint (one value for all or
        ``l - 1`` values, each in 2 .. degree - 1).

        Raises:
            SplineError: A degree, breakpoint or continuity out of range, or too few control
                points for the rest-to-rest ends.
        """
        if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)) or (
            int(degree) not in DEGREES
        ):
            raise SplineError(f"B-spline degree must be an int in 3 .. 7, got {degree!r}")
        self.degree = p = int(degree)
        s = np.asarray(breakpoints, dtype=float)
        if s.ndim != 1 or s.size < 2:
            raise SplineError(
                f"B-spline breakpoints must be a 1-D array of >= 2 values, got {s.tolist()}"
            )
        self.segments = nseg = s.size - 1
        self.knot_fractions = self._check_fractions(s)
        if np.any(np.diff(self.knot_fractions) < MIN_SPAN):
            raise SplineError(
                f"B-spline breakpoints {s.tolist()} have a span shorter than {MIN_SPAN} "
                "(normalised time); merge the nearly equal breakpoints"
            )
        raw = np.asarray(continuity)
        if raw.ndim > 1 or (raw.ndim == 1 and raw.size != nseg - 1) or not np.all(
            np.equal(np.mod(raw, 1), 0)
        ):
            raise SplineError(
                f"B-spline continuity must be one int or {nseg - 1} ints (one per interior "
                f"breakpoint), got {raw.tolist()}"
            )
        r = np.broadcast_to(raw, (nseg - 1,)).astype(int)
        if np.any(r < MIN_CONTINUITY) or np.any(r > p - 1):
            raise SplineError(
                f"B-spline of degree {p}: continuity at each interior breakpoint must be in "
                f"{MIN_CONTINUITY} .. {p - 1}, got {raw.tolist()}"
            )
        self.continuity = r.copy()
        interior = np.repeat(self.knot_fractions[1:-1], p - r)
        self.knot_vector = np.concatenate([np.zeros(p + 1), interior, np.ones(p + 1)])
        self.n_control = n = self.knot_vector.size - p - 1
        if n < 6:
            raise SplineError(
                f"B-spline of degree {p} with {nseg} segments has {n} control points; rest-to-"
                "rest ends (eq. 13) fix six of them, so at least 6 are needed (add breakpoints)"
            )
        self.n_waypoints = n - 4
        self.n_free = n - 6
        expansion = np.zeros((n, self.n_waypoints))
        expansion[:3, 0] = 1.0
        expansion[3:n - 3, 1:-1] = np.eye(self.n_free)
        expansion[n - 3:, -1] = 1.0
        self.control_point_expansion = expansion
        greville = np.array([self.knot_vector[k + 1:k + p + 1].mean() for k in range(n)])
        self.waypoint_fractions = np.concatenate([[0.0], greville[3:n - 3], [1.0]])

        # Scaled coefficients per span: d[i, j, k] multiplies v^j in N_k on span i.
        basis = _span_polynomials(self.knot_vector, p, self.knot_fractions)
        self._scaled = np.einsum("ijk,kw->ijw", basis, expansion)
        h = np.diff(self.knot_fractions)
        powers = h[:, None] ** np.arange(p + 1)[None, :]
        self.coefficient_matrix = (self._scaled / powers[:, :, None]).reshape(
            nseg * (p + 1), self.n_waypoints
        )
        self.extra_point_matrix = np.zeros((0, self.n_waypoints))
        self.control_point_matrix = self.basis(self.knot_fractions, 0)
        self.condition_number = 1.0
        # p'(τ) is a B-spline of degree p − 1 on u[1:-1] with control points
        # d_k = p (c_{k+1} − c_k) / (u_{k+p+1} − u_{k+1}) (de Boor, ch. X)
        u = self.knot_vector
        scale = p / (u[p + 1:n + p] - u[1:n])
        self.derivative_control_matrix = (scale[:, None] * np.diff(np.eye(n), axis=0)
                                          ) @ expansion
        """(n_control − 1, n_waypoints): the control points of p'(τ) [per unit of normalised
        time] from the waypoints; p'(τ) lies in their convex hull, so bounding them bounds the
        velocity everywhere (q̇ = p'(τ) / T_f)."""

    @classmethod
    def uniform(cls, segments: int, degree: int = 5, continuity: int = MIN_CONTINUITY
                ) -> BSplineFamily:
        """The family on ``segments`` equal spans."""
        return cls(degree, np.linspace(0.0, 1.0, int(segments) + 1), continuity)

    # ------------------------------------------------------------------------- structure
    def _extra_knots(self) -> tuple[int, ...]:
        return ()

    def __repr__(self) -> str:
        """The family, e.g. ``BSplineFamily(degree=5, breakpoints=[...], continuity=[...])``."""
        return (
            f"BSplineFamily(degree={self.degree}, breakpoints={self.knot_fractions.tolist()}, "
            f"continuity={self.continuity.tolist()})"
        )

    @property
    def key(self) -> tuple:
        """A hashable key of the family (degree, breakpoints, continuities)."""
        return (self.kind, self.degree, tuple(self.knot_fractions.tolist()),
                tuple(self.continuity.tolist()))

    def bspline_control_points(self, waypoints: Any) -> np.ndarray:
        """The B-spline control points ``c`` (n_control, n_joints) [rad or m] of ``W``."""
        return self.control_point_expansion @ self._as_waypoints(waypoints)

    def with_breakpoints(self, breakpoints: Any, continuity: Any = None) -> BSplineFamily:
        """The family of the same degree on other breakpoints (by default each old breakpoint
        keeps its continuity and every new one gets the lowest continuity present).
        """
        s = np.unique(np.asarray(breakpoints, dtype=float))
        if continuity is None:
            default = int(self.continuity.min()) if self.continuity.size else MIN_CONTINUITY
            old = dict(zip(self.knot_fractions[1:-1].tolist(), self.continuity.tolist(),
                           strict=True))
            continuity = [old.get(x, default) for x in s[1:-1].tolist()]
        return BSplineFamily(self.degree, s, continuity if len(s) > 2 else MIN_CONTINUITY)

    def project(self, old: Spline, waypoints: Any, samples_per_span: int = 12) -> np.ndarray:
        """Waypoints of this family closest to the spline ``old`` through ``waypoints``.

        Least squares in position on ``samples_per_span`` points per span of either family;
        exact (to rounding) when this family contains the old trajectory, e.g. after
        :meth:`with_breakpoints` added breakpoints to a B-spline of the same degree whose
        continuities did not rise. Start and goal are kept exactly.
        """
        w_old = np.asarray(waypoints, dtype=float)
        marks = np.union1d(self.knot_fractions, old.knot_fractions)
        u = np.linspace(0.0, 1.0, samples_per_span + 1)[:-1]
        tau = np.append((marks[:-1, None] + np.diff(marks)[:, None] * u).ravel(), 1.0)
        target = old.basis(tau, 0) @ w_old
        basis = self.basis(tau, 0)
        fixed = basis[:, [0, -1]] @ np.vstack([w_old[0], w_old[-1]])
        free, *_ = np.linalg.lstsq(basis[:, 1:-1], target - fixed, rcond=None)
        return np.vstack([w_old[0], free, w_old[-1]])

    def symbolic_linear_system(self, knot_fractions: Any) -> Any:
        """Not available: a B-spline solves no linear system (see the module docstring)."""
        raise SplineError(
            "BSplineFamily has no defining linear system; its breakpoints are fixed numbers"
        )


def _span_polynomials(knots: np.ndarray, degree: int, breakpoints: np.ndarray) -> np.ndarray:
    """Every basis function on every span as a polynomial in the span's ``v = (τ - s_i) / h_i``.

    Returns (spans, degree + 1, n_control) coefficients of ``v^j``. The Cox–de Boor recursion
    ``N_{k,q} = (τ - u_k)/(u_{k+q} - u_k) N_{k,q-1} + (u_{k+q+1} - τ)/(u_{k+q+1} - u_{k+1})
    N_{k+1,q-1}`` (terms with a zero denominator dropped) is carried out on polynomials in v,
    with τ = s_i + h_i v, starting from ``N_{r,0} = 1`` on the span's knot interval ``r``.
    """
    n = knots.size - degree - 1
    spans = breakpoints.size - 1
    out = np.zeros((spans, degree + 1, n))
    for i in range(spans):
        a, h = breakpoints[i], breakpoints[i + 1] - breakpoints[i]
        r = int(np.searchsorted(knots, a, side="right") - 1)  # u_r <= a < u_{r+1}
        tau = np.array([a, h])  # τ as a polynomial in v
        basis = {r: np.array([1.0])}  # the nonzero functions of order q: N_{r-q .. r, q}
        for q in range(1, degree + 1):
            nxt: dict[int, np.ndarray] = {}
            for k in range(r - q, r + 1):
                term = np.zeros(1)
                left, right = basis.get(k), basis.get(k + 1)
                if left is not None and knots[k + q] > knots[k]:
                    factor = (tau - np.array([knots[k], 0.0])) / (knots[k + q] - knots[k])
                    term = P.polyadd(term, P.polymul(factor, left))
                if right is not None and knots[k + q + 1] > knots[k + 1]:
                    factor = (np.array([knots[k + q + 1], 0.0]) - tau) / (
                        knots[k + q + 1] - knots[k + 1]
                    )
                    term = P.polyadd(term, P.polymul(factor, right))
                nxt[k] = term
            basis = nxt
        for k, poly in basis.items():
            out[i, : poly.size, k] = poly[: degree + 1]
    return out
