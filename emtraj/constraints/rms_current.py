"""Thermal limit, eqs. (9c) and (14f): the RMS current over the move <= Ī_c."""

from __future__ import annotations

import math
from typing import Any

from .base import Constraint, Samples


class RMSCurrent(Constraint):
    """sqrt((1/T) ∫₀ᵀ I² dt) / Ī_c <= 1 (eq. 14f), one value per joint for the whole move.

    The integral uses the grid's quadrature weights; the dense audit re-integrates it on a much
    finer grid.
    """

    name = "rms_current"
    equation = "14f"
    description = "RMS current over the move [A] over the continuous current Ī_c"
    label = "RMS current"
    formula = "I_rms / Ī_c"
    over_the_move = True
    lower = 0.0
    row_power = 2
    quadrature_row = True

    def ratio(self, s: Samples) -> Any:
        """See :meth:`Constraint.ratio`."""
        return s.sqrt(s.mean(s.current * s.current)) / s.per_joint_row(
            s.motors.continuous_current
        )

    def mean_rows(self, s: Samples) -> list[tuple[Any, float, float]]:
        """The ratio squared, mean(I²) / Ī_c² <= 1, a mean of one value per grid point
        (:attr:`quadrature_row`): no square root over the sum, whose Hessian would couple every
        control point of the move (a dense rank-one term per joint). No lower bound: a mean of
        squares is never negative, and a bound at 0 on a row near 0 (a generous Ī_c) would put
        IPOPT's barrier on it.
        """
        continuous = s.per_joint_row(s.motors.continuous_current)
        return [(s.mean(s.current * s.current) / (continuous * continuous), -math.inf, 1.0)]
