"""The paper's computed-torque controller (sec. V), sampled at the controller rate.

At every controller tick t_k = k/f_c, from the measured q, q̇ and the desired q_d, q̇_d, q̈_d::

    e = q_d − q,  z_k = z_{k−1} + e·T_c                 (the integral ∫e dt, rectangle rule)
    Γ = M̂(q)·(q̈_d + Kd·ė + Kp·e + Ki·z) + Ĉ(q, q̇) + Ĝ(q) + F̂(q̇_d)
    I_ref = Γ / (N·η·K)                                 (eqs. 3b, 4, 7b)

held constant until the next tick (zero-order hold) as the amplifiers' current reference.
M̂, Ĉ and Ĝ come from one call of Pinocchio's RNEA on the controller's model (the URDF's, or
with its inertial parameters scaled: model mismatch), armature J_m·N² included. F̂ is the
friction feed-forward at the desired velocity (``"model"``: the planner's F_c·tanh(q̇_d/ε) +
F_v·q̇_d of eq. 2b, so that Γ is the plan's torque when the tracking is exact; ``"sign"``:
F_c·sign(q̇_d) + F_v·q̇_d; ``"none"``).

The paper writes the integral term K_i∫e outside M̂. Here it is inside, so that with an exact
model the error of every joint obeys, at every configuration, the designed linear dynamics
e⃛ + Kd·ë + Kp·ė + Ki·e = 0 (with Kp, Kd, Ki scalars in 1/s², 1/s, 1/s³); with M̂ constant the two
forms differ only by the scaling of Ki by M̂.

Gains (critical damping, :meth:`ComputedTorqueGains.critically_damped`): with the integral, a
triple pole at −ω, s³ + Kd s² + Kp s + Ki = (s + ω)³, i.e. Kd = 3ω, Kp = 3ω², Ki = ω³; without
it, a double pole, s² + Kd s + Kp = (s + ω)², i.e. Kd = 2ω, Kp = ω². ω = 2π·bandwidth.

Anti-windup (conditional integration): the integral of a joint is not updated at a tick when
that joint's amplifier was saturated (voltage or current) at the end of the previous period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..model.motors import MotorParameters
from ..support.parsing import check_number
from .errors import SimulationInputError
from .models import ConfigurationMap

FRICTION_COMPENSATIONS = ("model", "sign", "none")


@dataclass(frozen=True)
class ComputedTorqueGains:
    """Per-joint scalar gains of the computed-torque law."""

    kp: float
    """Kp [1/s²]."""
    kd: float
    """Kd [1/s]."""
    ki: float
    """Ki [1/s³] (0: no integral term)."""
    bandwidth_hz: float
    """f [Hz]: the closed-loop poles sit at −2π·f [rad/s]."""

    @classmethod
    def critically_damped(cls, bandwidth_hz: float, integral: bool = True) -> ComputedTorqueGains:
        """Gains placing every pole of the error dynamics at −ω, ω = 2π·``bandwidth_hz``: the
        triple pole (s + ω)³ with the integral, the double pole (s + ω)² without.
        """
        bandwidth_hz = check_number(bandwidth_hz, "position-loop bandwidth",
                                    SimulationInputError, low=0.0, low_open=True, unit="Hz",
                                    expected="a bandwidth")
        w = 2 * math.pi * bandwidth_hz
        if integral:
            return cls(kp=3 * w**2, kd=3 * w, ki=w**3, bandwidth_hz=float(bandwidth_hz))
        return cls(kp=w**2, kd=2 * w, ki=0.0, bandwidth_hz=float(bandwidth_hz))

    def characteristic_polynomial(self) -> np.ndarray:
        """Coefficients of s³ + Kd s² + Kp s + Ki (highest first; s² + Kd s + Kp if Ki = 0)."""
        if self.ki == 0.0:
            return np.array([1.0, self.kd, self.kp])
        return np.array([1.0, self.kd, self.kp, self.ki])


class ComputedTorqueController:
    """Computes the current references I_ref [A] at one tick (see the module docstring)."""

    def __init__(
        self,
        model: pin.Model,
        gains: ComputedTorqueGains,
        motors: MotorParameters,
        coulomb_friction: np.ndarray,
        viscous_friction: np.ndarray,
        friction_smoothing: float,
        period_s: float,
        friction_compensation: str = "model",
        anti_windup: bool = True,
    ):
        """The controller over Pinocchio ``model`` (M̂, Ĉ, Ĝ), ticking every ``period_s`` [s].

        Friction data (F_c [N·m], F_v [N·m·s/rad], ε [rad/s]) are the robot's, in joint order.
        """
        if friction_compensation not in FRICTION_COMPENSATIONS:
            raise SimulationInputError(
                f"friction compensation {friction_compensation!r}: expected one of "
                + ", ".join(FRICTION_COMPENSATIONS)
            )
        self.model = model
        self.data = model.createData()
        self.configuration = ConfigurationMap(model)
        self.gains = gains
        self.period_s = float(period_s)
        self.torque_per_ampere = np.asarray(
            motors.gear_ratio * motors.gear_efficiency * motors.torque_constant, dtype=float
        )
        self.coulomb = np.asarray(coulomb_friction, dtype=float)
        self.viscous = np.asarray(viscous_friction, dtype=float)
        self.epsilon = float(friction_smoothing)
        self.friction_compensation = friction_compensation
        self.anti_windup = anti_windup
        self.integral = np.zeros(model.nv)
        """z = ∫(q_d − q) dt [rad·s or m·s]."""

    def friction_feedforward(self, qd_desired: np.ndarray) -> np.ndarray:
        """F̂(q̇_d) [N·m]: the friction torque the controller adds at the desired velocity."""
        if self.friction_compensation == "none":
            return np.zeros_like(qd_desired)
        if self.friction_compensation == "sign":
            coulomb = self.coulomb * np.sign(qd_desired)
        else:
            coulomb = self.coulomb * np.tanh(qd_desired / self.epsilon)
        return coulomb + self.viscous * qd_desired

    def current_reference(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        q_desired: np.ndarray,
        qd_desired: np.ndarray,
        qdd_desired: np.ndarray,
        saturated: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(I_ref [A], Γ [N·m]) at one tick; ``saturated`` (bool per joint) freezes the integral
        of those joints when anti-windup is on.
        """
        error = q_desired - q
        step = error * self.period_s
        if self.anti_windup:
            step = np.where(saturated, 0.0, step)
        self.integral = self.integral + step
        g = self.gains
        command = (qdd_desired + g.kd * (qd_desired - qd) + g.kp * error + g.ki * self.integral)
        torque = pin.rnea(self.model, self.data, self.configuration(q), qd, command)
        torque = np.asarray(torque) + self.friction_feedforward(qd_desired)
        return torque / self.torque_per_ampere, torque
