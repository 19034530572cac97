"""Current-rate limit of the amplifier's current loop, eqs. (10c) and (14e): |dI/dt| <= dĪ_A."""

from __future__ import annotations

from .base import Constraint, Samples


class CurrentRate(Constraint):
    """(dI/dt) / dĪ_A in [−1, 1] (eq. 14e)."""

    name = "current_rate"
    equation = "14e"
    description = "current rate dI/dt [A/s] over the amplifier's dĪ_A"

    def ratio(self, s: Samples):
        return s.current_rate / s.per_joint(s.motors.current_rate_limit)
