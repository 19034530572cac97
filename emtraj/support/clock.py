"""The one clock of emtraj's wall-time caps: deadlines and budgets, on :func:`time.perf_counter`.

A *deadline* is an instant of :func:`time.perf_counter` [s] (None: never); a :class:`Budget` is a
number of seconds from the instant it started, whose deadline, remaining time and expiry every
strategy reads the same way. They are safety caps: what a plan is made of is decided by work
limits and tolerances, and a cap only cuts that work short.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

__all__ = ["Budget", "now", "passed"]


def now() -> float:
    """The current instant [s] of the clock every deadline is on."""
    return time.perf_counter()


def passed(deadline: float | None) -> bool:
    """Whether the instant ``deadline`` [s] has come (never for None)."""
    return deadline is not None and now() >= deadline


@dataclass(frozen=True)
class Budget:
    """``seconds`` of wall time from the instant ``started`` [s] (None: no budget)."""

    seconds: float | None
    """The budget's length [s], or None for no budget."""
    started: float
    """The instant [s] it started (:func:`now`)."""

    @classmethod
    def start(cls, seconds: float | None) -> Budget:
        """A budget of ``seconds`` [s] starting now."""
        return cls(seconds, now())

    def share(self, fraction: float) -> Budget:
        """The first ``fraction`` of this budget (the same start; no budget stays none)."""
        return self if self.seconds is None else Budget(self.seconds * fraction, self.started)

    @property
    def deadline(self) -> float | None:
        """The instant [s] the budget ends (None: never)."""
        return None if self.seconds is None else self.started + self.seconds

    def left(self) -> float:
        """The seconds left [s] (negative once spent; inf without a budget)."""
        return math.inf if self.seconds is None else self.seconds - (now() - self.started)

    def spent(self) -> bool:
        """Whether the budget is used up."""
        return self.seconds is not None and now() - self.started >= self.seconds
