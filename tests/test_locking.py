"""Locked and mimic joints: the reduced model, the mimic joint in the CasADi RNEA, the Panda's
fingers both ways, the compile cache of a reduced model, and bad locks.
"""

from __future__ import annotations

import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import emtraj
from emtraj.cli import main
from emtraj.errors import JointLockError
from emtraj.model import dynamics
from emtraj.model.locking import parse_locks
from emtraj.model.sources import resolve_source
from emtraj.planning.planner import StartingGuess
from emtraj.simulation import RobotPlant
from emtraj.transcription.structured import per_point_functions

ROOT = Path(__file__).resolve().parent.parent
PANDA = str(ROOT / "robots" / "panda")
UR5 = str(ROOT / "robots" / "ur5")
FINGER1, FINGER2 = "panda_finger_joint1", "panda_finger_joint2"
ARM_START = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
ARM_GOAL = [0.3, -0.6, 0.2, -2.0, 0.2, 1.8, 0.9]


def panda_urdf(tmp_path: Path, multiplier: float | None = None, offset: float = 0.0) -> Path:
    """The example-robot-data Panda, its finger mimic given a multiplier and offset."""
    text = resolve_source("example-robot-data:panda")[0].read_text()
    if multiplier is not None:
        text = text.replace(f'<mimic joint="{FINGER1}"/>',
                            f'<mimic joint="{FINGER1}" multiplier="{multiplier}" '
                            f'offset="{offset}"/>')
    path = tmp_path / "panda.urdf"
    path.write_text(text)
    return path


def load_quietly(*args, **kwargs) -> emtraj.Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return emtraj.load_robot(*args, **kwargs)


# -- the mimic joint in the CasADi RNEA ---------------------------------------------------------


@pytest.mark.parametrize("multiplier, offset", [(None, 0.0), (-2.0, 0.01), (0.5, -0.003)])
def test_mimic_rnea_matches_pinocchio(tmp_path, multiplier, offset):
    model = pin.buildModelFromUrdf(str(panda_urdf(tmp_path, multiplier, offset)), mimic=True)
    assert (model.nq, model.nv) == (8, 8)
    model.armature[:] = np.linspace(0.1, 0.8, model.nv)
    rnea = dynamics.rnea_function(model)
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = pin.randomConfiguration(model)
        v, a = rng.standard_normal(model.nv), rng.standard_normal(model.nv)
        expected = pin.rnea(model, model.createData(), q, v, a)
        got = np.asarray(rnea(q, v, a)).ravel()
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * max(1, abs(expected).max()))


def test_mimic_torque_is_virtual_work_of_the_independent_joints(tmp_path):
    """Independent of Pinocchio's mimic code: with the follower an independent joint moved as
    m q + o, the leader's generalized force is τ_leader + m τ_follower.
    """
    m, o = -2.0, 0.01
    path = panda_urdf(tmp_path, m, o)
    mimic = pin.buildModelFromUrdf(str(path), mimic=True)
    free = pin.buildModelFromUrdf(str(path))
    assert free.nv == 9
    rnea = dynamics.rnea_function(mimic)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-1, 1, 8)
        q[7] = 0.015
        v, a = rng.standard_normal(8), rng.standard_normal(8)
        tau_free = pin.rnea(free, free.createData(), np.r_[q, m * q[7] + o], np.r_[v, m * v[7]],
                            np.r_[a, m * a[7]])
        expected = np.r_[tau_free[:7], tau_free[7] + m * tau_free[8]]
        np.testing.assert_allclose(np.asarray(rnea(q, v, a)).ravel(), expected, atol=1e-11)


def test_panda_plans_its_fingers_as_one_joint():
    robot = load_quietly(PANDA)
    assert robot.dof == 8 and FINGER2 not in robot.joint_names
    (mimic,) = robot.mimics
    assert (mimic.follower, mimic.leader, mimic.multiplier, mimic.offset) == (
        FINGER2, FINGER1, 1.0, 0.0)
    assert (robot.lower[-1], robot.upper[-1]) == (0.0, 0.04)


