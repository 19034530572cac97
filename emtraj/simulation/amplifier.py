"""The servo amplifier of each joint: a current loop that commands the motor voltage (eq. 10).

For a current reference I_ref [A] (held by the controller), the measured current I [A] and the
joint speed q̇ (motor speed N·q̇, eq. 3a), the amplifier applies::

    I*  = clip(I_ref, ±Ī)                              current limit Ī = min(Ī_p, Ī_A) (9b, 10a)
    İ*  = clip(ω_i·(I* − I), ±dĪ_A)                    current-rate limit (10c)
    U*  = L·İ* + R·I + K·N·q̇                           the voltage that makes dI/dt = İ* (7a)
    U   = clip(U*, ±Ū)                                 voltage limit Ū = min(U_nom, Ū_A) (10b)

a proportional current loop with resistive and back-EMF decoupling: while no limit is reached,
dI/dt = ω_i·(I_ref − I) exactly, a first-order loop of bandwidth ω_i = 2π·f_i [rad/s]. It is a
continuous-time (analog, or PWM far above f_i) loop: U is a function of the state, evaluated at
every stage of the integrator. When U* exceeds Ū the voltage saturates and the current follows
the motor's own dynamics, L·dI/dt = ±Ū − R·I − K·N·q̇.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.motors import MotorParameters
from ..support.parsing import check_number
from .errors import SimulationInputError


@dataclass(frozen=True, eq=False)
class CurrentLoop:
    """The amplifiers of every joint, as arrays in joint order."""

    bandwidth_hz: float
    """f_i [Hz]: the current loop's bandwidth."""
    omega: float
    """ω_i = 2π·f_i [rad/s]."""
    resistance: np.ndarray
    inductance: np.ndarray
    back_emf: np.ndarray
    """K·N [V·s/rad]: back-EMF per joint speed."""
    current_limit: np.ndarray
    voltage_limit: np.ndarray
    current_rate_limit: np.ndarray

    @classmethod
    def from_motors(cls, motors: MotorParameters, bandwidth_hz: float) -> CurrentLoop:
        """The amplifiers of ``motors`` with current loops of ``bandwidth_hz`` [Hz] > 0."""
        bandwidth_hz = check_number(bandwidth_hz, "current-loop bandwidth", SimulationInputError,
                                    low=0.0, low_open=True, unit="Hz", expected="a bandwidth")
        return cls(
            bandwidth_hz=float(bandwidth_hz), omega=2 * math.pi * float(bandwidth_hz),
            resistance=np.asarray(motors.resistance, float),
            inductance=np.asarray(motors.inductance, float),
            back_emf=np.asarray(motors.torque_constant * motors.gear_ratio, float),
            current_limit=np.asarray(motors.current_limit, float),
            voltage_limit=np.asarray(motors.voltage_limit, float),
            current_rate_limit=np.asarray(motors.current_rate_limit, float),
        )

    def target(self, current_reference: np.ndarray) -> np.ndarray:
        """I* [A]: the current reference clipped at ±Ī (constant over a controller period)."""
        return np.minimum(np.maximum(current_reference, -self.current_limit), self.current_limit)

    def voltage(self, target, current, joint_velocity) -> tuple[np.ndarray, np.ndarray]:
        """(U [V] applied, U* [V] asked for) for the clipped reference ``target`` = I* [A];
        the voltage saturates where |U*| > Ū.
        """
        rate = self.omega * (target - current)
        rate = np.minimum(np.maximum(rate, -self.current_rate_limit), self.current_rate_limit)
        asked = self.inductance * rate + self.resistance * current + self.back_emf * joint_velocity
        applied = np.minimum(np.maximum(asked, -self.voltage_limit), self.voltage_limit)
        return applied, asked
