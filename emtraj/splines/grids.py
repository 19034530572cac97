"""Time grids and their quadrature weights, in normalised time τ = t / T_f ∈ [0, 1].

* :func:`time_grid`: the optimiser's grid, equal intervals on every spline segment with
  composite Simpson weights (exact for cubics between knots);
* :func:`spline_grid`: that grid with both sides of every knot and any extra points added;
* :func:`audit_grid`: the dense audit's grid, :data:`AUDIT_DENSITY` times finer, plus the exact
  extrema of the polynomial position and velocity of every segment;
* :func:`trapezoid_weights`: the trapezoidal rule on any sorted points.

Every set of weights integrates over normalised time: ∫₀ᵀ f dt ≈ T · Σ_k w_k f(τ_k).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import TaskError
from .polynomial import KNOT_LEFT_LIMIT, Spline, left_of_knots

#: The audit grid is at least this many times finer than the optimiser's.
AUDIT_DENSITY = 20

#: Uniform points inside every spline segment of the audit grid besides those (a short segment
#: near a switch holds a whole current-rate ramp: it is sampled on its own scale).
AUDIT_SEGMENT_POINTS = 8

#: A root of q̇ or q̈ counts as real when its imaginary part is below this [-].
REAL_ROOT_TOLERANCE = 1e-9


def time_grid(
    knot_fractions: np.ndarray, intervals_per_segment: int
) -> tuple[np.ndarray, np.ndarray]:
    """Grid points τ in normalised time [0, 1] and their quadrature weights.

    Each segment is cut into ``intervals_per_segment`` equal intervals (an even number); the
    weights are composite Simpson's rule on each segment, exact for cubics between knots and
    summing to 1. Equal spacing leaves no wide gap where a peak of current or voltage could hide
    from the optimiser.

    Raises:
        TaskError: ``intervals_per_segment`` is not an even number >= 2.
    """
    m = int(intervals_per_segment)
    if m < 2 or m % 2:
        raise TaskError(f"intervals_per_segment must be an even number >= 2, got {m}")
    simpson = np.ones(m + 1)
    simpson[1:-1:2], simpson[2:-1:2] = 4.0, 2.0
    simpson /= 3.0 * m
    taus, weights = [0.0], [0.0]
    for a, b in zip(knot_fractions[:-1], knot_fractions[1:], strict=True):
        h = b - a
        taus.extend(a + h * np.arange(1, m + 1) / m)
        weights[-1] += h * simpson[0]
        weights.extend(h * simpson[1:])
    return np.array(taus), np.array(weights)


def default_intervals(segments: int, points: int = 64) -> int:
    """An even number of intervals per segment giving about ``points`` grid points in all."""
    per_segment = int(np.ceil(points / segments))
    return max(4, per_segment + per_segment % 2)


def spline_grid(
    spline: Spline, intervals_per_segment: int, extra_points: Sequence[float] = ()
) -> tuple[np.ndarray, np.ndarray]:
    """The optimiser's grid τ and weights: :func:`time_grid`, plus both sides of every knot (the
    cubic's jerk, so its voltage, jumps there) and ``extra_points``, which carry no weight.
    """
    tau, weights = time_grid(spline.knot_fractions, intervals_per_segment)
    extra = np.concatenate([np.asarray(extra_points, float), left_of_knots(spline)])
    extra = np.setdiff1d(extra, tau)
    order = np.argsort(np.concatenate([tau, extra]), kind="stable")
    weights = np.concatenate([weights, np.zeros(len(extra))])
    return np.concatenate([tau, extra])[order], weights[order]


def audit_grid(spline: Spline, waypoints: np.ndarray, optimiser_points: int, *,
               legacy: bool = False) -> np.ndarray:
    """Normalised times τ in [0, 1] of the dense audit.

    Uniform, :data:`AUDIT_DENSITY` times as many intervals as the optimiser's grid, plus
    :data:`AUDIT_SEGMENT_POINTS` uniform points inside every segment, every knot and a point
    just before and just after it (where the jerk, so the current rate and the voltage, may
    jump, whichever segment a knot itself is evaluated on) and every root of p' and p'' inside
    each segment (the exact extrema of q and q̇ of a polynomial spline). ``legacy``: the grid
    of solution files of format 3 and older (no points inside the segments, none just after a
    knot).
    """
    n_uniform = AUDIT_DENSITY * max(optimiser_points - 1, 1) + 1
    knots = spline.knot_fractions
    taus = [np.linspace(0.0, 1.0, n_uniform), knots, left_of_knots(spline)]
    if not legacy:
        inside = np.linspace(0.0, 1.0, AUDIT_SEGMENT_POINTS + 2)[1:-1]
        taus += [knots[1:-1] + KNOT_LEFT_LIMIT,
                 (knots[:-1, None] + np.diff(knots)[:, None] * inside[None, :]).ravel()]
    coefficients = np.asarray(spline.coefficients(waypoints))  # (segments, degree + 1, n_joints)
    for i, (a, b) in enumerate(zip(knots[:-1], knots[1:], strict=True)):
        for j in range(coefficients.shape[2]):
            poly = np.polynomial.Polynomial(coefficients[i, :, j])
            for derivative in (1, 2):
                roots = poly.deriv(derivative).roots()
                real = roots[np.abs(roots.imag) < REAL_ROOT_TOLERANCE].real
                inside = real[(real >= 0.0) & (real <= b - a)]
                taus.append(a + inside)
    return np.unique(np.clip(np.concatenate(taus), 0.0, 1.0))


def trapezoid_weights(tau: np.ndarray) -> np.ndarray:
    """Weights of the trapezoidal rule on sorted points of [0, 1] (they sum to τ_last − τ_0)."""
    h = np.diff(tau)
    w = np.zeros_like(tau, dtype=float)
    w[:-1] += h / 2
    w[1:] += h / 2
    return w
