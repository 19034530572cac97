"""Algebraic polynomial splines for joint trajectories (Chettibi & Lemoine 2007, section III).

Each joint trajectory ``q(t)`` on ``[0, T]`` (``t`` in s, ``q`` in rad for a revolute joint or m
for a prismatic one) is a spline of degree ``m`` with ``l`` segments which interpolates control
points ``(t_0, theta_0) ... (t_l, theta_l)``, ``t_0 = 0 < t_1 < ... < t_l = T``, with
``theta_0 = q_i`` and ``theta_l = q_f`` (eq. 13a) and with zero velocity and acceleration at both
ends (eq. 13b, 13c). On segment ``i`` the paper writes (eq. 15)::

    q(t) = f_i(t) = sum_j a_ji (t - t_{i-1})^j,      t_{i-1} <= t <= t_i.

Two kinds are provided:

* :class:`QuinticSpline` (``m = 5``, ``l >= 1``): C4 at the interior knots, passes through all
  ``l + 1`` control points. ``6 l`` unknowns = ``2 l`` interpolation + ``4 (l - 1)`` continuity
  + 4 boundary conditions. Its waypoints are ``theta_0 ... theta_l``.
* :class:`CubicSpline` (``m = 3``, ``l >= 3``), the scheme of Lin, Chang & Luh (1983; the paper's
  ref. [2]: IEEE Trans. Automatic Control 28, pp. 1066-1073) as used in section IV: a C2 cubic
  spline with two *extra* control points at ``t_1`` and ``t_{l-1}`` whose values are unknowns,
  fixed by the four end conditions (13b, 13c). ``4 l + 2`` unknowns = ``2 l`` interpolation +
  ``2 (l - 1)`` continuity + 4 boundary conditions. Its waypoints are ``theta_0`` (at ``t_0``),
  the ``l - 3`` free waypoints (at ``t_2 ... t_{l-2}``) and ``theta_l`` (at ``t_l``).

Time scaling
------------
The knots are ``t_k = T s_k`` with fixed fractions ``0 = s_0 < ... < s_l = 1``. Every condition
above is invariant under a change of time scale, so ``q(t) = p(t / T)`` where ``p`` on ``[0, 1]``
depends *linearly* on the waypoints and not on ``T``, and ``d^k q / dt^k = p^(k)(t / T) / T^k``.
Hence a family (kind, segments, knot fractions) is summarised by one numeric matrix,
:attr:`Spline.coefficient_matrix`, and on a fixed grid by the matrices :meth:`Spline.basis`::

    q^(k)(t_j) = basis(t_j / T, k) @ W / T**k          (W: waypoints, rows = waypoints)

so that in an NLP the trajectory and its derivatives are linear in the waypoints and cheap.

Coefficients are reported in normalised local time: on segment ``i`` (1-based),
``p(tau) = sum_j c_ji (tau - s_{i-1})^j``; the paper's coefficients of eq. (15) are
``a_ji = c_ji / T**j``.

Numerics
--------
The square linear system is assembled (:func:`_linear_system`) in the *scaled* local variable
``v = (tau - s_{i-1}) / h_i`` with ``h_i = s_i - s_{i-1}``, whose unknowns ``d_ji = c_ji h_i^j`` all
have the scale of the waypoints; the continuity rows then depend only on the ratios
``h_i / h_{i+1}``. It is solved exactly once with :func:`numpy.linalg.solve`. Measured 2-norm
condition numbers of that matrix, l = 1 .. 16: with uniform knots, quintic 431 (l = 1), 213 for
every l >= 5; cubic 20.5 (l = 3) rising to 29.8 (l = 16); with random knots whose gaps differ by
up to a factor of 4 (50 draws per l), at most 1.7e4 (quintic) and 2.4e2 (cubic). Keeping raw
powers of ``(tau - s_{i-1})`` as unknowns instead grows it to 3.6e6 (quintic, uniform, l = 16).
:attr:`Spline.condition_number` holds the value for each instance, and a system whose condition
number exceeds :data:`MAX_CONDITION_NUMBER` (knot fractions too unevenly spaced) is refused.
"""

