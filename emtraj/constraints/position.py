"""Joint position limits, eq. (14a): q_ <= q(t) <= q̄."""

from __future__ import annotations

from typing import Any

import numpy as np

from .base import Constraint, Samples

#: The audit's tolerance on the position ratio (eq. 14a) [-]: rounding only.
POSITION_TOLERANCE = 1e-9


class JointPosition(Constraint):
    """(2q − (q̄ + q_)) / (q̄ − q_) in [−1, 1]: ±1 at the mechanical stops (eq. 14a).

    Continuous joints have no stops and are left out.
    """

    name = "position"
    equation = "14a"
    description = "joint position within its stops, as a fraction of the half range"
    label = "position"
    formula = "|q − q_mid| / half range, q_mid = (q_max + q_min)/2"
    #: A mechanical stop is not a thermal or electrical rating: the audit, which finds the
    #: extrema of the polynomial position in closed form, passes no plan past it beyond
    #: rounding [-].
    tolerance = POSITION_TOLERANCE

    def ratio(self, s: Samples) -> Any:
        """See :meth:`Constraint.ratio`."""
        bounded = self.applies_to(s)
        lower = np.where(bounded, s.lower, -1.0)
        upper = np.where(bounded, s.upper, 1.0)
        centre = s.per_joint((upper + lower) / 2)
        half_range = s.per_joint((upper - lower) / 2)
        return (s.q - centre) / half_range

    def applies_to(self, s: Samples) -> np.ndarray:
        """Joints with finite stops (continuous joints have none)."""
        return np.isfinite(s.lower) & np.isfinite(s.upper)
