"""emtraj.drives.drafting and `emtraj motors init`: a drafted motor table that satisfies the sizing
rules
it states, plans, and bad input that is refused in one line with nothing written.
"""

from __future__ import annotations

import math
import pathlib
import tomllib

import pytest

import emtraj
from emtraj.cli import main
from emtraj.drives.drafting import (
    DRAFT_HOLD_MARGIN,
    FAMILIES,
    INERTIA_EXPONENT,
    INERTIA_REFERENCE,
    STS3215,
    DraftError,
    draft_motor_table,
    parse_joint_values,
)
from emtraj.drives.sizing import sizing_report
from emtraj.model.motors import load_motor_table

ROBOTS = pathlib.Path(__file__).resolve().parent.parent / "robots"
SCARA_URDF = ROBOTS / "scara_irccyn" / "robot.urdf"
#: Rounding of the drafted figures to 4 significant digits, compounded over a product of four.
ROUNDING = 3e-3

NO_LIMITS_URDF = """<?xml version="1.0"?>
<robot name="bare">
  <link name="base"/>
  <link name="arm"><inertial><mass value="1"/><origin xyz="0.2 0 0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="hand"><inertial><mass value="0.5"/><origin xyz="0.1 0 0"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="shoulder" type="continuous"><parent link="base"/><child link="arm"/>
    <axis xyz="0 1 0"/></joint>
  <joint name="elbow" type="continuous"><parent link="arm"/><child link="hand"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 1 0"/></joint>
</robot>
"""


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def panda():
    return emtraj.load_robot("example-robot-data:panda")


@pytest.fixture(scope="module")
def panda_draft(panda):
    return draft_motor_table(panda, "example-robot-data:panda")


def test_drafted_harmonic_table_meets_its_sizing_rules(panda, panda_draft):
    drive = FAMILIES["harmonic"]
    assert panda_draft.table.joints == panda.joint_names
    for j, motor in enumerate(panda_draft.table.motors):
        u = motor.voltage_limit
        n, eta, k = motor.gear_ratio, motor.gear_efficiency, motor.torque_constant
        case = motor.joint
        assert k * motor.peak_current * n * eta == pytest.approx(panda.effort_limit[j],
                                                                 rel=ROUNDING), case
        assert motor.max_motor_speed / n == pytest.approx(panda.velocity_limit[j],
                                                          rel=ROUNDING), case
        assert u / k >= motor.max_motor_speed, case                      # back-EMF headroom
        assert motor.resistance * motor.peak_current + k * motor.max_motor_speed < u, case
        gravity = panda_draft.survey.worst_gravity[j]
        assert motor.continuous_joint_torque >= (DRAFT_HOLD_MARGIN - ROUNDING) * gravity, case
        assert motor.amplifier.max_current > motor.peak_current, case    # Ī_p binds
        assert motor.inductance / motor.resistance == pytest.approx(
            drive.time_constant if n < 1000 else 1e-4, rel=ROUNDING), case
    # The 5/3 law, from the continuous motor torque K·Ī_c, on an arm joint (not capped).
    m = panda_draft.table["panda_joint2"]
    law = INERTIA_REFERENCE[0] * (m.torque_constant * m.continuous_current
                                  / INERTIA_REFERENCE[1]) ** INERTIA_EXPONENT
    assert m.rotor_inertia == pytest.approx(law, rel=ROUNDING)
    assert m.gear_ratio == 100.0 and m.gear_efficiency == 0.8
    # The fingers: a 1 mm lead screw, N = 2π/0.001 m, motor at 0.2 m/s · N = 1257 rad/s.
    finger = panda_draft.table["panda_finger_joint1"]
    assert finger.gear_ratio == pytest.approx(2 * math.pi / 1e-3, rel=1e-4)
    assert finger.max_motor_speed <= 1256.7
    # The checker finds nothing to warn about in the draft.
    robot = emtraj.load_robot("example-robot-data:panda", motors=panda_draft.table)
    assert sizing_report(robot, survey=panda_draft.survey).warnings == ()


