"""emtraj.drives.sizing: the per-joint sizing figures and the warnings of `emtraj check`.

The rules are tested on hand-made tables (a hobby-servo rotor inertia given in the wrong unit,
placeholder URDF limits) and on the shipped tables, whose only warning is a real one.
"""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pinocchio as pin
import pytest
import scipy.optimize

import emtraj
from emtraj.cli import main
from emtraj.drives.sizing import (
    MIN_HOLD_MARGIN,
    REFLECTED_INERTIA_FACTOR,
    ROTOR_ACCELERATION_TIME,
    placeholder_limits,
    sizing_report,
    survey_joint_ranges,
)
from emtraj.model import dynamics
from emtraj.model.motors import motor_table_from_dict

ROBOTS = pathlib.Path(__file__).resolve().parent.parent / "robots"
SO101 = "example-robot-data:so101"

#: An STS3215-like servo: 12 V, 345:1, K·Ī·N·η = 2.94 N·m, 4.71 rad/s at the joint.
SERVO = {
    "gear_ratio": 345.0, "gear_efficiency": 0.6, "resistance": 6.2, "inductance": 2e-3,
    "torque_constant": 0.00738, "peak_current": 1.925, "continuous_current": 0.96,
    "max_motor_speed": 1625.0,
    "amplifier": {"max_current": 2.4, "max_voltage": 12.0, "nominal_voltage": 12.0,
                  "max_current_rate": 1.5e3},
}


def servo_table(joints, rotor_inertia):
    return motor_table_from_dict(
        {"joints": {j: {**SERVO, "rotor_inertia": rotor_inertia} for j in joints}},
        source="<servo test table>",
    )


@pytest.fixture(scope="module")
def so101():
    return emtraj.load_robot(SO101)


@pytest.fixture(scope="module")
def so101_survey(so101):
    return survey_joint_ranges(so101)


def by_figure(report, figure):
    return {w.joint for w in report.warnings if w.figure == figure}


def test_a_1e_5_rotor_behind_345_to_1_warns_and_a_servo_sized_one_does_not(so101, so101_survey):
    bad = emtraj.load_robot(SO101, motors=servo_table(so101.joint_names, 1e-5))
    report = sizing_report(bad, survey=so101_survey)
    pan = report.joints[0]
    # 1e-5 kg m^2 * 345^2 = 1.19 kg m^2 (the figure), the rotor alone from rest to
    # 4.71 rad/s at 2.94 N m: t = J v / tau.
    assert pan.reflected_inertia == pytest.approx(1.19025, rel=1e-12)
    peak = 0.00738 * 1.925 * 345 * 0.6
    assert pan.rotor_acceleration_time == pytest.approx(1.19025 * (1625 / 345) / peak, rel=1e-12)
    assert pan.rotor_acceleration_time > ROTOR_ACCELERATION_TIME
    assert pan.inertia_ratio > REFLECTED_INERTIA_FACTOR
    assert by_figure(report, "reflected_inertia") == set(so101.joint_names)
    message = next(w.message for w in report.warnings if w.figure == "reflected_inertia")
    assert "1.19 kg·m²" in message and "rotor_inertia" in message
    # A small DC motor's rotor (1.6e-8 kg m^2) reflects 1.9e-3 kg m^2: no warning.
    good = emtraj.load_robot(SO101, motors=servo_table(so101.joint_names, 1.6e-8))
    assert by_figure(sizing_report(good, survey=so101_survey), "reflected_inertia") == set()


def test_placeholder_limits_warn(so101, so101_survey):
    assert placeholder_limits(np.full(6, 10.0), np.full(6, 10.0))
    assert not placeholder_limits(np.array([50.0, 50, 30]), np.full(3, 3.14))  # xarm7-like
    assert not placeholder_limits(np.full(3, 10.0), np.array([10.0, 10.0, math.inf]))
    assert not placeholder_limits(np.array([10.0]), np.array([10.0]))
    report = sizing_report(so101, survey=so101_survey)  # the SO-101 URDF: 10 N m, 10 rad/s
    assert [w.figure for w in report.warnings] == ["placeholder_limits"]
    assert "10" in report.warnings[0].message and "--effort" in report.warnings[0].message
    # The torque and speed are not compared with placeholders (one warning says it instead).
    table = servo_table(so101.joint_names, 1.6e-8)
    report = sizing_report(emtraj.load_robot(SO101, motors=table), survey=so101_survey)
    assert {w.figure for w in report.warnings} == {"placeholder_limits"}


