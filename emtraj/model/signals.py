"""The signals of a trajectory: joint kinematics and what the motors see (eqs. 5, 7).

One type, :class:`Signals`, holds them on a set of times, one row per time and one column per
joint, with NumPy numbers (a plan evaluated, a dense audit) or CasADi expressions (the signals on
an NLP's grid). :func:`evaluate_signals` computes the torques, currents, current rates and voltages
from sampled kinematics; :func:`assemble_signals` adds the Coulomb friction of a
:class:`~emtraj.model.friction.FrictionModel` and the rotors' reflected inertia J_m·N² of the motor
data to the links' part (rigid body, viscous friction), for NumPy numbers and CasADi expressions
alike. The current and the voltage are intervals (``current_lo`` ≤ I ≤ ``current_hi``) wherever the
friction is (at rest under the exact model); ``current`` and ``voltage`` are the nominal values.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .friction import FrictionModel
from .motors import MotorParameters, reflected_inertia
from .robot import Robot


@dataclass(frozen=True)
class Signals:
    """Every signal of a trajectory at times ``t``; each array is ``(n_times, n_joints)``.

    NumPy arrays for numbers, CasADi matrices of the same shape inside an NLP.
    """

    t: Any
    """Times [s], shape (n_times,); inside an NLP the normalised grid τ ∈ [0, 1] instead."""
    q: Any
    """Joint positions [rad or m]."""
    qd: Any
    """Joint velocities [rad/s or m/s]."""
    qdd: Any
    """Joint accelerations [rad/s² or m/s²]."""
    qddd: Any
    """Joint jerks [rad/s³ or m/s³]."""
    torque: Any
    """Joint torques Γ [N·m or N], eq. (5), with the nominal Coulomb friction."""
    current: Any
    """Motor currents I [A], eq. (7b), nominal."""
    current_rate: Any
    """dI/dt [A/s]; under the exact friction model without the flips at reversals."""
    voltage: Any
    """Motor voltages U [V], eq. (7a), nominal."""
    current_lo: Any = None
    """The least current [A] the friction allows (the exact model at rest: with −F_c);
    ``current`` itself when the friction has one value."""
    current_hi: Any = None
    """The largest current [A] the friction allows (at rest: with +F_c)."""
    voltage_lo: Any = None
    """U [V] with ``current_lo``."""
    voltage_hi: Any = None
    """U [V] with ``current_hi``."""

    def __post_init__(self) -> None:
        """Without an envelope the bounds are the nominal current and voltage themselves."""
        for bound, nominal in (("current_lo", "current"), ("current_hi", "current"),
                               ("voltage_lo", "voltage"), ("voltage_hi", "voltage")):
            if getattr(self, bound) is None:
                object.__setattr__(self, bound, getattr(self, nominal))

    @property
    def envelope(self) -> bool:
        """True when the current is an interval (its bounds are not the nominal current)."""
        return self.current_lo is not self.current or self.current_hi is not self.current


#: The former name of :class:`Signals` (the type :meth:`emtraj.Solution.evaluate` returns).
TrajectorySamples = Signals


def evaluate_signals(
    robot: Robot, motors: MotorParameters, t: Any, q: Any, qd: Any, qdd: Any, qddd: Any, *,
    friction: FrictionModel | None = None,
) -> Signals:
    """Torque, current, current rate and voltage along sampled kinematics (rows = times).

    Args:
        robot: The robot whose dynamics (eq. 5) give the joint torques.
        motors: The motor data of eqs. (5) and (7) (gear ratios N, rotor inertias J_m [kg·m²],
            K [N·m/A], R [Ω], L [H], η [-]); the reflected inertia J_m·N² is these motors', not
            the robot's table's (a field left None is the robot's own).
        t: Times [s], shape (n_times,).
        q: Joint positions [rad or m], (n_times, n_joints); qd, qdd, qddd their first three
            time derivatives [per s, s², s³].
        qd: See ``q``.
        qdd: See ``q``.
        qddd: See ``q``.
        friction: The Coulomb friction model (default: the robot's). The exact model at
            numbers is sign(q̇), with [−F_c, F_c] at rest (|q̇| <= 1e-9 rad/s).

    Returns:
        The signals at ``t``.
    """
    q, qd, qdd, qddd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd, qddd))
    if robot.motors is not None:
        motors = motors.completed(robot.motor_parameters)
    elif motors.rotor_inertia is None:  # a robot without a table has no rotors in its model
        motors = dataclasses.replace(motors, rotor_inertia=np.zeros(robot.dof))
    mapped = robot.link_torque_rate_function.map(q.shape[0])
    tau, tau_rate = (np.asarray(x).T for x in mapped(q.T, qd.T, qdd.T, qddd.T))
    return assemble_signals(
        robot.friction if friction is None else friction, robot.coulomb_friction, motors,
        np.asarray(t, dtype=float), q, qd, qdd, qddd, tau, tau_rate,
    )


def assemble_signals(
    friction: FrictionModel, coulomb: Any, motors: MotorParameters, t: Any, q: Any, qd: Any,
    qdd: Any, qddd: Any, link_torque: Any, link_torque_rate: Any,
) -> Signals:
    """The signals from the links' torque and its rate, with the drives and the Coulomb friction
    added.

    Everything is time-major (n_times, n_joints), NumPy numbers or CasADi expressions; the
    per-joint data (``coulomb`` F_c [N·m], the motor fields) are (n_joints,) arrays or CasADi
    columns. With s_lo ≤ s ≤ s_hi the friction coefficients at q̇
    (:meth:`~emtraj.model.friction.FrictionModel.envelope`):

    * Γ_r = Γ_l + J_m·N²·q̈ and dΓ_r/dt = dΓ_l/dt + J_m·N²·q⃛: the rotors' reflected inertia
      (eq. 5, what Pinocchio's armature adds), from the motor data;
    * Γ = Γ_r + F_c·s_mid, I = Γ / (N·η·K) (eqs. 3b, 4, 7b), I_lo/hi with s_lo/hi;
    * dI/dt = (dΓ_r/dt + F_c·(ds/dq̇)·q̈) / (N·η·K): the smooth model's tanh term included,
      the exact model's flips excluded;
    * U = L·dI/dt + R·I + K·N·q̇ (eq. 7a), U_lo/hi with I_lo/hi.

    Args:
        friction: The friction model.
        coulomb: F_c [N·m or N] per joint.
        motors: The motor data (every field set: N and J_m included).
        t: Times [s] (or normalised times inside an NLP).
        q: Joint positions [rad or m].
        qd: Joint velocities [rad/s or m/s].
        qdd: Joint accelerations.
        qddd: Joint jerks.
        link_torque: Γ_l = M q̈ + C + G + F_v·q̇ [N·m or N] (eq. 5 without the rotors and F_c:
            :attr:`~emtraj.Robot.link_torque_rate_function`).
        link_torque_rate: dΓ_l/dt [N·m/s].

    Returns:
        The signals, with the current and voltage envelope.
    """
    shape = _Rows(qd)
    gear = motors.gear_ratio * motors.gear_efficiency * motors.torque_constant
    scale = shape.per_joint(1.0 / gear)
    fc = shape.per_joint(coulomb)
    emf = shape.per_joint(motors.torque_constant * motors.gear_ratio) * qd
    inductance, resistance = shape.per_joint(motors.inductance), shape.per_joint(motors.resistance)
    env = friction.envelope(qd)
    armature = shape.per_joint(reflected_inertia(motors))
    rigid_torque = link_torque + armature * qdd
    rigid_torque_rate = link_torque_rate + armature * qddd
    torque = rigid_torque + fc * env.nominal
    rate = rigid_torque_rate if env.rate is None else rigid_torque_rate + fc * env.rate * qdd
    current_rate = rate * scale
    current = torque * scale

    def voltage_of(i: Any) -> Any:
        return inductance * current_rate + resistance * i + emf

    voltage = voltage_of(current)
    bounds: dict[str, Any] = {}
    if not env.single:
        current_lo = (rigid_torque + fc * env.low) * scale
        current_hi = (rigid_torque + fc * env.high) * scale
        bounds = {"current_lo": current_lo, "current_hi": current_hi,
                  "voltage_lo": voltage_of(current_lo), "voltage_hi": voltage_of(current_hi)}
    return Signals(t=t, q=q, qd=qd, qdd=qdd, qddd=qddd, torque=torque, current=current,
                   current_rate=current_rate, voltage=voltage, **bounds)


@dataclass(frozen=True)
class _Rows:
    """Shapes per-joint values to scale time-major signals like ``like``."""

    like: Any

    def per_joint(self, values: Any) -> Any:
        if isinstance(self.like, (ca.SX, ca.MX)):
            column = values if isinstance(values, (ca.SX, ca.MX, ca.DM)) else ca.DM(
                np.asarray(values, dtype=float))
            return ca.repmat(ca.reshape(column, 1, -1), self.like.shape[0], 1)
        return np.asarray(values, dtype=float).reshape(1, -1)