from __future__ import annotations

import abc
from collections.abc import Sequence
from math import comb, factorial
from typing import Any

import casadi
import numpy as np

from ..errors import SplineError

__all__ = [
    "MAX_CONDITION_NUMBER",
    "SPLINE_KINDS",
    "CubicSpline",
    "QuinticSpline",
    "Spline",
    "make_spline",
]

#: A spline family whose linear system is worse conditioned than this is refused (SplineError):
#: its coefficients could lose up to 12 of their 16 significant digits. Reasonable knots give
#: 1e2 .. 1e4 (see the module docstring); only nearly coincident knots come near this.
MAX_CONDITION_NUMBER = 1e12

#: How far (in normalised time) ``tau`` may stray outside ``[0, 1]`` through rounding (e.g. from
#: ``t / T``) before :meth:`Spline.basis` refuses it; such values are clipped onto ``[0, 1]``.
TAU_ROUNDOFF = 1e-12

_CasadiMatrix = (casadi.SX, casadi.MX, casadi.DM)


def _is_casadi(x) -> bool:
    return isinstance(x, _CasadiMatrix)


def _linear_system(
    degree: int,
    segments: int,
    extra_knots: Sequence[int],
    ratios: Any,
) -> tuple[int, list[tuple[int, int, Any]], list[tuple[int, int]]]:
    """Assemble, row by row, the square linear system that defines a spline family.

    Unknowns, in this order (``m = degree``, ``l = segments``, segments numbered from 0 here):

    * ``d[j, i]`` at column ``i (m + 1) + j``: the coefficient of ``v^j`` on segment ``i``, where
      ``v = (tau - s_i) / h_i`` runs over ``[0, 1]`` on that segment, ``h_i = s_{i+1} - s_i``;
    * ``e[n]`` at column ``l (m + 1) + n``: the value at knot ``extra_knots[n]`` (the cubic's
      extra control points of Lin, Chang & Luh; none for the quintic).

    The right-hand side has one column per waypoint: every knot not in ``extra_knots`` carries
    the next waypoint, in knot order. ``ratios[i] = h_i / h_{i+1}`` (``l - 1`` values) are the
    only way the knot fractions enter; they may be floats or CasADi expressions.

    Returns ``(n, a_entries, r_entries)``: the size ``n`` of the system, the nonzero entries
    ``(row, column, value)`` of the matrix, and the nonzero entries ``(row, waypoint)`` (all equal
    to 1) of the right-hand side.
    """
    m, nseg = degree, segments
    n_coef = nseg * (m + 1)
    n = n_coef + len(extra_knots)

    def col(i: int, j: int) -> int:  # column of d[j, i]
        return i * (m + 1) + j

    # What each knot value is: ("w", waypoint index) or ("e", column of the extra unknown).
    knot_value: list[tuple[str, int]] = []
    n_w = 0
    for k in range(nseg + 1):
        if k in extra_knots:
            knot_value.append(("e", n_coef + list(extra_knots).index(k)))
        else:
            knot_value.append(("w", n_w))
            n_w += 1

    a: list[tuple[int, int, object]] = []
    r: list[tuple[int, int]] = []
    row = 0

    def equals_knot_value(k: int) -> None:  # the current row's polynomial expression = value(k)
        kind, index = knot_value[k]
        if kind == "w":
            r.append((row, index))
        else:
            a.append((row, index, -1.0))

    # 1. Interpolation, 2 l rows: each segment takes the knot values at both of its ends,
    #    p_i(v=0) = d[0, i] = value(s_i) and p_i(v=1) = sum_j d[j, i] = value(s_{i+1}).
    #    (This also makes the spline C0.)
    for i in range(nseg):
        a.append((row, col(i, 0), 1.0))
        equals_knot_value(i)
        row += 1
        for j in range(m + 1):
            a.append((row, col(i, j), 1.0))
        equals_knot_value(i + 1)
        row += 1

    # 2. Continuity of derivatives 1 .. m-1 at the l - 1 interior knots, (m - 1)(l - 1) rows.
    #    d^k p/dtau^k at the end of segment i is sum_{j>=k} j!/(j-k)! d[j, i] / h_i^k and at the
    #    start of segment i+1 it is k! d[k, i+1] / h_{i+1}^k; the row is that difference times
    #    h_i^k / k!:   sum_{j>=k} C(j, k) d[j, i] - (h_i / h_{i+1})^k d[k, i+1] = 0.
    for k in range(1, m):
        for i in range(nseg - 1):
            for j in range(k, m + 1):
                a.append((row, col(i, j), float(comb(j, k))))
            a.append((row, col(i + 1, k), -(ratios[i] ** k)))
            row += 1

    # 3. Boundary conditions (13b, 13c), 4 rows: p'(0) = p''(0) = 0 on the first segment,
    #    p'(1) = p''(1) = 0 on the last (the factors 1/h, 2/h^2 are dropped, the RHS being 0).
    a.append((row, col(0, 1), 1.0))
    row += 1
    a.append((row, col(0, 2), 1.0))
    row += 1
    for k in (1, 2):
        for j in range(k, m + 1):
            a.append((row, col(nseg - 1, j), float(comb(j, k))))
        row += 1

    assert row == n, f"the spline system has {row} rows for {n} unknowns"
    return n, a, r


