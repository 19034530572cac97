"""Joint trajectories as splines (eq. 15) and their time grids.

The paper's algebraic splines (:mod:`.polynomial`), the clamped B-splines the adaptive planner
refines (:mod:`.bspline`), and the time grids and quadrature weights in τ = t/T_f
(:mod:`.grids`).
"""

from .polynomial import SPLINE_KINDS, CubicSpline, QuinticSpline, Spline, make_spline

__all__ = ["SPLINE_KINDS", "CubicSpline", "QuinticSpline", "Spline", "make_spline"]
