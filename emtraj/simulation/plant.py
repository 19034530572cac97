"""The simulated robot: rigid-body dynamics from Pinocchio, friction, gears and motor windings.

State: joint positions q [rad or m], joint velocities q̇, motor currents I [A]. Given the applied
voltages U [V]::

    L·dI/dt = U − R·I − K·N·q̇                                      (eq. 7a, back-EMF K·N·q̇)
    Γ_m     = N·η·K·I  (gear model "emtraj")                         (eqs. 3b, 7b)
    q̈       = ABA(q, q̇, Γ_m − F_v·q̇ − f_c)                          (eqs. 2c, 5)

ABA is :func:`pinocchio.aba`, which includes the armature J_m·N² of the robot's model (the rotor
inertia, eq. 5). Friction is the viscous F_v·q̇ plus the true, non-smooth Coulomb friction f_c:

- **Sliding** (|q̇_j| ≥ δ): f_c,j = F_c,j·sign(q̇_j).
- **Sticking** (|q̇_j| < δ, Karnopp's stick band of half-width δ [rad/s or m/s]): f_c,j is the
  friction that holds the joint, the set-valued model f_c ∈ [−F_c, F_c] at rest with the static
  friction taken equal to F_c. For the set S of joints in the band it solves the coupled
  condition q̈_S = −q̇_S/τ_s (a decay of the residual band velocity with time constant τ_s,
  which keeps the stuck joint at rest) through the inverse inertia matrix,
  (M⁻¹)_SS·f_S = q̈⁰_S + q̇_S/τ_s with q̈⁰ the acceleration without f_S; a joint whose holding
  friction would exceed F_c breaks away (f_c,j = ±F_c,j, opposing the drive) and the rest is
  solved again, until every remaining f_c,j lies within its bound.

The gear efficiency η: emtraj's planning model divides by η in both power-flow directions
(motor current = Γ / (N·η·K), :func:`emtraj.model.motors.motor_current`). The plant's default gear
model ``"emtraj"`` is that same model, Γ_m = N·η·K·I always, so that a plan executed exactly draws
the currents it was planned with; its gear loss (1 − η)·K·N·I·q̇ is a true loss when the motor
drives the load and a (non-physical) gain when the load drives the motor. ``"physical"`` loses
power in both directions: Γ_m = N·η·K·I when the motor drives (K·I·N·q̇ ≥ 0), N·K·I/η when the
load drives it. Either way the energy balance closes: U·I = R·I² + d(½LI²)/dt + K·N·q̇·I, and
K·N·q̇·I = Γ_m·q̇ + gear loss, Γ_m·q̇ = dE/dt + (F_v·q̇ + f_c)·q̇ with E the kinetic plus potential
energy Pinocchio computes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..model.motors import MotorParameters
from .errors import SimulationInputError
from .models import ConfigurationMap

GEAR_MODELS = ("emtraj", "physical")

#: Default half-width δ [rad/s or m/s] of the stick band.
DEFAULT_STICK_VELOCITY = 1e-3

#: Smallest time constant τ_s [s] with which a stuck joint's residual velocity decays.
DEFAULT_STICK_TIME_CONSTANT = 1e-3


@dataclass(frozen=True)
class PlantDerivatives:
    """What the plant computes at one state: rates and the torques behind them."""

    acceleration: np.ndarray
    """q̈ [rad/s² or m/s²]."""
    current_rate: np.ndarray
    """dI/dt [A/s]."""
    motor_torque: np.ndarray
    """Γ_m [N·m or N]: the torque the gear delivers to the joint."""
    friction_torque: np.ndarray
    """F_v·q̇ + f_c [N·m or N]: the friction torque opposing the joint."""


class RobotPlant:
    """The robot and its motors as simulated (see the module docstring)."""

    def __init__(
        self,
        model: pin.Model,
        motors: MotorParameters,
        coulomb_friction: np.ndarray,
        viscous_friction: np.ndarray,
        *,
        gear_model: str = "emtraj",
        stick_velocity: float = DEFAULT_STICK_VELOCITY,
        stick_time_constant: float = DEFAULT_STICK_TIME_CONSTANT,
    ):
        """The plant of Pinocchio ``model`` (armature included) driven by ``motors``.

        Friction F_c [N·m], F_v [N·m·s/rad] per joint; ``stick_velocity`` δ [rad/s] and
        ``stick_time_constant`` τ_s [s] set the stick band (see the module docstring).
        """
        if gear_model not in GEAR_MODELS:
            raise SimulationInputError(
                f"gear model {gear_model!r}: expected one of {', '.join(GEAR_MODELS)}"
            )
        inductance = np.asarray(motors.inductance, float)
        if not np.all(inductance > 0):
            j = int(np.flatnonzero(~(inductance > 0))[0])
            raise SimulationInputError(
                f"motor of joint {j}: inductance L = {inductance[j]} H; the simulator integrates "
                "the current through L·dI/dt = U − R·I − K·N·q̇ (eq. 7a) and needs L > 0 H "
                "(give the winding's inductance in the motor table)"
            )
        if not stick_velocity > 0 or not stick_time_constant > 0:
            raise SimulationInputError(
                "stick band: velocity and time constant must be > 0, got "
                f"{stick_velocity} and {stick_time_constant}"
            )
        self.model = model
        self.data = model.createData()
        self.configuration = ConfigurationMap(model)
        self.gear_model = gear_model
        self.resistance = np.asarray(motors.resistance, float)
        self.inductance = inductance
        self.back_emf = np.asarray(motors.torque_constant * motors.gear_ratio, float)
        """K·N [V·s/rad] = [N·m/A] at the joint before the gear loss."""
        self.efficiency = np.asarray(motors.gear_efficiency, float)
        self.coulomb = np.asarray(coulomb_friction, float)
        self.viscous = np.asarray(viscous_friction, float)
        self.stick_velocity = float(stick_velocity)
        self.stick_time_constant = float(stick_time_constant)
        self._can_stick = self.coulomb > 0
        # Pinocchio's ABA and M⁻¹ refuse mimic joints (URDF <mimic>, emtraj.model.locking); for such
        # a model the forward dynamics solve M(q) q̈ = τ − b(q, q̇) with CRBA and RNEA instead.
        self._mimic = len(model.mimicking_joints) > 0
        # Some Pinocchio versions fill only the upper triangle of M⁻¹.
        probe = self._inverse_mass(pin.neutral(model))
        self._full_inverse = bool(np.allclose(probe, probe.T))

    def motor_torque(self, current: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """Γ_m [N·m]: the joint torque the motor delivers through its gear."""
        torque = self.back_emf * current
        if self.gear_model == "emtraj":
            return self.efficiency * torque
        driving = torque * velocity >= 0
        return np.where(driving, self.efficiency * torque, torque / self.efficiency)

    def derivatives(self, q: np.ndarray, velocity: np.ndarray, current: np.ndarray,
                    voltage: np.ndarray) -> PlantDerivatives:
        """The rates of the state at (q, q̇, I) under the voltages U [V]."""
        current_rate = (voltage - self.resistance * current - self.back_emf * velocity) \
            / self.inductance
        drive = self.motor_torque(current, velocity)
        stuck = self._can_stick & (np.abs(velocity) < self.stick_velocity)
        friction = self.viscous * velocity + self.coulomb * np.sign(velocity) * ~stuck
        config = self.configuration(q)
        if self._mimic:
            mass = pin.crba(self.model, self.data, config)
            mass = np.triu(mass) + np.triu(mass, 1).T
            bias = pin.rnea(self.model, self.data, config, velocity, np.zeros(len(velocity)))
            acceleration = np.linalg.solve(mass, drive - friction - bias)
        else:
            acceleration = pin.aba(self.model, self.data, config, velocity, drive - friction)
        if stuck.any():
            held, acceleration = self._hold(config, velocity, acceleration, stuck)
            friction = friction + held
        return PlantDerivatives(acceleration, current_rate, drive, friction)

    def _inverse_mass(self, config: np.ndarray) -> np.ndarray:
        """M(q)⁻¹ (Pinocchio's, or the inverse of CRBA's M for a model with mimic joints)."""
        if self._mimic:
            mass = pin.crba(self.model, self.data, config)
            return np.linalg.inv(np.triu(mass) + np.triu(mass, 1).T)
        return pin.computeMinverse(self.model, self.data, config)

    def _hold(self, config, velocity, free_acceleration, stuck):
        """The Coulomb friction of the joints in the stick band, and the acceleration with it."""
        inverse = self._inverse_mass(config)
        if not self._full_inverse:
            inverse = np.triu(inverse) + np.triu(inverse, 1).T
        target = free_acceleration + velocity / self.stick_time_constant
        friction = np.zeros(len(velocity))
        rest = np.flatnonzero(stuck)
        sliding = np.zeros(0, dtype=int)
        rhs = target[rest]
        while rest.size:
            if rest.size == 1:
                needed = rhs / inverse[rest[0], rest[0]]
            else:
                needed = np.linalg.solve(inverse[rest[:, None], rest], rhs)
            bound = self.coulomb[rest]
            over = np.abs(needed) > bound
            if not over.any():
                friction[rest] = needed
                break
            friction[rest] = np.where(over, bound * np.sign(needed), needed)
            sliding = np.concatenate([sliding, rest[over]])
            rest = rest[~over]
            rhs = target[rest] - inverse[rest[:, None], sliding] @ friction[sliding]
        return friction, free_acceleration - inverse @ friction
