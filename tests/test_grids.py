"""Time grids and quadrature (emtraj.splines.grids), against closed forms and SciPy.

* The optimiser's Simpson weights integrate any cubic between knots exactly (closed-form
  integral of a random piecewise cubic), and are not exact for a quartic (so the test can fail).
* The audit grid holds the exact extrema of q and q̇ of a spline: its maximum equals SciPy's
  bounded search for it, where a uniform grid of the same density falls short.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from emtraj.splines.grids import (
    audit_grid,
    default_intervals,
    spline_grid,
    time_grid,
    trapezoid_weights,
)
from emtraj.splines.polynomial import make_spline

#: Simpson's rule is exact for cubics: what is left is rounding of sums of ~50 terms of order 1.
TOL_EXACT = 1e-13
#: SciPy's bounded Brent search converges to xatol = 1e-12 in τ; at an extremum the value error
#: is quadratic in that, so far below 1e-12 in q [rad] and q̇ (normalised).
TOL_EXTREMUM = 1e-12

KNOTS = np.array([0.0, 0.15, 0.5, 0.6, 1.0])


def piecewise(knots: np.ndarray, coefficients: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Σ_k c_k (τ − s_i)^k on segment i."""
    i = np.clip(np.searchsorted(knots, tau, side="right") - 1, 0, len(knots) - 2)
    x = tau - knots[i]
    return sum(coefficients[i, k] * x**k for k in range(coefficients.shape[1]))


def exact_integral(knots: np.ndarray, coefficients: np.ndarray) -> float:
    h = np.diff(knots)
    return float(sum(coefficients[:, k] @ h ** (k + 1) / (k + 1)
                     for k in range(coefficients.shape[1])))


@pytest.mark.parametrize("intervals", [2, 4, 8])
def test_simpson_weights_are_exact_for_cubics_between_knots(intervals):
    rng = np.random.default_rng(intervals)
    coefficients = rng.normal(size=(len(KNOTS) - 1, 4))
    for i, h in enumerate(np.diff(KNOTS)[:-1]):  # continuous at the knots, as a spline is
        coefficients[i + 1, 0] = coefficients[i] @ h ** np.arange(4)
    tau, weights = time_grid(KNOTS, intervals)
    assert len(tau) == (len(KNOTS) - 1) * intervals + 1
    assert np.all(np.isin(KNOTS, tau))
    assert weights.sum() == pytest.approx(1.0, abs=TOL_EXACT)
    got = weights @ piecewise(KNOTS, coefficients, tau)
    assert abs(got - exact_integral(KNOTS, coefficients)) < TOL_EXACT


def test_simpson_weights_are_not_exact_for_a_quartic():
    quartic = np.zeros((len(KNOTS) - 1, 5))
    quartic[:, 4] = 1.0
    quartic[1:, 0] = np.cumsum(np.diff(KNOTS) ** 4)[:-1]  # continuous at the knots
    tau, weights = time_grid(KNOTS, 2)
    error = abs(weights @ piecewise(KNOTS, quartic, tau) - exact_integral(KNOTS, quartic))
    assert error > 1e-6, error


def test_bad_interval_counts_and_the_default():
    with pytest.raises(ValueError, match="even number"):
        time_grid(KNOTS, 3)
    assert default_intervals(4) == 16 and default_intervals(7) % 2 == 0


def test_spline_grid_adds_both_sides_of_knots_and_extra_points_without_weight():
    spline = make_spline("cubic", 4)
    tau, weights = spline_grid(spline, 4, extra_points=(0.33,))
    plain, plain_weights = time_grid(spline.knot_fractions, 4)
    added = np.setdiff1d(tau, plain)
    assert 0.33 in added and len(added) == 1 + len(spline.knot_fractions) - 2
    assert np.all(weights[np.isin(tau, added)] == 0.0)
    assert weights.sum() == pytest.approx(plain_weights.sum(), abs=TOL_EXACT)


def test_trapezoid_weights_integrate_a_line_exactly():
    tau = np.array([0.0, 0.1, 0.35, 0.9, 1.0])
    assert trapezoid_weights(tau) @ (3 * tau + 1) == pytest.approx(2.5, abs=TOL_EXACT)


@pytest.mark.parametrize("kind, segments", [("quintic", 2), ("quintic", 4), ("cubic", 4)])
def test_audit_grid_holds_the_exact_extrema_of_position_and_velocity(kind, segments):
    spline = make_spline(kind, segments)
    rng = np.random.default_rng(segments)
    waypoints = rng.normal(size=(spline.n_waypoints, 1))
    waypoints[0], waypoints[-1] = 0.0, 1.0
    tau = audit_grid(spline, waypoints, optimiser_points=9)

    def value(derivative: int, s: float) -> float:
        return float(spline.evaluate(waypoints, 1.0, np.array([s]), derivative)[0, 0])

    uniform = np.linspace(0.0, 1.0, len(tau))
    for derivative in (0, 1):
        on_grid = spline.evaluate(waypoints, 1.0, tau, derivative)[:, 0]
        # SciPy's bounded search for the largest |value| inside each segment, from scratch
        best = 0.0
        for a, b in zip(spline.knot_fractions[:-1], spline.knot_fractions[1:], strict=True):
            for sign in (1.0, -1.0):
                found = minimize_scalar(lambda s, sign=sign, d=derivative: -sign * value(d, s),
                                        bounds=(a, b), method="bounded",
                                        options={"xatol": 1e-12})
                best = max(best, sign * value(derivative, found.x), abs(value(derivative, a)),
                           abs(value(derivative, b)))
        assert abs(np.max(np.abs(on_grid)) - best) < TOL_EXTREMUM, (derivative, best)
        coarse = spline.evaluate(waypoints, 1.0, uniform, derivative)[:, 0]
        assert np.max(np.abs(coarse)) <= best + TOL_EXTREMUM