def _derivative_powers(v: np.ndarray, degree: int, derivative: int) -> np.ndarray:
    """``P[a, j] = d^k/dv^k v^j`` at ``v[a]`` (``k = derivative``), shape (len(v), degree+1)."""
    p = np.zeros((v.size, degree + 1))
    for j in range(derivative, degree + 1):
        p[:, j] = factorial(j) / factorial(j - derivative) * v ** (j - derivative)
    return p


def _check_derivative(derivative) -> int:
    if isinstance(derivative, bool) or not isinstance(derivative, (int, np.integer)):
        raise SplineError(f"derivative must be a non-negative int, got {derivative!r}")
    if derivative < 0:
        raise SplineError(f"derivative must be a non-negative int, got {derivative}")
    return int(derivative)


class Spline(abc.ABC):
    """A family of splines of one kind with a fixed number of segments and knot fractions.

    A member of the family is chosen by its waypoints ``W``, an array of shape
    ``(n_waypoints, n_joints)`` (``q`` in rad or m): the start, the free interior waypoints and the
    goal, interpolated at :attr:`waypoint_fractions` of the duration. A 1-D ``W`` is a single joint
    and gives results without the joint axis. Everything is linear in ``W``.

    Attributes:
    ----------
    kind, degree, min_segments
        ``"quintic"``, 5, 1 or ``"cubic"``, 3, 3.
    segments : int
        ``l``, the number of polynomial pieces.
    knot_fractions : ndarray, shape (l + 1,)
        ``s_k``, the knots in normalised time, ``0 = s_0 < ... < s_l = 1``.
    n_waypoints, n_free : int
        Number of waypoints (quintic ``l + 1``, cubic ``l - 1``), and of free ones (``- 2``).
    waypoint_fractions : ndarray, shape (n_waypoints,)
        The knot fractions at which the waypoints are interpolated.
    coefficient_matrix : ndarray, shape (l (degree + 1), n_waypoints)
        Row ``i (degree + 1) + j`` (segments from 0) maps ``W`` to the coefficient ``c_ji`` of
        ``(tau - s_i)^j`` on segment ``i``, in normalised time (eq. 15 with ``T = 1``).
    extra_point_matrix : ndarray, shape (n_extra, n_waypoints)
        Maps ``W`` to the values at the extra knots (cubic: ``s_1`` and ``s_{l-1}``; quintic: none).
    control_point_matrix : ndarray, shape (l + 1, n_waypoints)
        Maps ``W`` to the spline's value at every knot.
    condition_number : float
        2-norm condition number of the (scaled) linear system that was solved.
    """

    kind: str
    degree: int
    min_segments: int

    def __init__(self, segments: int, knot_fractions: Sequence[float] | None = None):
        """A spline family of ``segments`` segments at ``knot_fractions`` (uniform by default)."""
        if isinstance(segments, bool) or not isinstance(segments, (int, np.integer)):
            raise SplineError(
                f"{self.kind} spline: segments must be an int >= {self.min_segments}, "
                f"got {segments!r}"
            )
        if segments < self.min_segments:
            raise SplineError(
                f"{self.kind} spline: segments must be >= {self.min_segments}, got {segments}"
            )
        self.segments = nseg = int(segments)
        self.knot_fractions = self._check_fractions(knot_fractions)

        self.n_waypoints = nseg + 1 - len(self._extra_knots())
        self.n_free = self.n_waypoints - 2
        waypoint_knots = [k for k in range(nseg + 1) if k not in self._extra_knots()]
        self.waypoint_fractions = self.knot_fractions[waypoint_knots]

        h = np.diff(self.knot_fractions)
        n, a_entries, r_entries = _linear_system(
            self.degree, nseg, self._extra_knots(), h[:-1] / h[1:]
        )
        a = np.zeros((n, n))
        for i, j, v in a_entries:
            a[i, j] = v  # each (row, column) occurs once in _linear_system
        rhs = np.zeros((n, self.n_waypoints))
        for i, w in r_entries:
            rhs[i, w] = 1.0
        self.condition_number = float(np.linalg.cond(a))
        if not self.condition_number < MAX_CONDITION_NUMBER:
            raise SplineError(
                f"{self.kind} spline with {nseg} segments: knot fractions "
                f"{self.knot_fractions.tolist()} are too unevenly spaced (condition number "
                f"{self.condition_number:.3g} > {MAX_CONDITION_NUMBER:.0e})"
            )
        x = np.linalg.solve(a, rhs)
        n_coef = nseg * (self.degree + 1)
        # Scaled coefficients d[i, j, :] of v^j, v = (tau - s_i) / h_i: used for evaluation.
        self._scaled = x[:n_coef].reshape(nseg, self.degree + 1, self.n_waypoints)
        powers = h[:, None] ** np.arange(self.degree + 1)[None, :]
        self.coefficient_matrix = (self._scaled / powers[:, :, None]).reshape(
            n_coef, self.n_waypoints
        )
        self.extra_point_matrix = x[n_coef:]
        # Value at every knot: exactly the waypoint, or the solved extra point.
        self.control_point_matrix = np.zeros((nseg + 1, self.n_waypoints))
        self.control_point_matrix[waypoint_knots, np.arange(self.n_waypoints)] = 1.0
        self.control_point_matrix[list(self._extra_knots())] = self.extra_point_matrix

    # ----------------------------------------------------------------------------- structure
    @classmethod
    def default_knot_fractions(cls, segments: int) -> np.ndarray:
        """Knot fractions used when none are given: uniform."""
        return np.linspace(0.0, 1.0, segments + 1)

    @abc.abstractmethod
    def _extra_knots(self) -> tuple[int, ...]:
        """Indices of the knots whose values are unknowns rather than waypoints."""

    def _check_fractions(self, knot_fractions) -> np.ndarray:
        nseg = self.segments
        if knot_fractions is None:
            return self.default_knot_fractions(nseg)
        s = np.array(knot_fractions, dtype=float)
        what = f"{self.kind} spline with {nseg} segments: knot_fractions {s.tolist()}"
        if s.shape != (nseg + 1,):
            raise SplineError(f"{what} must be {nseg + 1} values, got shape {s.shape}")
        if not np.all(np.isfinite(s)):
            raise SplineError(f"{what} must be finite")
        if s[0] != 0.0 or s[-1] != 1.0:
            raise SplineError(f"{what} must start at exactly 0.0 and end at exactly 1.0")
        if not np.all(np.diff(s) > 0.0):
            bad = int(np.argmin(np.diff(s) > 0.0))
            raise SplineError(
                f"{what} must be strictly increasing (s[{bad}] = {s[bad]!r} >= "
                f"s[{bad + 1}] = {s[bad + 1]!r})"
            )
        return s

    def __repr__(self) -> str:
        """The spline family, e.g. ``QuinticSpline(segments=3, knots=[...])``."""
        return (
            f"{type(self).__name__}(segments={self.segments}, "
            f"knot_fractions={self.knot_fractions.tolist()})"
        )

    # ------------------------------------------------------------------- linear maps of W
    def _as_waypoints(self, waypoints) -> np.ndarray:
        w = np.asarray(waypoints, dtype=float)
        if w.ndim not in (1, 2) or w.shape[0] != self.n_waypoints:
            raise SplineError(
                f"{self.kind} spline with {self.segments} segments takes {self.n_waypoints} "
                f"waypoints (rows), got an array of shape {w.shape}"
            )
        return w

    def _apply(self, matrix: np.ndarray, waypoints):
        """``matrix @ waypoints`` for NumPy or CasADi waypoints."""
        if _is_casadi(waypoints):
            if waypoints.shape[0] != self.n_waypoints:
                raise SplineError(
                    f"{self.kind} spline with {self.segments} segments takes "
                    f"{self.n_waypoints} waypoints (rows), got a CasADi matrix of shape "
                    f"{waypoints.shape}"
                )
            return casadi.mtimes(casadi.DM(matrix), waypoints)
        return matrix @ self._as_waypoints(waypoints)

    def coefficients(self, waypoints):
        """Monomial coefficients of every segment in normalised local time.

        For NumPy ``waypoints`` of shape ``(n_waypoints, n_joints)`` returns ``c`` of shape
        ``(segments, degree + 1, n_joints)`` (without the last axis for 1-D waypoints) with
        ``p(tau) = sum_j c[i, j] (tau - s_i)^j`` on segment ``i`` (from 0). The paper's
        coefficients (eq. 15, real time in s) for a duration ``T`` are ``c[i, j] / T**j``.

        For CasADi ``waypoints`` (SX, MX or DM, ``n_waypoints`` rows) returns a list of
        ``segments`` CasADi matrices of the same type, each ``(degree + 1, n_joints)``.
        """
        c = self._apply(self.coefficient_matrix, waypoints)
        m1 = self.degree + 1
        if _is_casadi(waypoints):
            return [c[i * m1 : (i + 1) * m1, :] for i in range(self.segments)]
        return c.reshape((self.segments, m1) + c.shape[1:])

    def extra_points(self, waypoints):
        """The spline's values at the extra knots (cubic: ``t_1`` and ``t_{l-1}``, the control
        points added by the Lin-Chang-Luh scheme, solved from 13b, 13c), shape
        ``(2, n_joints)``; for the quintic there are none (shape ``(0, n_joints)``).
        CasADi waypoints give a CasADi matrix.
        """
        return self._apply(self.extra_point_matrix, waypoints)

    def control_points(self, waypoints):
        """The spline's value at every knot ``t_0 ... t_l``, shape ``(l + 1, n_joints)``.

        Quintic: the waypoints themselves; cubic: the waypoints with the two solved extra points
        inserted at ``t_1`` and ``t_{l-1}``. CasADi waypoints give a CasADi matrix.
        """
        return self._apply(self.control_point_matrix, waypoints)

    # ------------------------------------------------------------------------ evaluation
    def knots(self, duration: float) -> np.ndarray:
        """The knot times ``t_k = duration * s_k`` in s, shape ``(l + 1,)``."""
        return float(duration) * self.knot_fractions

    def segment_index(self, tau) -> np.ndarray:
        """Index (from 0) of the segment that :meth:`basis` uses at each ``tau``: the right-hand
        one at an interior knot, the last one at ``tau = 1``.
        """
        tau = np.asarray(tau, dtype=float)
        i = np.searchsorted(self.knot_fractions, tau, side="right") - 1
        return np.clip(i, 0, self.segments - 1)

    def basis(self, tau, derivative: int = 0) -> np.ndarray:
        """Matrix ``B`` of shape ``(len(tau), n_waypoints)`` with ``p^(k)(tau) = B @ W``.

        ``tau`` (normalised time, ``t / T``) must lie in ``[0, 1]``; ``k = derivative`` may be
        any non-negative int (above the degree the rows are zero). At an interior knot the
        right-hand segment is used (both sides agree up to the continuity order, 4 for the
        quintic and 2 for the cubic), at ``tau = 1`` the last one. The real-time derivative for
        a duration ``T`` is ``B @ W / T**k``.
        """
        k = _check_derivative(derivative)
        tau = np.atleast_1d(np.asarray(tau, dtype=float))
        if tau.ndim != 1:
            raise SplineError(f"tau must be a 1-D array, got shape {tau.shape}")
        outside = ~((tau >= -TAU_ROUNDOFF) & (tau <= 1.0 + TAU_ROUNDOFF))
        if np.any(outside):
            raise SplineError(f"tau must lie in [0, 1] (normalised time), got {tau[outside][0]!r}")
        if k > self.degree:
            return np.zeros((tau.size, self.n_waypoints))
        tau = np.clip(tau, 0.0, 1.0)
        i = self.segment_index(tau)
        h = np.diff(self.knot_fractions)[i]
        v = (tau - self.knot_fractions[i]) / h
        p = _derivative_powers(v, self.degree, k) / (h**k)[:, None]
        return np.einsum("aj,ajw->aw", p, self._scaled[i])

    def evaluate(self, waypoints, duration: float, t, derivative: int = 0) -> np.ndarray:
        """``q^(k)(t)`` (rad or m per s^k) of the spline through ``waypoints`` lasting
        ``duration`` s, at times ``t`` in s; shape ``(len(t), n_joints)`` (``(len(t),)`` for 1-D
        waypoints). Before ``t = 0`` the start is held, after ``t = duration`` the goal (value
        constant, derivatives 0). NumPy only; vectorised.
        """
        k = _check_derivative(derivative)
        w = self._as_waypoints(waypoints)
        duration = float(duration)
        if not (np.isfinite(duration) and duration > 0.0):
            raise SplineError(f"duration must be a positive number of seconds, got {duration!r}")
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise SplineError("t must be a 1-D array of finite times in s")
        out = np.zeros((t.size,) + w.shape[1:])
        inside = (t >= 0.0) & (t <= duration)
        out[inside] = self.basis(t[inside] / duration, k) @ w / duration**k
        if k == 0:
            out[t < 0.0] = w[0]
            out[t > duration] = w[-1]
        return out

    # ------------------------------------------------------- symbolic knot fractions (CasADi)
    def symbolic_linear_system(self, knot_fractions):
        """The defining linear system with CasADi knot fractions, unsolved: ``(A, R, h)``.

        ``A x = R W`` with ``A`` (SX/MX, ``n x n``), ``R`` (numeric DM, ``n x n_waypoints``) and
        ``x`` the scaled coefficients ``d[j, i]`` at row ``i (degree + 1) + j`` followed by the
        extra points (see :func:`_linear_system`); ``c_ji = d_ji / h[i]**j``. Imposing ``A x = R W``
        as equality constraints on decision variables ``x`` is much cheaper for an NLP than the
        explicit solve of :meth:`symbolic_coefficient_matrix` when there are many segments.
        ``knot_fractions`` as in :meth:`symbolic_coefficient_matrix`.
        """
        nseg = self.segments
        if isinstance(knot_fractions, (casadi.SX, casadi.MX)):
            sym = type(knot_fractions)
            s = knot_fractions
            if s.shape[1] != 1 and s.shape[0] == 1:
                s = s.T
            s = [s[k] for k in range(s.shape[0])]
        else:
            s = list(knot_fractions)
            sym = casadi.MX if any(isinstance(x, casadi.MX) for x in s) else casadi.SX
        if len(s) == nseg - 1:  # the interior fractions only
            s = [0.0, *s, 1.0]
        if len(s) != nseg + 1:
            raise SplineError(
                f"{self.kind} spline with {nseg} segments: symbolic knot fractions must be "
                f"{nseg + 1} values (or the {nseg - 1} interior ones), got {len(s)}"
            )
        h = [s[i + 1] - s[i] for i in range(nseg)]
        n, a_entries, r_entries = _linear_system(
            self.degree, nseg, self._extra_knots(), [h[i] / h[i + 1] for i in range(nseg - 1)]
        )
        a = sym.zeros(n, n)
        for i, j, v in a_entries:
            a[i, j] = v  # each (row, column) occurs once in _linear_system
        rhs = np.zeros((n, self.n_waypoints))
        for i, w in r_entries:
            rhs[i, w] = 1.0
        return a, casadi.DM(rhs), h

    def _symbolic_solve(self, knot_fractions):
        """Solve the system with CasADi knot fractions: (scaled coefficients SX/MX, h list)."""
        a, rhs, h = self.symbolic_linear_system(knot_fractions)
        return casadi.solve(a, type(a)(rhs)), h

    def symbolic_coefficient_matrix(self, knot_fractions):
        """:attr:`coefficient_matrix` as a CasADi expression of the knot fractions.

        ``knot_fractions``: ``l + 1`` values ``s_0 = 0 ... s_l = 1`` or only the ``l - 1``
        interior ones, as a CasADi SX (or MX) vector or a sequence of SX / floats. The same
        system as the numeric path is built and solved with :func:`casadi.solve`. Returns an SX
        (MX) matrix of shape ``(l (degree + 1), n_waypoints)``. The fractions must stay strictly
        increasing (the caller's constraints must ensure it).
        """
        x, h = self._symbolic_solve(knot_fractions)
        m1 = self.degree + 1
        rows = [x[i * m1 + j, :] / h[i] ** j for i in range(self.segments) for j in range(m1)]
        return casadi.vertcat(*rows)

    def symbolic_basis(self, u, derivative, knot_fractions):
        """Basis rows at grid points fixed *within each segment*, with CasADi knot fractions.

        ``u``: fractions in ``[0, 1]`` within a segment, either one 1-D array used on every
        segment, or a sequence of ``l`` 1-D arrays, one per segment; the grid point is
        ``tau = s_i + u (s_{i+1} - s_i)`` on segment ``i``. Rows are ordered segment by segment
        (``u = 1`` on segment ``i`` and ``u = 0`` on segment ``i + 1`` are both kept and use their
        own segment). Returns SX (MX) ``B`` of shape ``(n_grid, n_waypoints)`` with
        ``p^(k)(tau) = B @ W`` (real time: divide by ``T**k``). ``derivative`` may also be a
        sequence of orders: then a list of such matrices is returned, sharing one symbolic solve
        (cheaper than one call per order). See :meth:`symbolic_grid` for the numeric ``tau`` of
        each row. ``knot_fractions`` as in :meth:`symbolic_coefficient_matrix`.
        """
        orders = [derivative] if np.ndim(derivative) == 0 else list(derivative)
        orders = [_check_derivative(k) for k in orders]
        per_segment = self._per_segment(u)
        x, h = self._symbolic_solve(knot_fractions)
        sym = type(x)
        m1 = self.degree + 1
        out = []
        for k in orders:
            if k > self.degree:
                out.append(sym.zeros(sum(ui.size for ui in per_segment), self.n_waypoints))
                continue
            blocks = []
            for i, ui in enumerate(per_segment):
                p = casadi.DM(_derivative_powers(ui, self.degree, k))
                blocks.append(casadi.mtimes(p, x[i * m1 : (i + 1) * m1, :]) / h[i] ** k)
            out.append(sym(casadi.vertcat(*blocks)))
        return out[0] if np.ndim(derivative) == 0 else out

    def symbolic_grid(self, u) -> np.ndarray:
        """The numeric ``tau`` of every row of :meth:`symbolic_basis` at this instance's knot
        fractions (so ``basis(symbolic_grid(u), k)`` is its numeric counterpart, up to the side
        chosen at knots).
        """
        s = self.knot_fractions
        return np.concatenate(
            [s[i] + ui * (s[i + 1] - s[i]) for i, ui in enumerate(self._per_segment(u))]
        )

    def _per_segment(self, u) -> list[np.ndarray]:
        if isinstance(u, (list, tuple)) and len(u) > 0 and np.ndim(u[0]) == 1:
            parts = [np.asarray(x, dtype=float) for x in u]
            if len(parts) != self.segments:
                raise SplineError(f"u per segment must be {self.segments} arrays, got {len(parts)}")
        else:
            parts = [np.atleast_1d(np.asarray(u, dtype=float))] * self.segments
        for x in parts:
            if x.ndim != 1 or not np.all((x >= 0.0) & (x <= 1.0)):
                raise SplineError("u must be 1-D arrays of fractions in [0, 1]")
        return parts


