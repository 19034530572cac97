"""Peak current limit, eqs. (9b), (10a) and (14c): |I(t)| <= Ī = min(Ī_p, Ī_A)."""

from __future__ import annotations

import math
from typing import Any

from .base import Constraint, Samples


class PeakCurrent(Constraint):
    """I / Ī in [−1, 1] (eq. 14c), for every current the friction allows.

    Under the exact friction model the current is an interval [I_lo, I_hi] (both friction
    extremes at rest, :mod:`emtraj.model.friction`): the NLP keeps I_hi / Ī <= 1 and I_lo / Ī >= −1,
    the audit reports max(|I_lo|, |I_hi|) / Ī.
    """

    name = "current"
    equation = "14c"
    description = "motor current I [A] over Ī = min(Ī_p, Ī_A)"
    label = "current"
    formula = "|I| / Ī"

    def ratio(self, s: Samples) -> Any:
        """See :meth:`Constraint.ratio`."""
        return s.worst(s.signals.current_lo, s.signals.current_hi) / s.per_joint(
            s.motors.current_limit)

    def rows(self, s: Samples) -> list[tuple[Any, float, float]]:
        """See :meth:`Constraint.rows`."""
        if not s.envelope:
            return super().rows(s)
        limit = s.per_joint(s.motors.current_limit)
        return [(s.signals.current_hi / limit, -math.inf, self.upper),
                (s.signals.current_lo / limit, self.lower, math.inf)]
