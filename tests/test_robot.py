"""emtraj.model.robot: loading URDFs and motor tables, joint kinds and limits, gear ratios,
friction,
the joint torque of eq. (5), and the error raised for every kind of bad input."""

from __future__ import annotations

import json
import math
import pathlib
import tomllib
import warnings

import numpy as np
import pinocchio
import pytest
from robots_erd import erd_urdf

from emtraj.errors import (
    EmtrajError,
    MotorTableError,
    RobotDescriptionError,
    UnsupportedJointError,
)
from emtraj.model.motors import MotorTable, load_motor_table
from emtraj.model.robot import DEFAULT_FRICTION_SMOOTHING, load_robot

TESTS = pathlib.Path(__file__).resolve().parent
SCARA_DIR = TESTS.parent / "robots" / "scara_irccyn"
SCARA_URDF = SCARA_DIR / "robot.urdf"
SCARA_TABLE = SCARA_DIR / "motors.toml"
MIXED_URDF = TESTS / "data" / "mixed_joints.urdf"

# joint_torque against pinocchio.rnea + friction: both evaluate the same recursion in double
# precision in different orders (see test_dynamics.RNEA_RTOL), and the friction is two products.
TORQUE_RTOL = 1e-9

MIXED_KINDS = {
    "rail": "prismatic",
    "turntable": "continuous",
    "shoulder": "revolute",
    "finger": "revolute",
    "telescope": "prismatic",
    "wrist": "revolute",
    "spinner": "continuous",
    "lift": "prismatic",
    "roll": "revolute",
}
# <limit lower upper> of the bounded joints, and <dynamics friction damping> (0 where absent).
MIXED_LIMITS = {
    "rail": (-0.3, 0.4), "shoulder": (-2.0, 2.1), "finger": (-0.5, 1.2), "telescope": (0.0, 0.2),
    "wrist": (-1.5, 1.5), "lift": (-0.1, 0.15), "roll": (-3.0, 3.0),
}
MIXED_URDF_FRICTION = [1.5, 0.2, 0.8, 0.05, 0.0, 0.0, 0.0, 2.0, 0.0]
MIXED_URDF_DAMPING = [2.0, 0.1, 0.5, 0.01, 5.0, 0.0, 0.0, 3.0, 0.0]


# -- writing test inputs -------------------------------------------------------------------------


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    return repr(value)


