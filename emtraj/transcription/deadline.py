"""Iteration callbacks that stop IPOPT runs: at a deadline, or once the value sought settles.

IPOPT's own ``max_wall_time`` is fixed when the solver is built, and is not always kept (a
refined level overran its cap almost twofold: ``docs/adaptive.md``). IPOPT calls its
intermediate callback at every iteration (of the restoration phase too); :class:`Deadline` asks
it to stop (status ``User_Requested_Stop``) once :func:`time.perf_counter` passes
:attr:`Deadline.at`, which each run sets, so one built solver serves runs with different
deadlines.

:class:`Settled` also stops a run whose compared value (T or J) has stopped moving at a feasible
iterate. A minimum-time problem is degenerate where a joint does not set T (its motion is free
but for the tiny regularisation of the fine-mesh reference): IPOPT finds T long before its
tolerance on the regularisation's gradient is met, and spends most of its iterations moving the
idle joints (the iteration counts are in ``docs/reference.md``).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import casadi as ca
import numpy as np

from ..support import clock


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
        return [1 if clock.now() > self.at else 0]  # strictly after: not clock.passed's >=


#: The status of a run that :class:`Settled` ended (emtraj's own, not one of IPOPT's).
VALUE_SETTLED = "Value_Settled"

#: IPOPT / sqpmethod return statuses taken as converged.
CONVERGED = frozenset({"Solve_Succeeded", "Solved_To_Acceptable_Level", "SOLVER_RET_SUCCESS"})

#: How far [-] above its start a re-solve after an audit tightening may settle: a repair's value
#: must rise a little, but one that rests far above its start has not found the tightened
#: optimum (the repairs measured in ``docs/adaptive.md`` rose T by about 1 % at most).
REPAIR_RISE = 0.02


class Settled(Deadline):
    """A :class:`Deadline` that also stops a run once the value watched has settled.

    The value is T (x[0]) or the objective f. It has settled at an iterate where, over the last
    :attr:`window` iterations, it stayed within :attr:`rtol` (relative) of that iterate's, and
    every row of g and every variable is within :attr:`feasibility` of its bounds (the bounds of
    the run, set by :meth:`arm`), and the value is at most :attr:`rise` (relative) above the
    first iterate's (by default anywhere). :attr:`stopped` says whether the last run ended so.
    """

    def __init__(self, n_x: int, n_g: int, *, window: int = 10, rtol: float = 1e-9,
                 feasibility: float = 1e-6):
        """Settling within ``rtol`` over ``window`` iterations, at iterates feasible to
        ``feasibility`` (in the rows' and variables' units); no run is watched until
        :meth:`arm`.
        """
        super().__init__(n_x, n_g)
        self.window, self.rtol = int(window), float(rtol)
        self._rtol = self.rtol  # the construction's, for runs armed without their own
        self.feasibility = float(feasibility)
        self.watch = "x0"
        self.stopped = False
        self._values: deque[float] = deque(maxlen=self.window)
        self._bounds: tuple[np.ndarray, ...] | None = None
        self.rise = math.inf
        self._start = math.nan  # the value at the run's first iterate

    def arm(self, watch: str | None, lbx: Any = None, ubx: Any = None, lbg: Any = None,
            ubg: Any = None, rtol: float | None = None, rise: float = math.inf) -> None:
        """Watch the next run's ``watch`` (``"x0"``: T, or ``"f"``: the objective; None: only
        the deadline) with these bounds, settling within ``rtol`` (None: the one given at
        construction), and only at a value at most ``1 + rise`` times that of the run's first
        iterate [-]. ``rise=0``: a run started from a good point (a coarser level's optimum)
        that rests above it has not improved on it yet (a run from a poor point can rest for 10
        iterations far from its optimum; the adaptive levels start from the last level's
        optimum). A small positive ``rise``: a re-solve after a tightening, whose value must
        rise a little, but which has not found the tightened optimum while it rests far above
        its start. ``docs/adaptive.md`` (M3) has both cases measured.
        """
        if watch not in ("x0", "f", None):
            raise ValueError(f"watch must be 'x0', 'f' or None, got {watch!r}")
        self.rtol = self._rtol if rtol is None else float(rtol)
        if not rise >= 0.0:
            raise ValueError(f"rise must be >= 0, got {rise!r}")
        self.rise = float(rise)
        self._start = math.nan
        self._values.clear()
        self.stopped = False
        self.watch = watch or "x0"
        self._bounds = (None if watch is None else
                        tuple(np.asarray(b, dtype=float).ravel() for b in (lbx, ubx, lbg, ubg)))

    def eval(self, arg: Any) -> list[int]:
        """1 (stop) at the deadline or once the value has settled (see the class)."""
        if super().eval(arg)[0]:
            return [1]
        if self._bounds is None:
            return [0]
        names = [str(ca.nlpsol_out(i)) for i in range(len(arg))]
        values = dict(zip(names, arg, strict=True))
        x = np.asarray(values["x"]).ravel()
        value = float(x[0]) if self.watch == "x0" else float(values["f"])
        if math.isnan(self._start):
            self._start = value
        self._values.append(value)
        if len(self._values) < self.window or (
            self.rise < math.inf and not value <= self._start + self.rise * abs(self._start)
        ):
            return [0]
        if max(abs(v - value) for v in self._values) > self.rtol * max(abs(value), 1e-12):
            return [0]
        g = np.asarray(values["g"]).ravel()
        if not (np.all(np.isfinite(g)) and np.all(np.isfinite(x))):
            return [0]
        lbx, ubx, lbg, ubg = self._bounds
        excess = max(float(np.max(lbx - x, initial=0.0)), float(np.max(x - ubx, initial=0.0)),
                     float(np.max(lbg - g, initial=0.0)), float(np.max(g - ubg, initial=0.0)))
        if excess > self.feasibility:
            return [0]
        self.stopped = True
        return [1]