class QuinticSpline(Spline):
    """Quintic (``m = 5``) C4 spline through all ``l + 1`` control points, with
    ``q' = q'' = 0`` at both ends (Chettibi & Lemoine 2007, eq. 13, 15); ``l >= 1``.

    Waypoints: ``theta_0 ... theta_l`` at every knot; ``theta_1 ... theta_{l-1}`` are free.
    """

    kind = "quintic"
    degree = 5
    min_segments = 1

    def _extra_knots(self) -> tuple[int, ...]:
        return ()


class CubicSpline(Spline):
    """Cubic (``m = 3``) C2 spline of Lin, Chang & Luh (1983) with ``q' = q'' = 0`` at both
    ends (Chettibi & Lemoine 2007, eq. 13, 15, section IV); ``l >= 3``.

    Two extra control points at ``t_1`` and ``t_{l-1}`` have values solved from the four end
    conditions. Waypoints: ``theta_0`` at ``t_0``, ``l - 3`` free waypoints at ``t_2 ... t_{l-2}``,
    ``theta_l`` at ``t_l``.

    By default the knots are Lin, Chang & Luh's: the waypoints equally spaced, and each extra
    knot in the middle of the first or last interval between them (so the end segments are half
    as long). On the paper's SCARA this is 3 % faster at l = 6 than uniform knots.
    """

    kind = "cubic"
    degree = 3
    min_segments = 3

    @classmethod
    def default_knot_fractions(cls, segments: int) -> np.ndarray:
        """Lin, Chang & Luh's knots: uniform waypoints, extra knots at the end midpoints."""
        if segments <= 3:
            return np.linspace(0.0, 1.0, segments + 1)
        intervals = segments - 2  # between the waypoints t_0, t_2, ..., t_{l-2}, t_l
        knots = [0.0, 0.5, *range(1, intervals), intervals - 0.5, float(intervals)]
        return np.array(knots, dtype=float) / intervals

    def _extra_knots(self) -> tuple[int, ...]:
        return (1, self.segments - 1)


#: How far before an interior knot [normalised time] a grid point reads the left segment's
#: limit: the cubic's jerk (and so dI/dt and the voltage's L·dI/dt) jumps at its knots, and
#: :meth:`Spline.basis` at a knot reads the right segment only.
KNOT_LEFT_LIMIT = 1e-9


def left_of_knots(spline: Spline) -> np.ndarray:
    """Points just before every interior knot, where the left segment's values are read."""
    return spline.knot_fractions[1:-1] - KNOT_LEFT_LIMIT


#: The spline kinds :func:`make_spline` knows.
SPLINE_KINDS: dict[str, type[Spline]] = {"quintic": QuinticSpline, "cubic": CubicSpline}


def make_spline(kind: str, segments: int, knot_fractions=None) -> Spline:
    """The spline family of the given kind (``"quintic"`` or ``"cubic"``), number of segments
    and knot fractions (uniform by default). Raises SplineError (a ValueError) for anything
    invalid.
    """
    cls = SPLINE_KINDS.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise SplineError(
            f"unknown spline kind {kind!r}; allowed kinds: "
            + ", ".join(repr(k) for k in SPLINE_KINDS)
        )
    return cls(segments, knot_fractions)
