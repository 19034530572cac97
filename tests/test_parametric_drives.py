"""Every drive field an NLP parameter (issue 11, item 1): a plan with another gear ratio N and
rotor inertia J_m passed as ``motors=`` equals the plan of the robot loaded with that drive in its
motor table (whose Pinocchio model then holds J_m·N² as armature), on the SCARA (CasADi's
derivatives) and on the UR5 with one joint changed (the structured derivatives, > 3 joints). Its
audit and signals use the drive planned with, checked against ``pinocchio.rnea`` on the model
loaded with that drive; its JSON round-trips with N and J_m.
"""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import emtraj
from emtraj import MotorTable, Planner, load_robot
from emtraj.errors import TaskError
from emtraj.io import load_solution, write_json
from emtraj.ocp.options import derivative_mode
from emtraj.planning.planner import DEFAULT_STARTS

ROBOTS = Path(__file__).resolve().parent.parent / "robots"

#: Both plans solve the same NLP (same numbers, another order of operations) to IPOPT's tolerance.
DURATION_RTOL = 1e-6
WAYPOINT_ATOL = 1e-5  # rad
#: The audit's ratios of the same trajectory from two evaluations of the same model.
RATIO_ATOL = 1e-6


def _robot_with_drives(folder: Path, drives: dict[str, tuple[float, float]]) -> emtraj.Robot:
    """The robot loaded with its own table, the joints of ``drives`` given (N, J_m [kg·m²])."""
    with warnings.catch_warnings():  # the UR5's placeholder transmissions
        warnings.simplefilter("ignore", UserWarning)
        own = load_robot(folder)
        table = own.require_motors()
        motors = tuple(
            dataclasses.replace(m, gear_ratio=drives[m.joint][0], rotor_inertia=drives[m.joint][1])
            if m.joint in drives else m for m in table.motors
        )
        return load_robot(folder, motors=MotorTable(source=table.source, motors=motors,
                                                    friction=table.friction))


def _parametric_and_loaded(folder: Path, drives: dict[str, tuple[float, float]], start, goal):
    """(robot with its own table, the plan made through motors=, the plan of the robot loaded
    with ``drives``, that robot)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        own = load_robot(folder)
    loaded = _robot_with_drives(folder, drives)
    motors = loaded.motor_parameters
    assert not np.array_equal(motors.gear_ratio, own.motor_parameters.gear_ratio)
    # one starting guess: both plans solve the same NLPs from it (the other guesses only cost
    # time: 28 s of the suite with all four on the UR5)
    starts = DEFAULT_STARTS[:1]
    through_parameters = Planner(own).plan(start, goal, segments=3, motors=motors, starts=starts)
    reference = Planner(loaded).plan(start, goal, segments=3, starts=starts)
    return own, through_parameters, reference, loaded


def _same_plan(a: emtraj.Solution, b: emtraj.Solution) -> None:
    assert a.duration == pytest.approx(b.duration, rel=DURATION_RTOL)
    np.testing.assert_allclose(a.waypoints, b.waypoints, rtol=0, atol=WAYPOINT_ATOL)
    ratios_a = {(c.constraint, c.joint): c.ratio for c in a.audit.checks}
    ratios_b = {(c.constraint, c.joint): c.ratio for c in b.audit.checks}
    assert ratios_a.keys() == ratios_b.keys()
    for key, ratio in ratios_a.items():
        assert ratio == pytest.approx(ratios_b[key], abs=1e-4), key


def _pinocchio_torque(robot: emtraj.Robot, solution: emtraj.Solution, t: np.ndarray):
    """Γ of eq. (5) with pinocchio.rnea on ``robot``'s model (armature = its table's J_m·N²),
    F_v·q̇ and F_c·sign(q̇): independent of emtraj's CasADi dynamics and of the parameters."""
    samples = solution.evaluate(t)
    data = robot.model.createData()
    torque = np.empty_like(samples.q)
    for k in range(len(t)):
        config = emtraj.model.dynamics.configuration_from_angles(robot.model, samples.q[k])
        torque[k] = (pin.rnea(robot.model, data, config, samples.qd[k], samples.qdd[k])
                     + robot.viscous_friction * samples.qd[k]
                     + robot.coulomb_friction * np.sign(samples.qd[k]))
    return samples, torque


