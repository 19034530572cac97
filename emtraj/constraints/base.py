"""What every technological constraint of eq. (14) shares: the sampled trajectory it reads, and
the ratio-to-limit form it returns.

A constraint is a small object with one method, :meth:`Constraint.ratio`, that maps the
trajectory sampled on a time grid (:class:`Samples`) to the ratio of a quantity to its limit,
one row per joint. The same method serves the optimiser (CasADi expressions, bounded to
``[lower, upper]``) and the dense audit after the solve (NumPy numbers): the two cannot disagree
about what a constraint means.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Samples:
    """A joint trajectory and its electro-mechanical signals on a time grid.

    Every signal is a matrix ``(n_joints, n_points)``; with NumPy numbers for the audit, with
    CasADi expressions inside the NLP. ``weights`` (n_points,) integrate over normalised time:
    ∫₀ᵀ f dt ≈ duration · (f @ weights).
    """

    duration: Any
    """T_f [s], the transfer time."""
    q: Any
    """Joint positions [rad or m]."""
    qd: Any
    """Joint velocities [rad/s or m/s]."""
    qdd: Any
    """Joint accelerations [rad/s² or m/s²]."""
    qddd: Any
    """Joint jerks [rad/s³ or m/s³]."""
    torque: Any
    """Joint torques Γ [N·m or N] of eq. (5)."""
    current: Any
    """Motor currents I [A] (eq. 7b)."""
    current_rate: Any
    """dI/dt [A/s]."""
    voltage: Any
    """Motor voltages U [V] (eq. 7a)."""
    weights: Any
    """Quadrature weights over normalised time [0, 1], shape (n_points,)."""
    lower: np.ndarray
    """Joint lower limits [rad or m], shape (n_joints,)."""
    upper: np.ndarray
    """Joint upper limits [rad or m], shape (n_joints,)."""
    motors: Any
    """:class:`~emtraj.motors.MotorParameters` (NumPy arrays or CasADi column vectors)."""

    @property
    def symbolic(self) -> bool:
        return isinstance(self.current, (ca.SX, ca.MX))

    def per_joint(self, values) -> Any:
        """A per-joint column (n_joints,), shaped to scale a signal (n_joints, n_points)."""
        if self.symbolic:
            return ca.repmat(ca.reshape(values, -1, 1), 1, self.current.shape[1])
        return np.asarray(values, dtype=float).reshape(-1, 1)

    def per_joint_column(self, values) -> Any:
        """A per-joint column (n_joints, 1), for ratios over the whole move."""
        if self.symbolic:
            return ca.reshape(values, -1, 1)
        return np.asarray(values, dtype=float).reshape(-1, 1)

    def mean(self, signal) -> Any:
        """(1/T) ∫₀ᵀ signal dt per joint, shape (n_joints, 1)."""
        weights = np.asarray(self.weights, dtype=float).reshape(-1, 1)
        return ca.mtimes(signal, ca.DM(weights)) if self.symbolic else signal @ weights

    def sqrt(self, x) -> Any:
        return ca.sqrt(x) if self.symbolic else np.sqrt(x)



class Constraint(ABC):
    """One family of technological constraints of eq. (14), for every joint."""

    #: Short name used in reports and on the command line.
    name: str = ""
    #: The paper's equation number.
    equation: str = ""
    #: What the ratio compares, with its unit.
    description: str = ""
    #: True when the ratio is one value per joint over the whole move, not one per time sample.
    over_the_move: bool = False
    #: The NLP keeps lower <= ratio <= upper.
    lower: float = -1.0
    upper: float = 1.0

    @abstractmethod
    def ratio(self, s: Samples) -> Any:
        """Quantity / limit per joint: (n_joints, n_points), or (n_joints, 1) over the move."""

    def applies_to(self, s: Samples) -> np.ndarray:
        """Which joints the constraint binds, shape (n_joints,) of bool (default: every joint)."""
        return np.ones(len(s.lower), dtype=bool)