def test_the_text_is_the_table_marked_draft_with_a_rule_per_field(panda_draft):
    text = panda_draft.text
    assert text.startswith("# DRAFT motor table")
    assert "REPLACE EVERY VALUE WITH DATASHEET VALUES" in text
    assert "seeded (seed 0)" in text and "corners" in text
    data = tomllib.loads(text)
    assert data["robot"] == {"urdf": "example-robot-data:panda"}
    for line in text.splitlines():
        if " = " in line and not line.startswith(("#", "urdf")):
            assert "# " in line.split(" = ", 1)[1], line  # every field says its rule


def test_servo_family_is_the_sts3215_and_caps_placeholder_limits():
    so101 = emtraj.load_robot("example-robot-data:so101")
    draft = draft_motor_table(so101, "example-robot-data:so101", family="servo")
    m = draft.table["shoulder_lift"]
    assert m.gear_ratio == 345.0
    # K from the no-load speed, R from the stall current, at 12 V.
    assert m.torque_constant == pytest.approx(12.0 / (345 * STS3215.no_load_speed), rel=ROUNDING)
    assert m.peak_joint_torque == pytest.approx(30 * 0.0980665, rel=ROUNDING)   # 30 kg·cm
    assert m.voltage_limit / m.resistance == pytest.approx(m.peak_current, rel=ROUNDING)
    assert m.joint_speed_limit == pytest.approx(45 * 2 * math.pi / 60, rel=ROUNDING)  # 45 rpm
    assert m.reflected_inertia < 0.01  # kg·m², a small DC motor's rotor, not 1.19
    assert any("stall torque" in note for note in draft.notes)
    assert "drafted at the stall torque" in draft.text
    robot = emtraj.load_robot("example-robot-data:so101", motors=draft.table)
    figures = {w.figure for w in sizing_report(robot, survey=draft.survey).warnings}
    assert figures == {"placeholder_limits"}


def test_direct_family_overrides_and_parse_joint_values(panda):
    draft = draft_motor_table(panda, "x", family="direct", voltage=96.0,
                              effort={"panda_joint1": 40.0})
    m = draft.table["panda_joint1"]
    assert m.gear_ratio == 1.0 and m.voltage_limit == 96.0
    assert m.peak_joint_torque == pytest.approx(40.0, rel=ROUNDING)
    assert "effort from --effort" in draft.text
    assert draft_motor_table(panda, "x", gear_ratio=160.0).table["panda_joint3"].gear_ratio == 160
    names = ("a", "b")
    assert parse_joint_values("a=1.5, b=2", "--effort", names) == {"a": 1.5, "b": 2.0}
    assert parse_joint_values("*=3", "--velocity", names) == {"a": 3.0, "b": 3.0}
    with pytest.raises(DraftError, match="joint 'a' is given twice"):
        parse_joint_values("a=1,a=2", "--effort", names)


def test_motors_init_then_check_then_plan(capsys, tmp_path):
    folder = tmp_path / "scara"
    code, out, err = run(capsys, "motors", "init", SCARA_URDF, "--out", folder)
    assert code == 0, err
    assert f"wrote {folder / 'motors.toml'}" in out
    data = tomllib.loads((folder / "motors.toml").read_text())
    assert (folder / data["robot"]["urdf"]).resolve() == SCARA_URDF.resolve()
    code, out, err = run(capsys, "check", folder, "--strict")
    assert code == 0, out + err
    assert "sizing: no warnings" in out
    code, out, err = run(capsys, "plan", folder, "--start", "0,30deg", "--goal", "45deg,0",
                         "--segments", "3", "--quiet")
    assert code == 0, err
    assert "feasible" in out and "INFEASIBLE" not in out
    # Never clobbered without --force; replaced with it (atomically, no temporary left).
    before = (folder / "motors.toml").read_text()
    code, _, err = run(capsys, "motors", "init", SCARA_URDF, "--out", folder, "--family",
                       "direct")
    assert code == 2 and "exists; pass --force" in err
    assert (folder / "motors.toml").read_text() == before
    assert run(capsys, "motors", "init", SCARA_URDF, "--out", folder, "--family", "direct",
               "--force")[0] == 0
    assert load_motor_table(folder / "motors.toml")["joint1"].gear_ratio == 1.0
    assert sorted(p.name for p in folder.iterdir()) == ["motors.toml"]