@pytest.fixture(scope="module")
def scara_plans():
    return _parametric_and_loaded(
        ROBOTS / "scara_irccyn", {"joint1": (2.0, 1e-4), "joint2": (2.0, 1e-4)},
        [-1.0, 0.5], [0.5, -1.0],
    )


def test_a_gear_ratio_through_parameters_is_the_robot_loaded_with_it(scara_plans):
    own, through_parameters, reference, loaded = scara_plans
    assert np.all(loaded.model.armature == pytest.approx(1e-4 * 4))
    assert np.all(own.model.armature == 0.0)  # the table's J_m·N² stays in the robot's model
    _same_plan(through_parameters, reference)
    np.testing.assert_array_equal(through_parameters.motors.gear_ratio, [2.0, 2.0])
    np.testing.assert_array_equal(through_parameters.motors.rotor_inertia, [1e-4, 1e-4])


def test_the_signals_use_the_drive_planned_with(scara_plans):
    own, through_parameters, _, loaded = scara_plans
    t = np.linspace(0.0, through_parameters.duration, 41)[1:-1]
    samples, torque = _pinocchio_torque(loaded, through_parameters, t)
    np.testing.assert_allclose(samples.torque, torque, rtol=1e-9, atol=1e-9)
    gear = 2.0 * np.asarray(own.motor_parameters.gear_efficiency) * np.asarray(
        own.motor_parameters.torque_constant)
    np.testing.assert_allclose(samples.current, torque / gear, rtol=1e-9, atol=1e-9)
    # the audit of the plan against the audit of the same trajectory on the loaded robot
    again = emtraj.audit_trajectory(loaded, through_parameters, loaded.motor_parameters)
    for mine, theirs in zip(through_parameters.audit.checks, again.checks, strict=True):
        assert (mine.constraint, mine.joint) == (theirs.constraint, theirs.joint)
        assert mine.ratio == pytest.approx(theirs.ratio, abs=RATIO_ATOL), mine.constraint
    # and the robot's own drive (N = 1, J_m = 0) gives other currents: the check can fail
    own_audit = emtraj.audit_trajectory(own, through_parameters, own.motor_parameters)
    assert own_audit.worst().ratio != pytest.approx(through_parameters.audit.worst().ratio,
                                                    abs=1e-3)


def test_the_json_of_a_parametric_plan_round_trips(scara_plans, tmp_path):
    own, through_parameters, _, _ = scara_plans
    path = write_json(through_parameters, tmp_path / "plan.json")
    again = load_solution(path, robot=own)
    for name in through_parameters.motors.names():
        np.testing.assert_array_equal(getattr(again.motors, name),
                                      getattr(through_parameters.motors, name), err_msg=name)
    t = np.linspace(0.0, through_parameters.duration, 17)
    np.testing.assert_array_equal(again.evaluate(t).current, through_parameters.evaluate(t).current)


def test_one_ur5_joint_through_parameters_with_the_structured_derivatives():
    start = [0.0, -1.4, 2.4, -1.57, -1.57, 0.0]
    goal = [0.5, -0.9, 1.9, -1.57, -1.57, 0.0]
    _, through_parameters, reference, _ = _parametric_and_loaded(
        ROBOTS / "ur5", {"elbow_joint": (80.0, 8e-5)}, start, goal)
    assert derivative_mode("auto", "ipopt", 6) == "structured"  # what plan() used
    _same_plan(through_parameters, reference)


def test_what_motors_may_not_change():
    robot = load_robot(ROBOTS / "scara_irccyn")
    own = robot.motor_parameters
    planner = Planner(robot)
    cases = [
        (dataclasses.replace(own, gear_ratio=np.array([1.0, 1.0, 1.0])),
         "motors.gear_ratio has 3 values; .* 2 joints"),
        (dataclasses.replace(own, rotor_inertia=np.array([-1e-4, 0.0])),
         "motors.rotor_inertia of joint 'joint1' is -0.0001; expected a finite number >= 0"),
        (dataclasses.replace(own, gear_ratio=np.array([0.0, 1.0])),
         "motors.gear_ratio of joint 'joint1' is 0.0; expected a finite number > 0"),
        ("not motors", "motors= must be an emtraj.MotorParameters"),
    ]
    for motors, message in cases:
        with pytest.raises(TaskError, match=message):
            planner.plan([-1.0, 0.5], [0.5, -1.0], segments=3, motors=motors)  # type: ignore
