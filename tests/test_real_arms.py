"""The UR5 and Panda motor tables (robots/ur5, robots/panda) against their example-robot-data URDFs.

The tables are illustrative, but must be physically consistent with the URDF limits that
Pinocchio reads: these tests check the relations stated in the tables' comments, that the loader
applies them (armature J_m·N², transmissions), that the motors hold each arm against gravity,
that a 6-joint UR5 move plans, and that bad tables are reported.
"""

from __future__ import annotations

import math
import pathlib
import tomllib
import warnings
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

import emtraj
from emtraj.model import dynamics
from emtraj.model.motors import Motor
from emtraj.model.robot import urdf_gear_ratios
from emtraj.planning.planner import planner_for

ROBOTS = pathlib.Path(__file__).resolve().parent.parent / "robots"
UR5_TABLE = ROBOTS / "ur5" / "motors.toml"

#: Typical configurations (besides q = 0) at which the motors must hold the arm still.
TYPICAL = {
    "ur5": {
        "upright": [0.0, -math.pi / 2, 0.0, -math.pi / 2, 0.0, 0.0],
        "home": [0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0],
        "reach forward": [0.0, -0.3, 0.3, -1.57, -1.57, 0.0],
    },
    "panda": {
        # panda_finger_joint2 mimics panda_finger_joint1: one finger coordinate
        "ready": [0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4,
                  0.02],
        "stretched": [0.0, 1.7628, 0.0, -0.0698, 0.0, 1.7, 0.0, 0.04],
        "side": [1.5, 1.2, 0.5, -0.5, 0.3, 1.0, 0.0, 0.0],
    },
}


