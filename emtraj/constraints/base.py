"""What every technological constraint of eq. (14) shares: the sampled trajectory it reads, and
the ratio-to-limit form it returns.

A constraint is a small object with one method, :meth:`Constraint.ratio`, that maps the
trajectory sampled on a time grid (:class:`Samples`) to the ratio of a quantity to its limit,
one column per joint. The same method serves the optimiser (CasADi expressions, bounded to
``[lower, upper]``) and the dense audit after the solve (NumPy numbers): the two cannot disagree
about what a constraint means. A constraint also names itself for reports and figures
(:attr:`Constraint.name`, :attr:`~Constraint.label`, :attr:`~Constraint.formula`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..model.signals import Signals

#: A ratio to a limit up to 1 + this counts as within the limit (the optimiser's tolerance on
#: its own grid is 1e-8; the rest is what the grid cannot see between its points). A
#: constraint may set its own (:attr:`Constraint.tolerance`).
FEASIBILITY_TOLERANCE = 1e-3


@dataclass(frozen=True)
class Samples:
    """The signals of a trajectory on a time grid, with what the ratios to limits read.

    The signals (:class:`~emtraj.model.signals.Signals`) are matrices ``(n_points, n_joints)``:
    NumPy numbers for the audit, CasADi expressions inside the NLP. ``weights`` (n_points,)
    integrate over normalised time: ∫₀ᵀ f dt ≈ duration · (weights @ f).
    """

    signals: Signals
    """q [rad or m], q̇, q̈, q⃛, Γ [N·m], I [A], dI/dt [A/s] and U [V] on the grid."""
    duration: Any
    """T_f [s], the transfer time."""
    weights: Any
    """Quadrature weights over normalised time [0, 1], shape (n_points,)."""
    lower: np.ndarray
    """Joint lower limits [rad or m], shape (n_joints,)."""
    upper: np.ndarray
    """Joint upper limits [rad or m], shape (n_joints,)."""
    motors: Any
    """:class:`~emtraj.model.motors.MotorParameters` (NumPy arrays or CasADi column vectors)."""

    @property
    def q(self) -> Any:
        """Joint positions [rad or m], (n_points, n_joints)."""
        return self.signals.q

    @property
    def qd(self) -> Any:
        """Joint velocities [rad/s or m/s], (n_points, n_joints)."""
        return self.signals.qd

    @property
    def qdd(self) -> Any:
        """Joint accelerations [rad/s² or m/s²], (n_points, n_joints)."""
        return self.signals.qdd

    @property
    def qddd(self) -> Any:
        """Joint jerks [rad/s³ or m/s³], (n_points, n_joints)."""
        return self.signals.qddd

    @property
    def torque(self) -> Any:
        """Joint torques Γ [N·m or N] of eq. (5), (n_points, n_joints)."""
        return self.signals.torque

    @property
    def current(self) -> Any:
        """Motor currents I [A] (eq. 7b), (n_points, n_joints)."""
        return self.signals.current

    @property
    def current_rate(self) -> Any:
        """dI/dt [A/s], (n_points, n_joints)."""
        return self.signals.current_rate

    @property
    def voltage(self) -> Any:
        """Motor voltages U [V] (eq. 7a), (n_points, n_joints)."""
        return self.signals.voltage

    @property
    def envelope(self) -> bool:
        """True when the current and voltage are intervals (the exact friction model)."""
        return bool(self.signals.envelope)

    def worst(self, low: Any, high: Any) -> Any:
        """Elementwise the bound of larger magnitude, ``high`` on a tie (CasADi or NumPy)."""
        if self.symbolic:
            return ca.if_else(ca.fabs(high) >= ca.fabs(low), high, low)
        return np.where(np.abs(high) >= np.abs(low), high, low)

    @property
    def n_joints(self) -> int:
        """The number of joints (columns of every signal)."""
        return len(self.lower)

    @property
    def symbolic(self) -> bool:
        """True when the signals are CasADi expressions (inside an NLP)."""
        return isinstance(self.current, (ca.SX, ca.MX))

    def per_joint(self, values: Any) -> Any:
        """A per-joint value (n_joints,), shaped to scale a signal (n_points, n_joints)."""
        if self.symbolic:
            return ca.repmat(ca.reshape(values, 1, -1), self.current.shape[0], 1)
        return np.asarray(values, dtype=float).reshape(1, -1)

    def per_joint_row(self, values: Any) -> Any:
        """A per-joint value as a row (1, n_joints), to scale a quantity over the whole move."""
        if self.symbolic:
            return ca.reshape(values, 1, -1)
        return np.asarray(values, dtype=float).reshape(1, -1)

    def mean(self, signal: Any) -> Any:
        """(1/T) ∫₀ᵀ signal dt per joint, shape (1, n_joints)."""
        weights = np.asarray(self.weights, dtype=float).reshape(1, -1)
        return ca.mtimes(ca.DM(weights), signal) if self.symbolic else weights @ signal

    def sqrt(self, x: Any) -> Any:
        """The square root, of CasADi expressions or NumPy numbers."""
        return ca.sqrt(x) if self.symbolic else np.sqrt(x)


class Constraint(ABC):
    """One family of technological constraints of eq. (14), for every joint.

    A subclass sets the class attributes below and implements :meth:`ratio`; everything else
    (the NLP rows, the audit, the figures) reads them.
    """

    #: Short name used in reports, audit checks and on the command line.
    name: str = ""
    #: The paper's equation number.
    equation: str = ""
    #: What the ratio compares, with its unit.
    description: str = ""
    #: The short label of figures (default: the name with spaces).
    label: str = ""
    #: The ratio as a formula, for figures.
    formula: str = ""
    #: True when the ratio is one value per joint over the whole move, not one per time sample.
    over_the_move: bool = False
    #: The NLP keeps lower <= ratio <= upper.
    lower: float = -1.0
    upper: float = 1.0
    #: The audit passes a ratio up to 1 + this [-].
    tolerance: float = FEASIBILITY_TOLERANCE
    #: True when the limit (over the whole move) can be stated as a mean of one value per grid
    #: point (:meth:`mean_rows`, a quadrature sum), whose derivatives come point by point
    #: (:mod:`emtraj.transcription.pointwise`).
    quadrature_row: bool = False
    #: :meth:`mean_rows` states the ratio to this power; a tightening of the ratio by a factor
    #: scales those rows' bounds by the factor to it.
    row_power: int = 1

    @property
    def title(self) -> str:
        """The label with the equation, e.g. ``"current (14c)"``."""
        short = self.label or self.name.replace("_", " ")
        return f"{short} ({self.equation})" if self.equation else short

    @abstractmethod
    def ratio(self, s: Samples) -> Any:
        """Quantity / limit per joint: (n_points, n_joints), or (1, n_joints) over the move.

        The audit and the figures read its magnitude; for a quantity that is an interval (the
        current under the exact friction model) the bound of larger magnitude.
        """

    def rows(self, s: Samples) -> list[tuple[Any, float, float]]:
        """The NLP rows: (ratio, lower, upper) triples, each ratio shaped like :meth:`ratio`.

        Default: the ratio within [:attr:`lower`, :attr:`upper`]. A quantity that is an interval
        [lo, hi] keeps hi <= upper and lo >= lower as two one-sided rows instead.
        """
        return [(self.ratio(s), self.lower, self.upper)]

    def mean_rows(self, s: Samples) -> list[tuple[Any, float, float]]:
        """The NLP rows as means of one value per grid point (:attr:`quadrature_row`), the
        ratio to :attr:`row_power`: for a transcription whose derivatives come point by point.
        """
        raise NotImplementedError(f"{self.name}: no mean form (quadrature_row is False)")

    def applies_to(self, s: Samples) -> np.ndarray:
        """Which joints the constraint binds, shape (n_joints,) of bool (default: every joint)."""
        return np.ones(s.n_joints, dtype=bool)
