"""A deadline for IPOPT runs: an iteration callback that stops the run at a given instant.

IPOPT's own ``max_wall_time`` is fixed when the solver is built, and is not always kept: on the
UR5 a refined B-spline level capped at 57 s ran for 107 s. IPOPT calls its intermediate
callback at every iteration (of the restoration phase too); this one asks it to stop
(status ``User_Requested_Stop``) once :func:`time.perf_counter` passes :attr:`Deadline.at`,
which each run sets, so one built solver serves runs with different deadlines.
"""

from __future__ import annotations

import math
import time
from typing import Any

import casadi as ca


class Deadline(ca.Callback):  # type: ignore[misc]  # casadi has no type hints
    """``nlpsol``'s ``iteration_callback`` for an NLP of ``n_x`` variables and ``n_g`` rows."""

    def __init__(self, n_x: int, n_g: int):
        """A deadline that never comes, until a run sets :attr:`at`."""
        ca.Callback.__init__(self)
        self.n_x, self.n_g = int(n_x), int(n_g)
        self.at = math.inf
        """The instant (:func:`time.perf_counter`, s) after which a run stops (inf: never)."""
        self.construct("emtraj_deadline", {})

    def get_n_in(self) -> int:
        """What IPOPT passes: nlpsol's outputs at the current iterate."""
        return int(ca.nlpsol_n_out())

    def get_n_out(self) -> int:
        """One flag."""
        return 1

    def get_name_in(self, i: int) -> str:
        """The names of nlpsol's outputs."""
        return str(ca.nlpsol_out(i))

    def get_name_out(self, i: int) -> str:
        """The flag's name."""
        return "stop"

    def get_sparsity_in(self, i: int) -> Any:
        """Dense x, g and their multipliers; f a scalar; nothing for the rest."""
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.n_x)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.n_g)
        return ca.Sparsity(0, 0)

    def eval(self, arg: Any) -> list[int]:
        """1 (stop) once the deadline has passed, else 0."""
        return [1 if time.perf_counter() > self.at else 0]