def _toml(table: dict) -> str:
    """A motor table dictionary as TOML (just what motor tables use: sections and scalars)."""
    lines = []
    for section, body in table.items():
        if section != "joints":
            lines.append(f"[{section}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in body.items()]
            continue
        for joint, row in body.items():
            lines.append(f"[joints.{joint}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in row.items() if k != "amplifier"]
            if "amplifier" in row:
                lines.append(f"[joints.{joint}.amplifier]")
                lines += [f"{k} = {_toml_value(v)}" for k, v in row["amplifier"].items()]
    return "\n".join(lines) + "\n"


def _scara_table() -> dict:
    return tomllib.loads(SCARA_TABLE.read_text())


def _motor_row(gear_ratio: float | None, rotor_inertia: float, **extra) -> dict:
    row = {
        "rotor_inertia": rotor_inertia,
        "resistance": 1.2,
        "inductance": 0.003,
        "torque_constant": 0.05,
        "peak_current": 20.0,
        "continuous_current": 5.0,
        "max_motor_speed": 600.0,
        "amplifier": {
            "max_current": 15.0, "max_voltage": 48.0, "nominal_voltage": 48.0,
            "max_current_rate": 5e4,
        },
    }
    if gear_ratio is not None:
        row["gear_ratio"] = gear_ratio
    row.update(extra)
    return row


# Gear ratios and rotor inertias for mixed_joints, and the table's friction for some joints.
MIXED_GEARS = {
    "rail": 40.0, "turntable": 80.0, "shoulder": 100.0, "finger": 30.0, "telescope": 20.0,
    "wrist": 50.0, "spinner": 10.0, "lift": 25.0, "roll": 60.0,
}
MIXED_ROTOR_INERTIA = {name: 1e-5 * (k + 1) for k, name in enumerate(MIXED_GEARS)}
MIXED_TABLE_FRICTION = {"shoulder": (0.3, 0.25), "wrist": (0.4, 0.05), "roll": (0.0, 0.02)}


def _mixed_table(omit_gear: tuple[str, ...] = (), gears: dict | None = None) -> dict:
    gears = {**MIXED_GEARS, **(gears or {})}
    joints = {}
    for name in MIXED_GEARS:
        extra = {}
        if name in MIXED_TABLE_FRICTION:
            fc, fv = MIXED_TABLE_FRICTION[name]
            extra = {"coulomb_friction": fc, "viscous_friction": fv}
        gear = None if name in omit_gear else gears[name]
        joints[name] = _motor_row(gear, MIXED_ROTOR_INERTIA[name], **extra)
    return {"joints": joints}


def _write(tmp_path: pathlib.Path, name: str, text: str) -> pathlib.Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _configuration(model: pinocchio.Model, theta: np.ndarray) -> np.ndarray:
    """Pinocchio configuration from one angle per joint: (cos, sin) for continuous joints."""
    q = np.zeros(model.nq)
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        t = theta[joint.idx_v]
        q[joint.idx_q: joint.idx_q + joint.nq] = (math.cos(t), math.sin(t)) if joint.nq == 2 else t
    return q


# -- loading ------------------------------------------------------------------------------------


def test_load_from_folder():
    robot = load_robot(SCARA_DIR)
    case = "scara folder"
    assert robot.urdf_path == SCARA_URDF.resolve(), case
    assert robot.source == str(SCARA_DIR), case
    assert robot.name == "scara_irccyn", case
    assert robot.joint_names == ("joint1", "joint2") and robot.dof == 2, case
    assert robot.motors is not None and robot.motors.joints == ("joint1", "joint2"), case
    assert pathlib.Path(robot.motors.source) == SCARA_TABLE, case
    assert robot.friction_smoothing == DEFAULT_FRICTION_SMOOTHING, case


def test_load_from_urdf_path_without_motors():
    robot = load_robot(SCARA_URDF)
    case = "scara .urdf without motors"
    assert robot.motors is None, case
    assert robot.joint_names == ("joint1", "joint2"), case
    with pytest.raises(MotorTableError, match="without a motor table") as excinfo:
        _ = robot.motor_parameters
    assert str(SCARA_URDF) in str(excinfo.value), case
    # Without a table, friction comes from the URDF's <dynamics>; the armature stays 0.
    assert robot.coulomb_friction.tolist() == [0.62, 0.17], case
    assert robot.viscous_friction.tolist() == [0.07, 0.013], case
    assert np.all(robot.model.armature == 0), case


@pytest.mark.parametrize("as_object", [False, True], ids=["path", "MotorTable"])
def test_load_with_motors_argument(as_object):
    motors = load_motor_table(SCARA_TABLE) if as_object else SCARA_TABLE
    robot = load_robot(SCARA_URDF, motors=motors)
    folder = load_robot(SCARA_DIR)
    case = f"scara urdf + motors={type(motors).__name__}"
    assert isinstance(robot.motors, MotorTable), case
    for name in folder.motor_parameters.names():
        assert np.array_equal(
            getattr(robot.motor_parameters, name), getattr(folder.motor_parameters, name)
        ), f"{case}: {name}"


def test_motors_argument_overrides_folder_table(tmp_path):
    table = _scara_table()
    table["joints"]["joint1"]["resistance"] = 3.0
    path = _write(tmp_path, "other.toml", _toml(table))
    robot = load_robot(SCARA_DIR, motors=path)
    assert robot.motor_parameters.resistance.tolist() == [3.0, 2.8], "scara folder + motors="


def test_folder_whose_table_names_the_urdf(tmp_path):
    """A folder with only motors.toml, whose [robot] urdf names an example-robot-data URDF."""
    model = pinocchio.buildModelFromUrdf(str(erd_urdf("ur5_robot.urdf")))
    names = [model.names[i] for i in range(1, model.njoints)]
    # No gear_ratio in the table: ur5_robot.urdf's <transmission>s give mechanicalReduction 1.
    table = {"robot": {"urdf": "example-robot-data:ur5"},
             "joints": {name: _motor_row(None, 1e-4) for name in names}}
    _write(tmp_path, "motors.toml", _toml(table))
    robot = load_robot(tmp_path)
    case = "folder naming example-robot-data:ur5"
    assert robot.urdf_path == erd_urdf("ur5_robot.urdf"), case
    assert robot.joint_names == tuple(names), case
    assert robot.motor_parameters.gear_ratio.tolist() == [1.0] * 6, case
    np.testing.assert_allclose(robot.model.armature, 1e-4, rtol=1e-15, err_msg=case)


@pytest.mark.parametrize(
    "name, filename", [("ur5", "ur5_robot.urdf"), ("panda", "panda.urdf")], ids=["ur5", "panda"]
)
def test_load_example_robot_data(name, filename):
    robot = load_robot(f"example-robot-data:{name}")
    # with <mimic> joints as Pinocchio's JointModelMimic: the Panda's second finger follows the
    # first and is not planned (nv = 8)
    model = pinocchio.buildModelFromUrdf(str(erd_urdf(filename)), mimic=True)
    case = f"example-robot-data:{name}"
    assert robot.urdf_path == erd_urdf(filename), case
    assert robot.joint_names == tuple(n for i, n in enumerate(model.names)
                                      if i > 0 and model.joints[i].nv > 0), case
    assert robot.dof == model.nv, case
    assert robot.motors is None, case


def test_unknown_example_robot_data_name_lists_the_names():
    with pytest.raises(RobotDescriptionError) as excinfo:
        load_robot("example-robot-data:nonexistent")
    message = str(excinfo.value)
    assert message.startswith("example-robot-data:nonexistent: "), message
    for shipped in ("ur5_robot", "panda", "double_pendulum"):
        assert shipped in message, f"example-robot-data:nonexistent: {shipped} not listed"


def test_friction_smoothing_must_be_positive():
    for epsilon in (0.0, -0.1):
        with pytest.raises(ValueError, match="friction smoothing"):
            load_robot(SCARA_DIR, friction_smoothing=epsilon)
    assert load_robot(SCARA_DIR, friction_smoothing=0.2).friction_smoothing == 0.2, "eps = 0.2"


# -- mixed_joints: joint kinds, limits, friction ------------------------------------------------


def test_mixed_joint_kinds_and_limits():
    robot = load_robot(MIXED_URDF)
    case = "mixed_joints"
    assert dict(zip(robot.joint_names, robot.joint_kinds, strict=True)) == MIXED_KINDS, case
    for i, name in enumerate(robot.joint_names):
        if MIXED_KINDS[name] == "continuous":
            # Not Pinocchio's +-1.01 bounds on the (cos, sin) entries of the configuration.
            assert (robot.lower[i], robot.upper[i]) == (-math.inf, math.inf), f"{case}: {name}"
        else:
            assert (robot.lower[i], robot.upper[i]) == MIXED_LIMITS[name], f"{case}: {name}"
    assert not robot.lower.flags.writeable and not robot.upper.flags.writeable, case


def test_mixed_friction_from_urdf_dynamics():
    robot = load_robot(MIXED_URDF)
    assert robot.coulomb_friction.tolist() == MIXED_URDF_FRICTION, "mixed_joints: friction"
    assert robot.viscous_friction.tolist() == MIXED_URDF_DAMPING, "mixed_joints: damping"


def test_table_friction_overrides_urdf_joint_by_joint(tmp_path):
    table = _write(tmp_path, "motors.toml", _toml(_mixed_table()))
    robot = load_robot(MIXED_URDF, motors=table)
    coulomb, viscous = list(MIXED_URDF_FRICTION), list(MIXED_URDF_DAMPING)
    for name, (fc, fv) in MIXED_TABLE_FRICTION.items():
        i = robot.joint_names.index(name)
        coulomb[i], viscous[i] = fc, fv
    assert robot.coulomb_friction.tolist() == coulomb, "mixed_joints + table: friction"
    assert robot.viscous_friction.tolist() == viscous, "mixed_joints + table: damping"


# -- gear ratios and armature ---------------------------------------------------------------------

# rail: ROS 1 layout <actuator><mechanicalReduction>; shoulder: the older layout with
# <mechanicalReduction> directly under <transmission>; finger: ROS 1 layout, 30 (the table says 25).
TRANSMISSIONS = """
  <transmission name="rail_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="rail"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="rail_motor"><mechanicalReduction>40</mechanicalReduction></actuator>
  </transmission>
  <transmission name="shoulder_trans" type="pr2_mechanism_model/SimpleTransmission">
    <joint name="shoulder"/>
    <actuator name="shoulder_motor"/>
    <mechanicalReduction>100</mechanicalReduction>
  </transmission>
  <transmission name="finger_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="finger"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="finger_motor"><mechanicalReduction>30</mechanicalReduction></actuator>
  </transmission>
</robot>"""


def _mixed_with_transmissions(tmp_path) -> pathlib.Path:
    text = MIXED_URDF.read_text().replace("</robot>", TRANSMISSIONS)
    return _write(tmp_path, "mixed_transmissions.urdf", text)


def test_gear_ratio_from_urdf_transmission(tmp_path):
    urdf = _mixed_with_transmissions(tmp_path)
    table = _write(tmp_path, "motors.toml", _toml(_mixed_table(omit_gear=("rail", "shoulder"))))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the table agrees with the URDF on finger: no warning
        robot = load_robot(urdf, motors=table)
    case = "mixed_joints + transmissions, table without rail/shoulder gear_ratio"
    gears = dict(zip(robot.joint_names, robot.motor_parameters.gear_ratio, strict=True))
    assert gears == MIXED_GEARS, case
    for name in robot.joint_names:
        idx_v = robot.model.joints[robot.model.getJointId(name)].idx_v
        expected = MIXED_ROTOR_INERTIA[name] * MIXED_GEARS[name] ** 2  # J_m N^2 (eq. 5)
        assert robot.model.armature[idx_v] == pytest.approx(expected, rel=1e-15), f"{case}: {name}"
        assert robot.motors[name].reflected_inertia == pytest.approx(expected, rel=1e-15), case


def test_table_gear_ratio_wins_over_transmission_with_warning(tmp_path):
    urdf = _mixed_with_transmissions(tmp_path)
    table = _write(tmp_path, "motors.toml", _toml(_mixed_table(gears={"finger": 25.0})))
    with pytest.warns(UserWarning) as record:
        robot = load_robot(urdf, motors=table)
    messages = [str(w.message) for w in record if issubclass(w.category, UserWarning)]
    case = "mixed_joints: finger table 25 vs URDF 30"
    assert len(messages) == 1, f"{case}: {messages}"
    assert "'finger'" in messages[0] and "25.0" in messages[0] and "30.0" in messages[0], case
    assert str(table) in messages[0], case
    assert robot.motors["finger"].gear_ratio == 25.0, case
    idx_v = robot.model.joints[robot.model.getJointId("finger")].idx_v
    assert robot.model.armature[idx_v] == pytest.approx(MIXED_ROTOR_INERTIA["finger"] * 625), case


def test_gear_ratio_missing_everywhere(tmp_path):
    table = _write(tmp_path, "motors.toml", _toml(_mixed_table(omit_gear=("telescope",))))
    with pytest.raises(MotorTableError) as excinfo:
        load_robot(MIXED_URDF, motors=table)
    assert str(excinfo.value).startswith(f"{table}: joint 'telescope': field 'gear_ratio': "), (
        f"mixed_joints without telescope gear ratio: {excinfo.value}"
    )


# -- joint torque of eq. (5) -----------------------------------------------------------------------


def _expected_joint_torque(robot, theta, qd, qdd, coulomb, viscous, armature):
    """pinocchio.rnea on a fresh model with the armature set by hand, plus friction (eq. 5)."""
    model = pinocchio.buildModelFromUrdf(str(robot.urdf_path))
    model.armature[:] = armature
    data = model.createData()
    tau = pinocchio.rnea(model, data, _configuration(model, theta), qd, qdd)
    return tau + coulomb * np.tanh(qd / robot.friction_smoothing) + viscous * qd


def test_joint_torque_is_rnea_plus_friction(tmp_path):
    table = _write(tmp_path, "motors.toml", _toml(_mixed_table()))
    robot = load_robot(MIXED_URDF, motors=table, friction_smoothing=0.1)
    names = robot.joint_names
    armature = np.array([MIXED_ROTOR_INERTIA[n] * MIXED_GEARS[n] ** 2 for n in names])
    coulomb, viscous = np.array(MIXED_URDF_FRICTION), np.array(MIXED_URDF_DAMPING)
    for name, (fc, fv) in MIXED_TABLE_FRICTION.items():
        coulomb[names.index(name)], viscous[names.index(name)] = fc, fv
    rng = np.random.default_rng(11)
    n, samples = robot.dof, 8
    lower = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
    upper = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
    theta = rng.uniform(lower, upper, (samples, n))
    qd = rng.uniform(-0.3, 0.3, (samples, n))  # includes the steep part of tanh(qd / 0.1)
    qdd = rng.uniform(-2.0, 2.0, (samples, n))
    expected = np.array([
        _expected_joint_torque(robot, *x, coulomb, viscous, armature)
        for x in zip(theta, qd, qdd, strict=True)
    ])
    batch = robot.joint_torque(theta, qd, qdd)
    assert batch.shape == (samples, n), "mixed_joints: 2-D joint_torque shape"
    scale = np.max(np.abs(expected))
    np.testing.assert_allclose(
        batch, expected, rtol=0, atol=TORQUE_RTOL * scale, err_msg="mixed_joints: 2-D joint_torque"
    )
    for k in range(samples):
        single = robot.joint_torque(theta[k], qd[k], qdd[k])
        assert single.shape == (n,), "mixed_joints: 1-D joint_torque shape"
        np.testing.assert_allclose(
            single, expected[k], rtol=0, atol=TORQUE_RTOL * scale,
            err_msg=f"mixed_joints: 1-D joint_torque, sample {k}",
        )
    # The armature must matter at these accelerations, or the check above would not test it.
    no_armature = _expected_joint_torque(robot, theta[0], qd[0], qdd[0], coulomb, viscous, 0.0)
    assert np.max(np.abs(no_armature - expected[0])) > 1e-3, "mixed_joints: armature too small"


# -- bad input -----------------------------------------------------------------------------------


def _assert_stderr_quiet(capfd, case):
    err = capfd.readouterr().err
    assert not [line for line in err.splitlines() if "error" in line.lower()], (
        f"{case}: stderr has {err!r}"
    )


def _scara_urdf_with(old: str, new: str) -> str:
    text = SCARA_URDF.read_text()
    assert text.count(old) >= 1, old
    return text.replace(old, new, 1)


JOINT2_LIMIT = (
    '<limit lower="-3.141592653589793" upper="3.141592653589793" velocity="21.0" effort="6.9462"/>'
)

# (id, URDF text, exception type, the fragments the message must hold after "<urdf path>: ").
BAD_URDFS = [
    ("not_xml", "this is <not xml", RobotDescriptionError, ["not well-formed XML"]),
    ("not_urdf", '<?xml version="1.0"?><sdf version="1.6"><model name="m"/></sdf>',
     RobotDescriptionError, ["root element is <sdf>", "expected <robot>"]),
    ("missing_parent_link", _scara_urdf_with('<parent link="link1"/>', '<parent link="ghost"/>'),
     RobotDescriptionError, ["joint 'joint2'", "<parent link='ghost'>", "names no <link>"]),
    ("missing_child_link", _scara_urdf_with('<child link="link2"/>', '<child link="ghost"/>'),
     RobotDescriptionError, ["joint 'joint2'", "<child link='ghost'>"]),
    ("no_limit", _scara_urdf_with(JOINT2_LIMIT, ""),
     RobotDescriptionError, ["joint 'joint2'", "<limit lower upper velocity effort>"]),
    ("inverted_limit", _scara_urdf_with('upper="3.141592653589793" velocity="21.0"',
                                        'upper="-3.5" velocity="21.0"'),
     RobotDescriptionError, ["joint 'joint2'", "<limit> lower=-3.14159 > upper=-3.5",
                             "expected lower <= upper"]),
    ("unknown_joint_type", _scara_urdf_with('name="joint2" type="revolute"',
                                            'name="joint2" type="hinge"'),
     RobotDescriptionError, ["joint 'joint2'", "type 'hinge'"]),
    ("duplicate_link", _scara_urdf_with('<link name="tool"/>', '<link name="link1"/>'),
     RobotDescriptionError, ["two <link>s are named 'link1'"]),
    ("duplicate_joint", _scara_urdf_with('name="tool_joint"', 'name="joint2"'),
     RobotDescriptionError, ["two <joint>s are named 'joint2'"]),
    ("zero_axis", _scara_urdf_with('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>'),
     RobotDescriptionError, ["joint 'joint1'", "<axis xyz>", "not all zero"]),
    ("short_axis", _scara_urdf_with('<axis xyz="0 0 1"/>', '<axis xyz="0 0"/>'),
     RobotDescriptionError, ["joint 'joint1'", "<axis> xyz=\"0 0\": expected three numbers"]),
    ("negative_mass", _scara_urdf_with('<mass value="2.0"/>', '<mass value="-2.0"/>'),
     RobotDescriptionError, ["link 'link2'", "<mass value=\"-2\">: expected a mass >= 0 kg"]),
    # This one passes emtraj's text checks and fails in urdfdom, which prints "Error: ..." on
    # stderr; the loader captures that and quotes it in its own message.
    ("two_root_links",
     _scara_urdf_with('<link name="tool"/>', '<link name="tool"/><link name="orphan"/>'),
     RobotDescriptionError, ["urdfdom) says:", "Two root links", "[orphan]"]),
    ("bad_number", _scara_urdf_with('<mass value="2.0"/>', '<mass value="two"/>'),
     RobotDescriptionError, ["link 'link2'", "<mass> value=\"two\" is not a number"]),
    ("floating", _scara_urdf_with('name="joint2" type="revolute"', 'name="joint2" type="floating"'),
     UnsupportedJointError, ["joint 'joint2'", "FreeFlyer"]),
    ("planar", _scara_urdf_with('name="joint2" type="revolute"', 'name="joint2" type="planar"'),
     UnsupportedJointError, ["joint 'joint2'", "Planar"]),
    ("no_movable_joint", '<?xml version="1.0"?><robot name="r"><link name="a"/></robot>',
     RobotDescriptionError, ["no movable joint"]),
]


@pytest.mark.parametrize(
    "text, error, fragments", [c[1:] for c in BAD_URDFS], ids=[c[0] for c in BAD_URDFS]
)
def test_bad_urdf(tmp_path, capfd, text, error, fragments):
    urdf = _write(tmp_path, "robot.urdf", text)
    with pytest.raises(error) as excinfo:
        load_robot(urdf)
    message = str(excinfo.value)
    assert message.startswith(f"{urdf}: "), f"{urdf.name}: message {message!r} names no file"
    for fragment in fragments:
        assert fragment in message, f"{fragments}: {fragment!r} not in {message!r}"
    if error is UnsupportedJointError:
        assert excinfo.value.joint == "joint2", message
    _assert_stderr_quiet(capfd, message)


def test_urdfdom_stderr_is_silenced(tmp_path, capfd):
    """The premise of the stderr checks: urdfdom does print, when Pinocchio is called directly."""
    text = _scara_urdf_with('<link name="tool"/>', '<link name="tool"/><link name="orphan"/>')
    urdf = _write(tmp_path, "robot.urdf", text)
    with pytest.raises(ValueError):
        pinocchio.buildModelFromUrdf(str(urdf))
    assert "Error:" in capfd.readouterr().err, "two root links: urdfdom printed nothing"
    with pytest.raises(RobotDescriptionError, match="Two root links"):
        load_robot(urdf)
    assert capfd.readouterr().err == "", "two root links: load_robot let urdfdom print"


def test_missing_urdf(tmp_path, capfd):
    missing = tmp_path / "nope.urdf"
    with pytest.raises(RobotDescriptionError, match="no such file or folder") as excinfo:
        load_robot(missing)
    assert str(excinfo.value).startswith(f"{missing}: "), str(excinfo.value)
    # A folder whose motors.toml names a URDF that is not there.
    folder = tmp_path / "robot"
    folder.mkdir()
    table = _scara_table()
    table = {"robot": {"urdf": "gone.urdf"}, **table}
    _write(folder, "motors.toml", _toml(table))
    with pytest.raises(RobotDescriptionError, match="gone.urdf\": no such file") as excinfo:
        load_robot(folder)
    assert str(folder / "gone.urdf") in str(excinfo.value), str(excinfo.value)
    _assert_stderr_quiet(capfd, "missing URDF")


def _set(path: str, value):
    """A table edit: set (or, with value ..., delete) joints.<path>, path 'joint.field[.sub]'."""

    def edit(table):
        *keys, last = path.split(".")
        row = table["joints"]
        for key in keys:
            row = row[key]
        if value is ...:
            del row[last]
        else:
            row[last] = value

    return edit


# (id, edit, joint, field, fragment of the problem): the message must be exactly
# "<table path>: joint '<joint>': field '<field>': <problem>".
BAD_FIELDS = [
    ("missing_R", _set("joint1.resistance", ...), "joint1", "resistance", "missing"),
    ("missing_K", _set("joint2.torque_constant", ...), "joint2", "torque_constant", "missing"),
    ("missing_peak", _set("joint1.peak_current", ...), "joint1", "peak_current", "missing"),
    ("missing_continuous", _set("joint2.continuous_current", ...), "joint2",
     "continuous_current", "missing"),
    ("missing_speed", _set("joint1.max_motor_speed", ...), "joint1", "max_motor_speed", "missing"),
    ("missing_L", _set("joint1.inductance", ...), "joint1", "inductance", "missing"),
    ("missing_amp_voltage", _set("joint2.amplifier.max_voltage", ...), "joint2",
     "amplifier.max_voltage", "missing"),
    ("zero_R", _set("joint1.resistance", 0.0), "joint1", "resistance", "expected > 0"),
    ("negative_K", _set("joint2.torque_constant", -1.135), "joint2", "torque_constant",
     "expected > 0"),
    ("zero_peak", _set("joint1.peak_current", 0), "joint1", "peak_current", "expected > 0"),
    ("negative_continuous", _set("joint1.continuous_current", -1.0), "joint1",
     "continuous_current", "expected > 0"),
    ("zero_speed", _set("joint2.max_motor_speed", 0.0), "joint2", "max_motor_speed",
     "expected > 0"),
    ("zero_amp_current", _set("joint1.amplifier.max_current", 0.0), "joint1",
     "amplifier.max_current", "expected > 0"),
    ("negative_amp_voltage", _set("joint1.amplifier.max_voltage", -40.0), "joint1",
     "amplifier.max_voltage", "expected > 0"),
    ("zero_current_rate", _set("joint2.amplifier.max_current_rate", 0.0), "joint2",
     "amplifier.max_current_rate", "expected > 0"),
    ("zero_gear", _set("joint1.gear_ratio", 0.0), "joint1", "gear_ratio", "expected > 0"),
    ("negative_gear", _set("joint2.gear_ratio", -2.0), "joint2", "gear_ratio", "expected > 0"),
    ("negative_L", _set("joint1.inductance", -0.002), "joint1", "inductance", "expected >= 0"),
    ("negative_Jm", _set("joint2.rotor_inertia", -1e-4), "joint2", "rotor_inertia",
     "expected >= 0"),
    ("negative_friction", _set("joint1.coulomb_friction", -0.62), "joint1", "coulomb_friction",
     "expected >= 0"),
    ("string_R", _set("joint1.resistance", "1.63"), "joint1", "resistance",
     "got '1.63', expected a finite number"),
    ("bool_K", _set("joint1.torque_constant", True), "joint1", "torque_constant",
     "got True, expected a finite number"),
    ("nan_speed", _set("joint1.max_motor_speed", float("nan")), "joint1", "max_motor_speed",
     "expected a finite number"),
    ("typo", _set("joint1.resistence", 1.63), "joint1", "resistence", "unknown field"),
    ("amp_typo", _set("joint2.amplifier.max_volage", 17.18), "joint2", "amplifier.max_volage",
     "unknown field"),
    ("no_amplifier", _set("joint1.amplifier", ...), "joint1", "amplifier", "missing"),
    ("efficiency_above_1", _set("joint1.gear_efficiency", 1.2), "joint1", "gear_efficiency",
     "expected eta [-] in [0.001, 1]"),
]


@pytest.mark.parametrize(
    "edit, joint, field, problem", [c[1:] for c in BAD_FIELDS], ids=[c[0] for c in BAD_FIELDS]
)
def test_bad_motor_table_field(tmp_path, edit, joint, field, problem):
    table = _scara_table()
    edit(table)
    path = _write(tmp_path, "motors.toml", _toml(table))
    for load in (lambda: load_robot(SCARA_URDF, motors=path), lambda: load_motor_table(path)):
        with pytest.raises(MotorTableError) as excinfo:
            load()
        message = str(excinfo.value)
        prefix = f"{path}: joint '{joint}': field '{field}': "
        assert message.startswith(prefix), f"{field}: {message!r} does not start {prefix!r}"
        assert problem in message, f"{field}: {problem!r} not in {message!r}"
        assert (excinfo.value.source, excinfo.value.joint, excinfo.value.field) == (
            str(path), joint, field), message


def test_table_naming_a_joint_the_urdf_lacks(tmp_path):
    table = _scara_table()
    table["joints"]["joint3"] = table["joints"]["joint2"]
    path = _write(tmp_path, "motors.toml", _toml(table))
    with pytest.raises(MotorTableError) as excinfo:
        load_robot(SCARA_URDF, motors=path)
    message = str(excinfo.value)
    assert message.startswith(f"{path}: joint 'joint3': "), message
    assert str(SCARA_URDF) in message and "joint1, joint2" in message, message


def test_table_naming_a_fixed_joint(tmp_path):
    table = _scara_table()
    table["joints"]["tool_joint"] = table["joints"]["joint2"]
    path = _write(tmp_path, "motors.toml", _toml(table))
    with pytest.raises(MotorTableError, match="no such movable joint") as excinfo:
        load_robot(SCARA_URDF, motors=path)
    assert str(excinfo.value).startswith(f"{path}: joint 'tool_joint': "), str(excinfo.value)


def test_urdf_joint_without_motor_entry(tmp_path):
    table = _scara_table()
    del table["joints"]["joint2"]
    path = _write(tmp_path, "motors.toml", _toml(table))
    with pytest.raises(MotorTableError) as excinfo:
        load_robot(SCARA_URDF, motors=path)
    message = str(excinfo.value)
    assert message.startswith(f"{path}: joint 'joint2': "), message
    assert "no motor entry" in message and "[joints.joint2]" in message, message


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("[joints.joint1\nresistance = ", "not valid TOML"),
        ("resistance = 1.0\n", "field 'joints'"),
        ("[joints]\n", "field 'joints'"),
        ("[motors.joint1]\nresistance = 1.0\n[joints.joint1]\nresistance = 1.0\n",
         "field 'motors': unknown section"),
    ],
    ids=["invalid_toml", "no_joints", "empty_joints", "unknown_section"],
)
def test_bad_motor_table_file(tmp_path, text, fragment):
    path = _write(tmp_path, "motors.toml", text)
    with pytest.raises(MotorTableError) as excinfo:
        load_robot(SCARA_URDF, motors=path)
    message = str(excinfo.value)
    assert message.startswith(f"{path}: "), message
    assert fragment in message, f"{fragment!r} not in {message!r}"


def test_bad_motor_table_in_folder(tmp_path):
    """The folder's own motors.toml is checked too, and named in the message."""
    _write(tmp_path, "robot.urdf", SCARA_URDF.read_text())
    table = _scara_table()
    del table["joints"]["joint2"]["resistance"]
    path = _write(tmp_path, "motors.toml", _toml(table))
    with pytest.raises(MotorTableError) as excinfo:
        load_robot(tmp_path)
    assert str(excinfo.value).startswith(f"{path}: joint 'joint2': field 'resistance': "), (
        str(excinfo.value)
    )


def test_every_error_is_an_emtraj_error():
    for error in (MotorTableError, RobotDescriptionError, UnsupportedJointError):
        assert issubclass(error, EmtrajError), error.__name__
    assert issubclass(UnsupportedJointError, RobotDescriptionError), "UnsupportedJointError"
