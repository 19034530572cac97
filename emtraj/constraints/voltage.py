"""Voltage limit, eqs. (10b) and (14d): |U(t)| <= Ū = min(U_nom, Ū_A)."""

from __future__ import annotations

import math
from typing import Any

from .base import Constraint, Samples


class Voltage(Constraint):
    """U / Ū in [−1, 1] (eq. 14d), U = L·dI/dt + R·I + K·N·q̇ (eq. 7a), for every current the
    friction allows.

    Under the exact friction model U is an interval with the current's (R·I_lo, R·I_hi): the NLP
    keeps U_hi / Ū <= 1 and U_lo / Ū >= −1; dI/dt is the smooth part (friction flips at
    velocity reversals are excluded, :mod:`emtraj.model.friction`).
    """

    name = "voltage"
    equation = "14d"
    description = "motor voltage U [V] over Ū = min(U_nom, Ū_A)"
    label = "voltage"
    formula = "|U| / Ū"

    def ratio(self, s: Samples) -> Any:
        """See :meth:`Constraint.ratio`."""
        return s.worst(s.signals.voltage_lo, s.signals.voltage_hi) / s.per_joint(
            s.motors.voltage_limit)

    def rows(self, s: Samples) -> list[tuple[Any, float, float]]:
        """See :meth:`Constraint.rows`."""
        if not s.envelope:
            return super().rows(s)
        limit = s.per_joint(s.motors.voltage_limit)
        return [(s.signals.voltage_hi / limit, -math.inf, self.upper),
                (s.signals.voltage_lo / limit, self.lower, math.inf)]