def load(name: str) -> tuple[emtraj.Robot, list[warnings.WarningMessage]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        robot = emtraj.load_robot(ROBOTS / name)
    return robot, list(caught)


@pytest.fixture(scope="module")
def ur5_loaded():
    return load("ur5")


@pytest.fixture(scope="module")
def arms(ur5_loaded):
    return {"ur5": ur5_loaded[0], "panda": load("panda")[0]}


@pytest.fixture(scope="module")
def ur5(arms):
    return arms["ur5"]


def urdf_limits(robot: emtraj.Robot) -> dict[str, tuple[float, float]]:
    """(effort, velocity) per movable joint, read by Pinocchio from the URDF itself (a mimic
    joint, nv = 0, follows its leader and is not listed).
    """
    model = pin.buildModelFromUrdf(str(robot.urdf_path), mimic=True)
    out = {}
    for jid in range(1, model.njoints):
        if model.joints[jid].nv == 0:
            continue
        iv = model.joints[jid].idx_v
        out[model.names[jid]] = (float(model.effortLimit[iv]), float(model.velocityLimit[iv]))
    return out


def hold_current(motor: Motor, gravity: float) -> float:
    """|G| / (N·η·K) [A], the current that holds the joint still against gravity."""
    return abs(gravity) / (motor.gear_ratio * motor.gear_efficiency * motor.torque_constant)


# -- loading ------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_table_loads_with_a_row_per_movable_joint(arms, name):
    robot = arms[name]
    limits = urdf_limits(robot)
    assert robot.joint_names == tuple(limits), f"{name}: planned joints vs Pinocchio's"
    assert robot.motors is not None
    assert robot.motors.joints == robot.joint_names, f"{name}: motor rows vs joints"
    assert robot.dof == {"ur5": 6, "panda": 8}[name]
    np.testing.assert_allclose(robot.effort_limit, [e for e, _ in limits.values()])
    np.testing.assert_allclose(robot.velocity_limit, [v for _, v in limits.values()])


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_armature_is_reflected_rotor_inertia(arms, name):
    robot = arms[name]
    for motor in robot.motors.motors:
        iv = robot.model.joints[robot.model.getJointId(motor.joint)].idx_v
        expected = motor.rotor_inertia * motor.gear_ratio**2
        assert robot.model.armature[iv] == pytest.approx(expected, rel=1e-12), (
            f"{name} {motor.joint}: armature {robot.model.armature[iv]} != J_m N^2 = {expected}"
        )


def test_panda_fingers_are_lead_screws(arms):
    robot = arms["panda"]
    joint = "panda_finger_joint1"
    assert robot.joint_kinds[robot.joint_names.index(joint)] == "prismatic"
    assert robot.motors[joint].gear_ratio == pytest.approx(2 * math.pi / 0.001, rel=1e-4)
    # the second finger mimics the first: planned with it, driven by its motor
    assert [(m.follower, m.leader) for m in robot.mimics] == [("panda_finger_joint2", joint)]
    assert "panda_finger_joint2" not in robot.joint_names


# -- consistency with the URDF ------------------------------------------------------------------


def _relations():
    """(id, check(motor, effort, velocity) -> None or a failure message)."""

    def peak_torque(m: Motor, effort, velocity):
        value = m.torque_constant * m.current_limit * m.gear_ratio * m.gear_efficiency
        if not 0.75 * effort <= value <= 1.25 * effort:
            return f"K*I*N*eta = {value:.4g} not within 25 % of the URDF effort {effort:.4g}"

    def speed(m: Motor, effort, velocity):
        value = m.max_motor_speed / m.gear_ratio
        if not 0.75 * velocity <= value <= 1.25 * velocity:
            return (f"max_motor_speed/N = {value:.4g} not within 25 % of the URDF velocity "
                    f"{velocity}")

    def no_load_speed(m: Motor, effort, velocity):
        value = m.voltage_limit / m.torque_constant
        if value < m.max_motor_speed:
            return f"no-load speed U/K = {value:.4g} rad/s < max_motor_speed {m.max_motor_speed}"

    def peak_at_top_speed(m: Motor, effort, velocity):
        value = m.resistance * m.current_limit + m.torque_constant * m.max_motor_speed
        if value > m.voltage_limit:
            return f"R*I + K*max_motor_speed = {value:.4g} V > U = {m.voltage_limit} V"

    def currents(m: Motor, effort, velocity):
        if not m.continuous_current < m.peak_current:
            return f"continuous current {m.continuous_current} A >= peak {m.peak_current} A"
        if not m.amplifier.max_current >= m.peak_current:
            return (f"amplifier max_current {m.amplifier.max_current} A < motor peak "
                    f"{m.peak_current} A (the tables let the motor's I_p bind)")

    def efficiency(m: Motor, effort, velocity):
        if not 0.7 <= m.gear_efficiency <= 0.85:
            return f"gear_efficiency {m.gear_efficiency} outside 0.7-0.85"

    def rotor_inertia(m: Motor, effort, velocity):
        if not 1e-6 <= m.rotor_inertia <= 1e-4:
            return f"rotor_inertia {m.rotor_inertia} kg m^2 outside 1e-6 - 1e-4"

    def friction(m: Motor, effort, velocity):
        coulomb, viscous = m.coulomb_friction, m.viscous_friction
        if coulomb is None or not 0 < coulomb <= 0.05 * effort:
            return f"Coulomb friction {coulomb} not in (0, 5 % of effort {effort}]"
        if viscous is None or not 0 < viscous * velocity <= 0.10 * effort:
            return (f"viscous friction at the URDF velocity {viscous} * {velocity} not in "
                    f"(0, 10 % of effort {effort}]")

    def electrical(m: Motor, effort, velocity):
        tau = m.inductance / m.resistance
        if not 1e-5 <= tau <= 1e-2:
            return f"electrical time constant L/R = {tau:.3g} s outside 10 us - 10 ms"

    return [
        ("peak_torque", peak_torque), ("speed", speed), ("no_load_speed", no_load_speed),
        ("peak_at_top_speed", peak_at_top_speed), ("currents", currents),
        ("efficiency", efficiency), ("rotor_inertia", rotor_inertia), ("friction", friction),
        ("electrical", electrical),
    ]


@pytest.mark.parametrize("name", ["ur5", "panda"])
@pytest.mark.parametrize("relation, check", _relations(), ids=[r for r, _ in _relations()])
def test_table_consistent_with_urdf(arms, name, relation, check):
    robot = arms[name]
    limits = urdf_limits(robot)
    failures = []
    for motor in robot.motors.motors:
        effort, velocity = limits[motor.joint]
        problem = check(motor, effort, velocity)
        if problem:
            failures.append(f"{name} {motor.joint}: {relation}: {problem}")
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_motors_hold_the_arm_at_typical_configurations(arms, name):
    robot = arms[name]
    configurations = {"zero": np.zeros(robot.dof), **TYPICAL[name]}
    failures = []
    for where, q in configurations.items():
        gravity = robot.gravity_torque(np.asarray(q, dtype=float))
        for motor, g in zip(robot.motors.motors, gravity, strict=True):
            current = hold_current(motor, g)
            if not current < motor.continuous_current:
                failures.append(f"{name} at {where}: {motor.joint} needs {current:.3f} A "
                                f"against gravity, continuous current {motor.continuous_current} A")
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_motors_hold_the_arm_at_random_configurations(arms, name):
    robot = arms[name]
    rng = np.random.default_rng(20070401)
    failures = []
    for q in rng.uniform(robot.lower, robot.upper, size=(20, robot.dof)):
        for motor, g in zip(robot.motors.motors, robot.gravity_torque(q), strict=True):
            current = hold_current(motor, g)
            if not current < motor.continuous_current:
                failures.append(f"{name} at q = {np.round(q, 3)}: {motor.joint} needs "
                                f"{current:.3f} A, continuous current {motor.continuous_current} A")
    assert not failures, "\n".join(failures)


# -- planning -----------------------------------------------------------------------------------

UR5_START = np.array([0.0, -1.4, 2.4, -1.57, -1.57, 0.0])
UR5_GOAL = np.array([0.5, -0.9, 1.9, -1.57, -1.57, 0.0])  # pan, lift and elbow by 0.5 rad


def constant_limit_duration(robot: emtraj.Robot, start, goal, n_configurations: int = 500):
    """T [s] of per-joint trapezoidal velocity profiles under constant limits, synchronised to the
    slowest joint: speed q̄̇_m/N, acceleration (K·Ī·N·η − max|G| − F_c − F_v·q̄̇) / max(M_jj),
    the worst cases over random configurations (M with the armature)."""
    rng = np.random.default_rng(0)
    data = robot.model.createData()
    inertia, gravity = np.zeros(robot.dof), np.zeros(robot.dof)
    for q in rng.uniform(robot.lower, robot.upper, size=(n_configurations, robot.dof)):
        config = dynamics.configuration_from_angles(robot.model, q)
        inertia = np.maximum(inertia, np.diag(pin.crba(robot.model, data, config)))
        gravity = np.maximum(gravity, np.abs(robot.gravity_torque(q)))
    m = robot.motor_parameters
    speed = m.max_motor_speed / m.gear_ratio
    torque = m.torque_constant * m.current_limit * m.gear_ratio * m.gear_efficiency
    accel = (torque - gravity - robot.coulomb_friction - robot.viscous_friction * speed) / inertia
    assert np.all(accel > 0)
    distance = np.abs(np.asarray(goal) - np.asarray(start))
    durations = np.where(distance > speed**2 / accel, distance / speed + speed / accel,
                         2 * np.sqrt(distance / accel))
    return float(durations.max())


def test_ur5_plan_six_joints(ur5_folded_plan):
    solution = ur5_folded_plan
    ur5 = solution.robot
    assert solution.audit.feasible, solution.audit.violations
    low, high = planner_for(ur5).duration_bounds
    assert low < solution.duration < high
    np.testing.assert_allclose(solution.start, UR5_START)
    np.testing.assert_allclose(solution.goal, UR5_GOAL)
    # Faster than the conservative constant-limit profile (which it should beat on this
    # torque-bound move with the arm folded: the real inertia is far below the worst case).
    t_const = constant_limit_duration(ur5, UR5_START, UR5_GOAL)
    assert solution.duration < t_const, (solution.duration, t_const)
    print(f"UR5 plan: T = {solution.duration:.3f} s (constant limits {t_const:.3f} s), "
          f"{solution.stats}")


# -- bad input ----------------------------------------------------------------------------------


def write_table(folder: pathlib.Path, data: dict) -> pathlib.Path:
    """Write a motor table (the subset of TOML the tables use) to folder/motors.toml."""
    folder.mkdir(parents=True, exist_ok=True)
    lines = []
    for key, value in data.get("robot", {}).items():
        lines += ["[robot]", f'{key} = "{value}"', ""]
    for joint, row in data["joints"].items():
        lines.append(f"[joints.{joint}]")
        lines += [f"{k} = {float(v)!r}" for k, v in row.items() if k != "amplifier"]
        lines.append(f"[joints.{joint}.amplifier]")
        lines += [f"{k} = {float(v)!r}" for k, v in row["amplifier"].items()]
        lines.append("")
    (folder / "motors.toml").write_text("\n".join(lines), encoding="utf-8")
    return folder


def ur5_table() -> dict:
    return tomllib.loads(UR5_TABLE.read_text(encoding="utf-8"))


def test_ur5_placeholder_transmissions_give_way_to_the_table_silently(ur5_loaded):
    robot, caught = ur5_loaded
    transmissions = urdf_gear_ratios(ET.parse(robot.urdf_path).getroot())
    assert transmissions == {joint: 1.0 for joint in robot.joint_names}, (
        "the example-robot-data UR5 URDF was expected to carry mechanicalReduction 1 for every "
        "joint")
    # A reduction of exactly 1 is the ROS placeholder: the table's 101 wins with no warning.
    messages = [str(w.message) for w in caught if issubclass(w.category, UserWarning)]
    assert not [m for m in messages if "mechanicalReduction" in m], messages
    for joint in robot.joint_names:
        assert robot.motors[joint].gear_ratio == 101.0


def test_gear_ratio_disagreeing_with_a_transmission_warns_and_the_table_wins(tmp_path):
    table = ur5_table()
    del table["robot"]  # the folder's robot.urdf is the URDF (both would be refused)
    folder = write_table(tmp_path / "ur5_n50", table)
    text = emtraj.load_robot(ROBOTS / "ur5").urdf_path.read_text(encoding="utf-8")
    pan = text.index('<actuator name="shoulder_pan_motor">')
    text = text[:pan] + text[pan:].replace(
        "<mechanicalReduction>1</mechanicalReduction>",
        "<mechanicalReduction>50</mechanicalReduction>", 1)
    (folder / "robot.urdf").write_text(text, encoding="utf-8")
    with pytest.warns(UserWarning, match=r"'shoulder_pan_joint'.*gear_ratio 101\.0.*"
                                         r"mechanicalReduction 50\.0") as record:
        robot = emtraj.load_robot(folder)
    assert len([w for w in record if "mechanicalReduction" in str(w.message)]) == 1
    assert robot.motors["shoulder_pan_joint"].gear_ratio == 101.0
    iv = robot.model.joints[robot.model.getJointId("shoulder_pan_joint")].idx_v
    assert robot.model.armature[iv] == pytest.approx(5.0e-5 * 101.0**2)


def test_table_missing_an_actuated_joint_is_an_error(tmp_path):
    data = ur5_table()
    del data["joints"]["elbow_joint"]
    folder = write_table(tmp_path / "ur5_no_elbow", data)
    with pytest.raises(emtraj.MotorTableError, match=r"joint 'elbow_joint'") as caught:
        emtraj.load_robot(folder)
    assert caught.value.joint == "elbow_joint"


def test_goal_the_shoulder_cannot_hold_fails_before_solving(tmp_path, monkeypatch):
    data = ur5_table()
    data["joints"]["shoulder_lift_joint"]["continuous_current"] = 0.5
    robot = emtraj.load_robot(write_table(tmp_path / "ur5_weak_shoulder", data))
    start = np.array([0.0, -math.pi / 2, 0.0, -math.pi / 2, 0.0, 0.0])  # upright: no load
    goal = np.array([0.0, -0.2, 0.0, -1.57, 0.0, 0.0])  # stretched out: the shoulder holds it
    motor = robot.motors["shoulder_lift_joint"]
    assert hold_current(motor, robot.gravity_torque(start)[1]) < 0.5
    needed = hold_current(motor, robot.gravity_torque(goal)[1])
    assert needed > 5.0

    def no_solving(*args, **kwargs):
        raise AssertionError("the planner started solving before checking the static hold")

    monkeypatch.setattr(emtraj.Planner, "problem", no_solving)  # every NLP is built through it
    with pytest.raises(emtraj.StaticHoldError) as caught:
        emtraj.plan(robot, start, goal, mu=1.0, spline="quintic", segments=3)
    message = str(caught.value)
    assert caught.value.joint == "shoulder_lift_joint"
    assert "goal" in message and "'shoulder_lift_joint'" in message
    assert f"{needed:.3f} A" in message and "0.500 A" in message, message
    assert abs(caught.value.current) == pytest.approx(needed, rel=1e-9)