def test_the_shipped_tables_raise_no_false_alarm():
    for name in ("ur5", "panda"):
        report = sizing_report(emtraj.load_robot(name))
        assert report.warnings == (), (name, report.warnings)
    # The paper's SCARA (Table 1): joint 2's back-EMF reaches Ū = 17.18 V at 17.18/1.135 =
    # 15.1 rad/s, below its 21 rad/s speed bound: a real finding (eq. 14d binds before 14b).
    report = sizing_report(emtraj.load_robot(ROBOTS / "scara_irccyn"))
    assert [(w.figure, w.joint) for w in report.warnings] == [("back_emf", "joint2")]
    assert report.joints[1].no_load_speed == pytest.approx(17.18 / 1.135, rel=1e-12)


def test_figures_against_pinocchio_and_the_ur5_table():
    ur5 = emtraj.load_robot("ur5")
    survey = survey_joint_ranges(ur5)
    # The stretched arm (q = 0, the ranges' centre) is in the sample; a bounded local maximisation
    # by SciPy from the worst sample finds at most 0.5 % more (the sampling error the check's
    # MIN_HOLD_MARGIN allows for), and the table's comment says 59.3 N m.
    model = pin.Model(ur5.model)
    data = model.createData()

    def gravity(theta):
        config = dynamics.configuration_from_angles(model, theta)
        return np.abs(pin.computeGeneralizedGravity(model, data, config))

    for j in (1, 2):
        assert survey.worst_gravity[j] >= gravity(np.zeros(6))[j]
        best = scipy.optimize.minimize(
            lambda theta, j=j: -gravity(theta)[j], survey.worst_gravity_configuration[j],
            bounds=list(zip(ur5.lower, ur5.upper, strict=True)), method="L-BFGS-B",
        )
        assert survey.worst_gravity[j] <= -best.fun + 1e-9
        assert survey.worst_gravity[j] >= 0.995 * -best.fun, (j, survey.worst_gravity[j], best)
    assert survey.worst_gravity[1] == pytest.approx(59.3, abs=0.05)
    g0 = gravity(survey.worst_gravity_configuration[1])
    # max M_jj excludes the armature: the loaded model has J_m N^2 on the diagonal.
    data = ur5.model.createData()
    for theta in survey.worst_gravity_configuration:
        with_armature = np.diag(pin.crba(ur5.model, data,
                                         dynamics.configuration_from_angles(ur5.model, theta)))
        assert np.all(with_armature - ur5.model.armature <= survey.link_inertia + 1e-12)
    report = sizing_report(ur5, survey=survey)
    lift = report.joints[1]
    assert lift.hold_margin == pytest.approx(0.11 * 8 * 101 * 0.8 / g0[1], rel=1e-12)
    assert lift.hold_margin > MIN_HOLD_MARGIN
    assert lift.peak_torque == pytest.approx(0.11 * 17 * 101 * 0.8, rel=1e-12)
    assert lift.speed_limit == pytest.approx(318 / 101, rel=1e-12)
    assert report.joints[0].hold_margin == math.inf  # the vertical pan axis carries no gravity


def test_check_prints_the_sizing_and_strict_turns_warnings_into_errors(capsys):
    scara = str(ROBOTS / "scara_irccyn")
    assert main(["check", scara]) == 0
    out = capsys.readouterr().out
    for text in ("J_m·N²", "max M_jj", "hold", "warning: joint2: the back-EMF"):
        assert text in out, text
    assert main(["check", scara, "--strict"]) == 2
    assert "--strict: 1 sizing warnings" in capsys.readouterr().err
    assert main(["check", "ur5", "--strict"]) == 0
    assert "sizing: no warnings" in capsys.readouterr().out
    assert main(["check", SO101]) == 0  # no table: the URDF's placeholders still warn
    assert "look like placeholders" in capsys.readouterr().out