def test_a_mimic_narrows_its_leaders_range(tmp_path):
    # follower = -2 q + 0.01 within [0, 0.04]  <=>  q within [-0.015, 0.005]
    robot = emtraj.load_robot(panda_urdf(tmp_path, -2.0, 0.01))
    assert robot.lower[-1] == pytest.approx(0.0) and robot.upper[-1] == pytest.approx(0.005)


def test_a_table_row_of_a_mimic_joint_is_ignored_with_a_warning(tmp_path):
    shipped = (Path(PANDA) / "motors.toml").read_text()
    leader_row = shipped[shipped.index(f"[joints.{FINGER1}]"):]
    table = tmp_path / "motors.toml"
    table.write_text(shipped + "\n" + leader_row.replace(FINGER1, FINGER2))
    with pytest.warns(UserWarning, match=f"'{FINGER2}' is a mimic of '{FINGER1}'.*not used"):
        robot = emtraj.load_robot(PANDA, motors=table)
    assert robot.motors.joints == robot.joint_names


def test_the_shipped_panda_loads_without_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        robot = emtraj.load_robot(PANDA)
    assert FINGER2 not in robot.joint_names and robot.dof == 8


# -- locked joints: Pinocchio's reduced model ---------------------------------------------------


def test_locked_fingers_leave_seven_joints_with_the_full_models_dynamics():
    robot = load_quietly(PANDA, lock={FINGER1: 0.02})
    assert robot.dof == 7 and robot.model.nq == 7
    assert [(j.joint, j.value, j.mimics) for j in robot.locked] == [
        (FINGER1, 0.02, None), (FINGER2, 0.02, FINGER1)]
    assert robot.motors.joints == robot.joint_names
    # against the full model without mimic, fingers at 0.02 m and still
    full = pin.buildModelFromUrdf(str(robot.urdf_path))
    unlocked = load_quietly(PANDA)
    full.armature[:8] = unlocked.model.armature[:8]
    rng = np.random.default_rng(11)
    for _ in range(5):
        q, v, a = rng.uniform(-1, 1, 7), rng.standard_normal(7), rng.standard_normal(7)
        tau = pin.rnea(full, full.createData(), np.r_[q, 0.02, 0.02], np.r_[v, 0, 0],
                       np.r_[a, 0, 0])
        np.testing.assert_allclose(np.asarray(robot.rnea(q, v, a)).ravel(), tau[:7],
                                   atol=1e-11)


def test_the_tables_robot_section_locks_and_lock_wins(tmp_path):
    text = (ROOT / "robots" / "panda" / "motors.toml").read_text()
    text = text.replace('urdf = "example-robot-data:panda"',
                        'urdf = "example-robot-data:panda"\n'
                        'locked = { panda_finger_joint1 = 0.01, panda_joint7 = "45deg" }')
    (tmp_path / "motors.toml").write_text(text)
    robot = load_quietly(tmp_path)
    assert robot.dof == 6
    assert dict((j.joint, j.value) for j in robot.locked)["panda_joint7"] == pytest.approx(
        math.radians(45))
    again = load_quietly(tmp_path, lock={FINGER1: 0.03})
    assert dict((j.joint, j.value) for j in again.locked)[FINGER2] == 0.03


def test_panda_with_locked_fingers_plans_seven_joints():
    robot = load_quietly(PANDA, lock={FINGER1: 0.02})
    planner = emtraj.Planner(robot)
    solution = planner.plan(ARM_START, ARM_GOAL, segments=2,
                            starts=[StartingGuess("minimum_jerk", 1.0)])
    assert solution.feasible
    assert solution.evaluate(np.array([0.0, solution.duration])).q.shape == (2, 7)


def test_a_reduced_models_second_load_hits_the_compile_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("EMTRAJ_CACHE_DIR", str(tmp_path / "cache"))
    lock = {"wrist_1_joint": -1.57, "wrist_2_joint": -1.57, "wrist_3_joint": 0.0}
    per_point_functions(load_quietly(UR5, lock=lock))
    libraries = sorted((tmp_path / "cache").glob("*.so"))
    assert len(libraries) == 2
    stamps = [p.stat().st_mtime_ns for p in libraries]
    jac, _, _, _ = per_point_functions(load_quietly(UR5, lock=lock))
    assert sorted((tmp_path / "cache").glob("*.so")) == libraries  # nothing compiled again
    assert [p.stat().st_mtime_ns for p in libraries] == stamps
    assert jac.class_name() == "External"  # the compiled library, loaded