@pytest.mark.parametrize(("flags", "expected"), [
    (["--effort", "joint1"], "--effort: 'joint1' is not JOINT=VALUE"),
    (["--effort", "joint1=strong"], "--effort: 'strong' for joint 'joint1' is not a number"),
    (["--velocity", "joint9=3"], "--velocity: the robot has no joint 'joint9'; its joints are"),
    (["--velocity", "joint2=-3"], "--velocity: -3 for joint 'joint2': expected a finite value"),
    (["--family", "pneumatic"], "--family pneumatic: unknown drive family; the families are "
                                "harmonic, direct, servo"),
    (["--gear-ratio", "0"], "--gear-ratio 0.0: expected a finite value > 0"),
    (["--gear-ratio", "-100"], "--gear-ratio -100.0: expected a finite value > 0"),
    (["--voltage", "0"], "--voltage 0.0: expected a finite value > 0"),
])
def test_bad_flags_one_line_exit_2_nothing_written(capsys, tmp_path, flags, expected):
    folder = tmp_path / "out"
    code, out, err = run(capsys, "motors", "init", SCARA_URDF, "--out", folder, *flags)
    assert code == 2
    assert err.startswith("emtraj: error: ") and err.count("\n") == 1, err
    assert expected in err, err
    assert not folder.exists()


def test_urdf_without_limits_names_the_joints_and_the_flags(capsys, tmp_path):
    urdf = tmp_path / "bare.urdf"
    urdf.write_text(NO_LIMITS_URDF)
    folder = tmp_path / "out"
    code, _, err = run(capsys, "motors", "init", urdf, "--out", folder)
    assert code == 2 and err.count("\n") == 1
    assert "joints shoulder, elbow have no URDF effort limit" in err
    assert "--effort shoulder=VALUE,elbow=VALUE" in err
    assert not folder.exists()
    code, _, err = run(capsys, "motors", "init", urdf, "--out", folder, "--effort", "*=20")
    assert code == 2 and "no URDF velocity limit" in err and "--velocity shoulder=VALUE" in err
    code, out, err = run(capsys, "motors", "init", urdf, "--out", folder, "--effort", "*=20",
                         "--velocity", "shoulder=2,elbow=3")
    assert code == 0, err
    table = load_motor_table(folder / "motors.toml")
    assert table["elbow"].joint_speed_limit == pytest.approx(3.0, rel=ROUNDING)


def test_example_robot_data_names_resolve_to_a_urdf_that_describes_a_robot():
    # ur3.urdf is an empty <robot> (no link); ur3_robot.urdf is the arm.
    ur3 = emtraj.load_robot("example-robot-data:ur3")
    assert ur3.urdf_path.name == "ur3_robot.urdf" and ur3.dof == 6
    with pytest.raises(emtraj.RobotDescriptionError) as error:
        emtraj.load_robot("example-robot-data:ur4")
    message = str(error.value)
    assert "example-robot-data has no such URDF; the URDFs that describe a robot are" in message
    listed = message.split(" are ", 1)[1].split(", ")
    assert "ur3_robot" in listed and "xarm7" in listed and "ur3" not in listed


def test_motors_init_help_has_an_example(capsys):
    with pytest.raises(SystemExit) as done:
        main(["motors", "init", "--help"])
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert "emtraj motors init example-robot-data:xarm7 --out xarm7" in out
    assert "--family" in out and "--force" in out
