"""The task of the optimal-control problem and its validation (eqs. 12–14).

A :class:`Task` is one point-to-point move. :func:`check_task` turns a user's start, goal and μ
into one, or raises a :class:`~emtraj.errors.TaskError` naming the joint and the limit;
:func:`check_motors` holds the one rule on motor data that replace a robot's own (any drive of
the robot's joints, gear ratio and rotor inertia included);
:func:`estimate_duration` gives every transcription the same first guess of T_f.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import StaticHoldError, TaskError
from ..model import dynamics
from ..model.motors import MotorParameters, motor_current, reflected_inertia
from ..model.robot import Robot

#: Default bounds on the transfer time T_f [s].
DURATION_BOUNDS = (0.01, 60.0)

#: Start and goal closer than this in every joint [rad or m] are the same configuration.
SAME_CONFIGURATION = 1e-12


@dataclass(frozen=True)
class Task:
    """One point-to-point move: start and goal [rad or m] and the weight μ of eq. (12)."""

    start: np.ndarray
    goal: np.ndarray
    mu: float = 1.0


def check_duration_bounds(duration_bounds: Any) -> tuple[float, float]:
    """``(lower, upper)`` [s] as floats, or a TaskError unless 0 < lower < upper < inf."""
    low, high = (float(b) for b in duration_bounds)
    if not 0 < low < high < np.inf:
        raise TaskError(f"duration bounds {duration_bounds}: expected 0 < lower < upper < inf [s]")
    return low, high


def check_motors(robot: Robot, motors: MotorParameters | None) -> MotorParameters:
    """The motor data to plan with: the robot's own, or ``motors`` completed by them.

    Every drive field is an NLP parameter (gear ratio N and rotor inertia J_m included: the
    reflected inertia J_m·N² of eq. 5 is added to the links' dynamics with the motor data), so
    ``motors`` may carry any drive of the robot's joints; a field left None (J_m of motor data
    written before it was a field) is the robot's own. Refused, with a TaskError naming the
    field and joint: not a MotorParameters, a field with another number of values than the
    robot has joints (a single value is every joint's), a value that is not a finite number,
    N, K, R, η or a limit not > 0, η above 1, a negative L or J_m.
    """
    own = robot.motor_parameters
    if motors is None:
        return own
    if not isinstance(motors, MotorParameters):
        raise TaskError(f"motors= must be an emtraj.MotorParameters, got {type(motors).__name__}")
    motors = motors.completed(own)
    values = {}
    for f in dataclasses.fields(MotorParameters):
        try:
            array = np.asarray(getattr(motors, f.name), dtype=float)
        except (TypeError, ValueError):
            raise TaskError(f"motors.{f.name}: expected {robot.dof} numbers, one per joint "
                            f"({', '.join(robot.joint_names)})") from None
        if array.ndim == 0:
            array = np.full(robot.dof, float(array))
        if array.shape != (robot.dof,):
            raise TaskError(
                f"motors.{f.name} has {array.size} values; {robot.name} has {robot.dof} joints "
                f"({', '.join(robot.joint_names)}): give one value per joint"
            )
        low, strict = _MOTOR_FIELD_RANGE.get(f.name, (0.0, True))
        for j, value in enumerate(array):
            finite = np.isfinite(value) or (f.name in LIMIT_FIELDS and value == np.inf)
            if not (finite and (value > low if strict else value >= low)
                    and not (f.name == "gear_efficiency" and value > 1.0)):
                expected = "in (0, 1]" if f.name == "gear_efficiency" else (
                    "> 0 (a limit may be inf)" if f.name in LIMIT_FIELDS else
                    "> 0" if strict else ">= 0")
                raise TaskError(
                    f"motors.{f.name} of joint '{robot.joint_names[j]}' is {float(value)!r}; "
                    f"expected a finite number {expected}"
                )
        array.setflags(write=False)
        values[f.name] = array
    return MotorParameters(**values)


#: The limits of motor data, which may be +inf (no bound).
LIMIT_FIELDS = ("current_limit", "voltage_limit", "current_rate_limit", "continuous_current",
                "max_motor_speed")
#: The fields of motor data that may be zero (the others must be > 0).
_MOTOR_FIELD_RANGE = {"inductance": (0.0, False), "rotor_inertia": (0.0, False)}


def check_task(robot: Robot, start: Any, goal: Any, mu: Any, motors: MotorParameters) -> Task:
    """Validate a task: shapes, joint limits, μ in [0, 1], start ≠ goal, and that the motors hold
    the robot still at both ends against gravity.

    Raises:
        TaskError: A bad start, goal or μ.
        StaticHoldError: The motors cannot hold the start or the goal.
    """
    ends = {}
    for name, value in (("start", start), ("goal", goal)):
        array = np.asarray(value, dtype=float).ravel()
        if array.shape != (robot.dof,):
            raise TaskError(
                f"the {name} has {array.size} joint values; {robot.name} has {robot.dof} "
                f"joints ({', '.join(robot.joint_names)})"
            )
        if not np.all(np.isfinite(array)):
            raise TaskError(f"the {name} has a value that is not a finite number: {array}")
        for j, joint in enumerate(robot.joint_names):
            if not robot.lower[j] <= array[j] <= robot.upper[j]:
                raise TaskError(
                    f"the {name} puts joint '{joint}' at {array[j]:.6g}, outside its limits "
                    f"[{robot.lower[j]:.6g}, {robot.upper[j]:.6g}] (eq. 14a)"
                )
        ends[name] = array
    if isinstance(mu, bool) or not (isinstance(mu, (int, float)) and 0.0 <= mu <= 1.0):
        raise TaskError(f"μ must be in [0, 1] (eq. 12), got {mu!r}")
    if np.allclose(ends["start"], ends["goal"], rtol=0.0, atol=SAME_CONFIGURATION):
        raise TaskError("the start and the goal are the same configuration: nothing to plan")
    for where, q in ends.items():
        check_static_hold(robot, where, q, motors)
    return Task(start=ends["start"], goal=ends["goal"], mu=float(mu))


def check_static_hold(robot: Robot, where: str, q: np.ndarray, motors: MotorParameters) -> None:
    """Raise StaticHoldError when holding ``q`` [rad or m] against gravity needs more than the
    current bound Ī or the continuous current Ī_c of a joint's motor.
    """
    current = motor_current(motors, robot.gravity_torque(q))
    for j, joint in enumerate(robot.joint_names):
        for limit, limit_name in (
            (float(np.asarray(motors.current_limit)[j]), "current bound Ī"),
            (float(np.asarray(motors.continuous_current)[j]), "continuous current Ī_c"),
        ):
            if abs(current[j]) > limit:
                raise StaticHoldError(where, joint, float(current[j]), limit, limit_name)


def estimate_duration(robot: Robot, task: Task, motors: MotorParameters) -> float:
    """A kinematic estimate of T_f [s] for a minimum-jerk move.

    The slowest joint under its torque (with the inertia at the start), motor-speed and back-EMF
    bounds: 5.7735 and 1.875 are the peak acceleration and speed factors of 10s³ − 15s⁴ + 6s⁵.
    """
    config = dynamics.configuration_from_angles(robot.model, task.start)
    inertia = np.diag(pin.crba(robot.model, robot.model.createData(), config))
    gear = np.asarray(motors.gear_ratio)
    if robot.motors is not None and motors.rotor_inertia is not None:
        # the rotors planned with, not the table's (the model's armature)
        inertia = (inertia + np.asarray(reflected_inertia(motors))
                   - np.asarray(reflected_inertia(robot.motor_parameters)))
    distance = np.abs(task.goal - task.start)
    torque = (np.asarray(motors.torque_constant) * np.asarray(motors.current_limit) * gear
              * np.asarray(motors.gear_efficiency))
    hold = np.maximum(np.abs(robot.gravity_torque(task.start)),
                      np.abs(robot.gravity_torque(task.goal)))
    available = np.maximum(torque - hold - robot.coulomb_friction, 0.1 * torque)
    speed = np.minimum(
        np.asarray(motors.max_motor_speed) / gear,
        np.asarray(motors.voltage_limit) / (np.asarray(motors.torque_constant) * gear),
    )
    t_accel = np.sqrt(5.7735 * distance * inertia / available)
    t_speed = 1.875 * distance / speed
    return float(max(np.max(np.maximum(t_accel, t_speed)), 0.05))