def test_parse_locks_reads_radians_metres_and_degrees():
    assert parse_locks("a=0.02, b=-30deg") == pytest.approx({"a": 0.02, "b": -math.pi / 6})
    for bad in ("a", "a=", "=1", "a=x", "a=1,a=2"):
        with pytest.raises(JointLockError):
            parse_locks(bad)


# -- bad locks on the command line: one line, exit 2, nothing written ----------------------------


@pytest.mark.parametrize("lock, expected", [
    ("panda_joint9=0", "no movable joint 'panda_joint9'"),
    ("panda_finger_joint1=0.05", "outside its limits [0, 0.04]"),
    ("panda_finger_joint2=0.02", "mimics 'panda_finger_joint1'"),
    ("panda_finger_joint1=0.02,panda_joint9", "not JOINT=VALUE"),
    (",".join(f"panda_joint{i}=0" for i in range(1, 8)).replace("panda_joint4=0",
                                                                 "panda_joint4=-1")
     + ",panda_finger_joint1=0.02", "every movable joint"),
])
def test_bad_lock_is_one_line_exit_2_nothing_written(capsys, tmp_path, lock, expected):
    out = tmp_path / "move.csv"
    code = main(["plan", PANDA, "--lock", lock, "--start", "0", "--goal", "0", "--csv", str(out),
                 "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert expected in err and "--lock" in err
    assert len(err.splitlines()) == 1 or all("Warning" in line for line in err.splitlines()[1:])
    assert not out.exists()


def test_a_lock_that_puts_a_mimic_follower_outside_its_limits_is_refused(tmp_path, capsys):
    urdf = panda_urdf(tmp_path, -2.0, 0.01)  # follower = -2 q + 0.01
    code = main(["check", str(urdf), "--lock", "panda_finger_joint1=0.03"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert "puts its mimic joint 'panda_finger_joint2' at -0.05" in err
    assert len(err.splitlines()) == 1


def test_check_reports_locked_and_mimic_joints(capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["check", PANDA, "--lock", "panda_joint7=10deg"]) == 0
    out = capsys.readouterr().out
    assert "locked: panda_joint7 = 0.174533" in out
    assert "mimic: panda_finger_joint2 = 1 · panda_finger_joint1 + 0" in out



def test_the_simulated_plant_of_a_mimic_robot_inverts_its_dynamics():
    """Pinocchio's ABA refuses mimic joints; the plant solves M q̈ = τ − b instead: the
    acceleration it gives under emtraj's own inverse-dynamics torque is the one asked for.
    """
    robot = load_quietly(PANDA)
    plant = RobotPlant(robot.model, robot.motor_parameters, np.zeros(robot.dof),
                       np.zeros(robot.dof))
    rng = np.random.default_rng(5)
    q = rng.uniform(robot.lower, robot.upper)
    qd, qdd = 0.3 * rng.standard_normal(robot.dof), rng.standard_normal(robot.dof)
    tau = np.asarray(robot.rnea(q, qd, qdd)).ravel()
    motors = robot.motor_parameters
    current = tau / (motors.torque_constant * motors.gear_ratio * motors.gear_efficiency)
    rates = plant.derivatives(q, qd, current, np.zeros(robot.dof))
    np.testing.assert_allclose(rates.acceleration, qdd, atol=1e-9)


def test_cli_warnings_are_one_line_each(tmp_path):
    shipped = (Path(PANDA) / "motors.toml").read_text()
    leader_row = shipped[shipped.index(f"[joints.{FINGER1}]"):]
    table = tmp_path / "motors.toml"
    table.write_text(shipped + "\n" + leader_row.replace(FINGER1, FINGER2))
    done = subprocess.run([sys.executable, "-m", "emtraj.cli", "check", PANDA, "--motors",
                           str(table), "--lock", "panda_finger_joint1=0.02", "--quiet"],
                          capture_output=True, text=True)
    assert done.returncode == 0
    err = done.stderr.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("emtraj: warning: ") for line in err)
    assert "'panda_finger_joint2' is locked with its leader 'panda_finger_joint1'" in err[1]
