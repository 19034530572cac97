"""Tests of emtraj.io: CSV samples, JSON solution files and their atomic writing."""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import shutil

import numpy as np
import pinocchio as pin
import pytest

import emtraj
from emtraj import io as export
from emtraj.audit.dense import Audit, audit_trajectory
from emtraj.errors import SolutionFileError
from emtraj.io import load_solution, write_csv, write_json
from emtraj.model.robot import load_robot
from emtraj.planning.solution import Solution, SolverStats
from emtraj.splines.polynomial import make_spline

SCARA_DIR = pathlib.Path(__file__).resolve().parent.parent / "robots" / "scara_irccyn"

#: The signals of TrajectorySamples that a round trip must reproduce bit for bit.
SIGNALS = ("t", "q", "qd", "qdd", "qddd", "torque", "current", "current_rate", "voltage")

TWO_JOINT_URDF = """<?xml version="1.0"?>
<robot name="turntable_slide">
  <link name="base"/>
  <link name="table">
    <inertial><origin xyz="0.05 0 0.02"/><mass value="2.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.04"/></inertial>
  </link>
  <link name="slider">
    <inertial><origin xyz="0 0.01 0"/><mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="turn" type="continuous">
    <parent link="base"/><child link="table"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="slide" type="prismatic">
    <parent link="table"/><child link="slider"/><origin xyz="0.1 0 0.05"/><axis xyz="1 0 0"/>
    <limit lower="-0.2" upper="0.3" effort="100" velocity="1.0"/>
  </joint>
</robot>
"""

TWO_JOINT_MOTORS = """
[joints.turn]
gear_ratio = 50.0
rotor_inertia = 1e-5
coulomb_friction = 0.3
viscous_friction = 0.1
resistance = 1.2
inductance = 0.001
torque_constant = 0.08
peak_current = 10.0
continuous_current = 4.0
max_motor_speed = 400.0
[joints.turn.amplifier]
max_current = 12.0
max_voltage = 48.0
nominal_voltage = 48.0
max_current_rate = 2e4

[joints.slide]
gear_ratio = 600.0
rotor_inertia = 2e-6
coulomb_friction = 5.0
viscous_friction = 20.0
resistance = 2.0
inductance = 0.002
torque_constant = 0.05
peak_current = 8.0
continuous_current = 3.0
max_motor_speed = 600.0
[joints.slide.amplifier]
max_current = 8.0
max_voltage = 24.0
nominal_voltage = 24.0
max_current_rate = 2e4
"""


@pytest.fixture(scope="module")
def solution(scara):
    """Task 1 of the paper (Table 2) at μ = 0.6, quintic spline with 3 segments."""
    return emtraj.plan(scara, [0, -np.pi / 4], [2 * np.pi / 3, np.pi / 4], mu=0.6, segments=3)


@pytest.fixture(scope="module")
def folder_copy(tmp_path_factory):
    """A copy of the SCARA's robot folder, to modify."""
    target = tmp_path_factory.mktemp("robot") / "scara_copy"
    shutil.copytree(SCARA_DIR, target)
    return target


def hand_made_solution(robot, motors=None, metadata=None) -> Solution:
    """A solution built without the optimiser (audited like a planned one)."""
    motors = motors or robot.motor_parameters
    spline = make_spline("quintic", 2)
    waypoints = np.array([[0.0, -0.1], [1.2, 0.05], [2.5, 0.2]])
    unaudited = Solution(
        robot=robot, spline_kind="quintic", knot_fractions=spline.knot_fractions,
        waypoints=waypoints, duration=1.5, cost=0.0, mu=1.0, motors=motors,
        audit=Audit((), 0, 0.0, 0.0),
        stats=SolverStats("ipopt", "hand-made", 0, 0.0, 0.0, 1, 21), metadata=metadata or {},
    )
    audit = audit_trajectory(robot, unaudited)  # on the plan's own dense audit grid
    return dataclasses.replace(unaudited, audit=audit, cost=audit.cost, energy=audit.energy)


@pytest.fixture(scope="module")
def turntable(tmp_path_factory):
    """A robot with a continuous (no stops) and a prismatic joint, geared."""
    folder = tmp_path_factory.mktemp("turntable")
    (folder / "robot.urdf").write_text(TWO_JOINT_URDF)
    (folder / "motors.toml").write_text(TWO_JOINT_MOTORS)
    return load_robot(folder)


def assert_same_samples(a, b):
    for name in SIGNALS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


# -- CSV ------------------------------------------------------------------------------------------


def test_csv_header_columns_and_values(solution, tmp_path):
    path = write_csv(solution, tmp_path / "task1.csv")
    assert path == tmp_path / "task1.csv"
    lines = path.read_text().splitlines()
    expected = ["t"] + [
        f"{joint}.{q}" for joint in ("joint1", "joint2")
        for q in ("q", "qd", "qdd", "torque", "current", "voltage")
    ] + [
        f"{joint}.{q}" for joint in ("joint1", "joint2")
        for q in ("current_lo", "current_hi", "voltage_lo", "voltage_hi")
    ]
    assert lines[0] == ",".join(expected)
    assert not any(line.startswith("#") for line in lines)

    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data.shape == (len(lines) - 1, 1 + 10 * 2)
    t = data[:, 0]
    assert t[0] == 0.0
    assert t[-1] == solution.duration  # exactly T_f
    assert np.allclose(np.diff(t)[:-1], 1 / 200.0, rtol=0, atol=1e-12)
    assert 0 < t[-1] - t[-2] <= 1 / 200.0 + 1e-12

    reference = solution.evaluate(t)
    for j in range(2):
        block = data[:, 1 + 6 * j: 1 + 6 * (j + 1)]
        for k, name in enumerate(("q", "qd", "qdd", "torque", "current", "voltage")):
            want = getattr(reference, name)[:, j]
            np.testing.assert_allclose(block[:, k], want, rtol=1e-12, atol=1e-12, err_msg=name)


def test_the_csv_holds_the_certified_envelope_at_rest_and_one_current_moving(
        solution, tmp_path):
    """The CSV's current and voltage against numeric Pinocchio (no emtraj dynamics): moving,
    I = (rnea + F_v q̇ + F_c sign(q̇)) / (N η K) and the envelope columns equal it; at rest
    (t = 0 and T_f) the envelope is [with −F_c, with +F_c], 2 F_c / (N η K) wide, its voltage
    R times that, and the audit's worst current is never below either end."""
    path = write_csv(solution, tmp_path / "envelope.csv", rate_hz=1000.0)
    header = path.read_text().splitlines()[0].split(",")
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    named = {name: table[:, i] for i, name in enumerate(header)}
    robot, motors = solution.robot, solution.motors
    model, data = robot.model, robot.model.createData()
    gear = motors.gear_ratio * motors.gear_efficiency * motors.torque_constant
    rows = np.concatenate([[0, len(table) - 1],
                           np.random.default_rng(3).choice(len(table) - 2, 40) + 1])
    for row in rows:
        t = float(named["t"][row])
        s = solution.evaluate(t)
        q, qd, qdd = s.q[0], s.qd[0], s.qdd[0]
        rigid = pin.rnea(model, data, q, qd, qdd) + robot.viscous_friction * qd
        for j, joint in enumerate(robot.joint_names):
            col = {k: float(named[f"{joint}.{k}"][row])
                   for k in ("current", "current_lo", "current_hi", "voltage", "voltage_lo",
                             "voltage_hi")}
            fc = robot.coulomb_friction[j]
            if abs(qd[j]) > 1e-9:
                want = (rigid[j] + fc * np.sign(qd[j])) / gear[j]
                assert col["current"] == pytest.approx(want, rel=1e-9, abs=1e-9), (t, joint)
                assert col["current_lo"] == col["current"] == col["current_hi"]
                assert col["voltage_lo"] == col["voltage"] == col["voltage_hi"]
            else:
                assert col["current_lo"] == pytest.approx((rigid[j] - fc) / gear[j], abs=1e-9)
                assert col["current_hi"] == pytest.approx((rigid[j] + fc) / gear[j], abs=1e-9)
                width = col["current_hi"] - col["current_lo"]
                assert width == pytest.approx(2 * fc / gear[j], rel=1e-9)
                assert col["voltage_hi"] - col["voltage_lo"] == pytest.approx(
                    motors.resistance[j] * width, rel=1e-9)
                worst = solution.audit.worst("current").ratio
                assert max(abs(col["current_lo"]), abs(col["current_hi"])) <= (
                    worst * motors.current_limit[j] * (1 + 1e-12))


def test_csv_values_are_exact_and_readable_by_names(solution, tmp_path):
    path = solution.to_csv(tmp_path / "task1.csv", rate_hz=50.0)
    samples = solution.sample(50.0)
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert np.array_equal(data[:, 0], samples.t)
    assert np.array_equal(data[:, 1], samples.q[:, 0])  # repr-exact floats
    assert np.array_equal(data[:, 12], samples.voltage[:, 1])
    named = np.genfromtxt(path, delimiter=",", names=True)
    assert len(named.dtype.names) == 21
    assert np.array_equal(named["t"], samples.t)


def test_csv_of_a_prismatic_and_continuous_robot(turntable, tmp_path):
    sol = hand_made_solution(turntable)
    data = np.loadtxt(write_csv(sol, tmp_path / "x.csv", 100.0), delimiter=",", skiprows=1)
    assert data.shape == (len(sol.sample(100.0).t), 21)
    header = (tmp_path / "x.csv").read_text().splitlines()[0]
    assert header.startswith("t,turn.q,turn.qd,") and "slide.torque" in header


# -- JSON round trip ------------------------------------------------------------------------------


def test_json_round_trip_is_bit_for_bit(solution, tmp_path):
    path = solution.to_json(tmp_path / "task1.json")
    loaded = load_solution(path)
    assert_same_samples(loaded.sample(200.0), solution.sample(200.0))
    assert loaded.audit == solution.audit
    assert loaded.duration == solution.duration and loaded.cost == solution.cost
    assert loaded.energy == solution.energy and loaded.mu == solution.mu
    assert loaded.spline_kind == solution.spline_kind and loaded.segments == solution.segments
    assert np.array_equal(loaded.knot_fractions, solution.knot_fractions)
    assert np.array_equal(loaded.waypoints, solution.waypoints)
    assert dataclasses.asdict(loaded.stats) == dataclasses.asdict(solution.stats)
    assert loaded.metadata == solution.metadata
    for f in dataclasses.fields(solution.motors):
        assert np.array_equal(getattr(loaded.motors, f.name), getattr(solution.motors, f.name))
    # With the robot given, the same.
    again = load_solution(path, robot=solution.robot)
    assert again.robot is solution.robot
    assert_same_samples(again.sample(200.0), solution.sample(200.0))


def test_json_document_holds_everything(solution, tmp_path):
    path = write_json(solution, tmp_path / "task1.json")
    text = path.read_text()

    def no_constants(name):
        raise AssertionError(f"non-standard JSON constant {name}")

    doc = json.loads(text, parse_constant=no_constants)
    assert doc["format"] == "emtraj-solution" and doc["format_version"] == 4
    assert doc["trajectory"]["family"] is None  # a paper family: kind and knots say it all
    assert doc["robot"]["friction"] == {"model": "exact", "smoothing": 0.05, "rest_band": 0.01,
                                        "flip": "excluded"}
    assert len(doc["audit"]["friction_flips"]) == len(solution.audit.flips)
    assert doc["robot"]["source"] == solution.robot.source
    assert doc["robot"]["fingerprint"] == solution.robot.fingerprint()
    assert doc["robot"]["joint_names"] == ["joint1", "joint2"]
    assert doc["limits"]["lower"] == solution.robot.lower.tolist()
    assert set(doc["motors"]) == set(solution.motors.names())
    assert doc["motors"]["voltage_limit"] == [40.0, 17.18]
    traj = doc["trajectory"]
    assert traj["duration_s"] == solution.duration and traj["cost"] == solution.cost
    assert traj["waypoints"] == solution.waypoints.tolist()
    assert traj["spline"] == "quintic" and traj["mu"] == 0.6
    assert len(doc["audit"]["checks"]) == len(solution.audit.checks) == 12
    assert doc["stats"]["iterations"] == solution.stats.iterations
    assert doc["metadata"] == solution.metadata


def test_plan_for_other_motors_round_trips(solution, tmp_path):
    """A sizing study: the plan's motors differ from the robot's table; the file's are used."""
    motors = dataclasses.replace(
        solution.motors, current_limit=solution.motors.current_limit * 1.5,
        voltage_limit=np.array([48.0, 24.0]),
    )
    other = dataclasses.replace(solution, motors=motors)
    # the file carries the audit of the plan with these motors (load_solution re-audits it)
    other = dataclasses.replace(other, audit=emtraj.audit_trajectory(other.robot, other))
    loaded = load_solution(write_json(other, tmp_path / "sizing.json"))
    assert np.array_equal(loaded.motors.current_limit, motors.current_limit)
    assert np.array_equal(loaded.motors.voltage_limit, [48.0, 24.0])
    assert_same_samples(loaded.sample(200.0), other.sample(200.0))


def test_infinite_limits_prismatic_joint_and_metadata(turntable, tmp_path):
    sol = hand_made_solution(
        turntable, metadata={"note": "hand-made", "n": np.int64(3), "x": np.arange(2.0),
                             "nested": {"ok": True}},
    )
    path = write_json(sol, tmp_path / "turntable.json")
    doc = json.loads(path.read_text(), parse_constant=lambda c: pytest.fail(c))
    assert doc["limits"]["lower"][0] == "-inf" and doc["limits"]["upper"][0] == "inf"
    loaded = load_solution(path)
    assert loaded.robot.lower[0] == -np.inf and loaded.robot.joint_kinds == ("continuous",
                                                                              "prismatic")
    assert loaded.metadata == {"note": "hand-made", "n": 3, "x": [0.0, 1.0], "nested": {"ok": True}}
    assert loaded.audit == sol.audit
    assert_same_samples(loaded.sample(200.0), sol.sample(200.0))


def test_friction_smoothing_is_restored(turntable, tmp_path):
    robot = turntable.with_friction_smoothing(0.2)
    sol = hand_made_solution(robot)
    loaded = load_solution(write_json(sol, tmp_path / "eps.json"), robot=turntable)
    assert loaded.robot.friction_smoothing == 0.2
    assert_same_samples(loaded.sample(200.0), sol.sample(200.0))


def test_friction_model_is_restored(turntable, tmp_path):
    robot = turntable.with_friction(emtraj.FrictionModel("exact", rest_band=0.003))
    sol = hand_made_solution(robot)
    loaded = load_solution(write_json(sol, tmp_path / "exact.json"), robot=turntable)
    assert loaded.robot.friction == emtraj.FrictionModel("exact", rest_band=0.003)
    assert loaded.audit.flips == sol.audit.flips
    assert_same_samples(loaded.sample(200.0), sol.sample(200.0))


def test_a_format_1_file_meant_the_smooth_model(turntable, tmp_path):
    """Files written before the friction model was stored: tanh(q̇/ε), ε = friction_smoothing."""
    robot = turntable.with_friction_smoothing(0.07)
    sol = hand_made_solution(robot)
    path = write_json(sol, tmp_path / "old.json")
    doc = json.loads(path.read_text())
    doc["format_version"] = 1
    del doc["robot"]["friction"]
    del doc["audit"]["friction_flips"]
    path.write_text(json.dumps(doc))
    loaded = load_solution(path, robot=turntable.with_friction(emtraj.FrictionModel()))
    assert loaded.robot.friction == emtraj.FrictionModel("smooth", smoothing=0.07)
    assert loaded.audit.flips == ()
    assert_same_samples(loaded.sample(200.0), sol.sample(200.0))


#: A plan of the shipped SCARA written by emtraj 0.1.0 in format 3, before the keys of
#: emtraj.io.keys (``duration``, ``time``, ``t_start``, ``solve_time``, ``spline_kind``, ...).
#: Written by ``emtraj.plan(robot, [0.0, 0.5], [0.8, -0.2], segments=3).to_json(...)``; write it
#: again if the SCARA's URDF or motor table change (its fingerprint is in the file).
FORMAT_3_FILE = pathlib.Path(__file__).resolve().parent / "data" / "scara_format3.json"


def test_a_format_3_file_with_the_old_keys_still_loads(tmp_path):
    old = json.loads(FORMAT_3_FILE.read_text())
    assert old["format_version"] == 3 and "duration" in old["trajectory"]
    assert "t_start" in old["binding"][0] and "flip_time" in old["audit"]["friction_flips"][0]
    robot = load_robot(SCARA_DIR)
    loaded = load_solution(FORMAT_3_FILE, robot=robot)
    assert loaded.duration == old["trajectory"]["duration"]
    assert loaded.spline_kind == old["trajectory"]["spline_kind"] == "quintic"
    assert loaded.stats.solve_time == old["stats"]["solve_time"]
    assert loaded.stats.build_time == old["stats"]["build_time"]
    assert [(b.t_start, b.t_end) for b in loaded.binding] == [
        (b["t_start"], b["t_end"]) for b in old["binding"]]
    # its stored audit (of its samples) was read and checked: a ratio changed is refused; the
    # plan loads with the certificate of every instant in its place
    assert loaded.audit == emtraj.audit_trajectory(robot, loaded)
    tampered = json.loads(FORMAT_3_FILE.read_text())
    tampered["audit"]["checks"][4]["ratio"] *= 0.99
    (tmp_path / "tampered.json").write_text(json.dumps(tampered))
    with pytest.raises(SolutionFileError, match="the stored audit says"):
        load_solution(tmp_path / "tampered.json", robot=robot)
    # written again: the current format and keys, the same plan
    new = json.loads(write_json(loaded, tmp_path / "again.json").read_text())
    assert new["format_version"] == export.FORMAT_VERSION
    assert new["trajectory"]["duration_s"] == old["trajectory"]["duration"]
    assert new["trajectory"]["spline"] == "quintic" and "spline_kind" not in new["trajectory"]
    assert new["stats"]["solve_s"] == old["stats"]["solve_time"]
    assert [b["t_start_s"] for b in new["binding"]] == [b["t_start"] for b in old["binding"]]
    assert set(new["audit"]["friction_flips"][0]) == {
        "joint", "time_s", "delta_current_A", "flip_time_s", "voltage_headroom_V"}
    again = load_solution(tmp_path / "again.json", robot=robot)
    assert again.audit == loaded.audit and again.binding == loaded.binding


def test_every_renamed_key_is_read_in_its_old_spelling(solution, tmp_path):
    """A file of the current format with every key of emtraj.io.keys.LEGACY spelled the old way
    (as format 3 wrote them) loads to the same plan."""
    from emtraj.io.keys import LEGACY

    doc = json.loads(write_json(solution, tmp_path / "new.json").read_text())

    def old_spelling(node):
        if isinstance(node, dict):
            return {LEGACY.get(k, k): old_spelling(v) for k, v in node.items()}
        if isinstance(node, list):
            return [old_spelling(v) for v in node]
        return node

    renamed = old_spelling(doc)
    assert "duration" in renamed["trajectory"] and "solve_time" in renamed["stats"]
    path = tmp_path / "old.json"
    path.write_text(json.dumps(renamed))
    loaded = load_solution(path, robot=solution.robot)
    assert loaded.audit == solution.audit and loaded.binding == solution.binding
    assert dataclasses.asdict(loaded.stats) == dataclasses.asdict(solution.stats)
    assert loaded.duration == solution.duration and loaded.spline_kind == solution.spline_kind


def test_a_bad_friction_model_in_a_file_is_named(turntable, tmp_path):
    path = write_json(hand_made_solution(turntable), tmp_path / "bad.json")
    doc = json.loads(path.read_text())
    doc["robot"]["friction"]["model"] = "viscous"
    path.write_text(json.dumps(doc))
    with pytest.raises(emtraj.SolutionFileError, match=r"robot\.friction.*viscous"):
        load_solution(path, robot=turntable)


def test_relative_robot_source_is_found_beside_the_file(solution, tmp_path, monkeypatch):
    shutil.copytree(SCARA_DIR, tmp_path / "myscara")
    monkeypatch.chdir(tmp_path)
    robot = load_robot("myscara")
    assert robot.source == "myscara"
    path = write_json(dataclasses.replace(solution, robot=robot), tmp_path / "plan.json")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    loaded = load_solution(path)
    assert_same_samples(loaded.sample(100.0), solution.sample(100.0))


# -- JSON: what does not match, what is broken ----------------------------------------------------


@pytest.mark.parametrize("changed", ["motors.toml", "robot.urdf"])
def test_changed_robot_files_are_refused(solution, folder_copy, tmp_path, changed):
    robot = load_robot(folder_copy)
    path = write_json(dataclasses.replace(solution, robot=robot), tmp_path / "plan.json")
    assert load_solution(path).duration == solution.duration
    original = (folder_copy / changed).read_text()
    try:
        comment = "<!-- edited -->" if changed.endswith(".urdf") else "# edited"
        (folder_copy / changed).write_text(original + "\n" + comment + "\n")
        with pytest.raises(SolutionFileError, match="fingerprint") as info:
            load_solution(path)
        assert str(path) in str(info.value)
        with pytest.raises(SolutionFileError, match="fingerprint"):
            load_solution(path, robot=load_robot(folder_copy))
    finally:
        (folder_copy / changed).write_text(original)


def test_other_joints_are_refused(solution, turntable, tmp_path):
    path = write_json(solution, tmp_path / "plan.json")
    with pytest.raises(SolutionFileError, match="joint1, joint2") as info:
        load_solution(path, robot=turntable)
    assert str(path) in str(info.value) and "turn, slide" in str(info.value)


def test_truncated_json_names_the_file(solution, tmp_path):
    path = write_json(solution, tmp_path / "plan.json")
    text = path.read_text()
    path.write_text(text[: len(text) // 2])
    with pytest.raises(SolutionFileError, match="not a valid JSON") as info:
        load_solution(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("key", ["trajectory.waypoints", "robot.fingerprint", "motors.gear_ratio",
                                 "audit.checks", "stats.iterations", "format_version"])
def test_missing_key_names_the_file_and_key(solution, tmp_path, key):
    path = write_json(solution, tmp_path / "plan.json")
    doc = json.loads(path.read_text())
    node = doc
    *parents, last = key.split(".")
    for part in parents:
        node = node[part]
    del node[last]
    path.write_text(json.dumps(doc))
    with pytest.raises(SolutionFileError) as info:
        load_solution(path)
    assert str(path) in str(info.value) and f"'{key}'" in str(info.value)


def test_bad_values_are_refused(solution, tmp_path):
    path = write_json(solution, tmp_path / "plan.json")
    doc = json.loads(path.read_text())
    doc["trajectory"]["waypoints"] = doc["trajectory"]["waypoints"][:2]
    path.write_text(json.dumps(doc))
    with pytest.raises(SolutionFileError, match="trajectory.waypoints.*shape"):
        load_solution(path)
    doc["format_version"] = 99
    path.write_text(json.dumps(doc))
    with pytest.raises(SolutionFileError, match="format version 99"):
        load_solution(path)
    path.write_text("[1, 2]")
    with pytest.raises(SolutionFileError, match="JSON object"):
        load_solution(path)
    with pytest.raises(SolutionFileError, match="cannot read"):
        load_solution(tmp_path / "absent.json")


# -- atomic writes ---------------------------------------------------------------------------------


@pytest.mark.parametrize("writer", [write_csv, write_json])
def test_unwritable_paths(solution, tmp_path, writer):
    target = tmp_path / "missing" / "x.out"
    with pytest.raises(SolutionFileError, match="does not exist") as info:
        writer(solution, target)
    assert str(target) in str(info.value)
    assert not (tmp_path / "missing").exists()

    a_file = tmp_path / "plain"
    a_file.write_text("")
    with pytest.raises(SolutionFileError, match="not a folder"):
        writer(solution, a_file / "x.out")

    with pytest.raises(SolutionFileError, match=str(tmp_path)):
        writer(solution, tmp_path)  # a folder is in the way
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plain"]


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root ignores permissions")
def test_read_only_folder(solution, tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        with pytest.raises(SolutionFileError, match="Permission denied"):
            write_json(solution, folder / "x.json")
    finally:
        folder.chmod(0o700)


class Interrupted(Exception):
    pass


def test_interrupted_write_leaves_nothing_behind(tmp_path):
    """Every file (CSV, JSON, figures) is written through emtraj.support.files.atomic_write."""

    def half_then_fail(file):
        file.write("half a file,")
        file.flush()
        raise Interrupted

    target = tmp_path / "out.data"
    with pytest.raises(Interrupted):
        export.atomic_write(target, half_then_fail)
    assert list(tmp_path.iterdir()) == []

    target.write_text("previous contents")
    with pytest.raises(Interrupted):
        export.atomic_write(target, half_then_fail)
    assert target.read_text() == "previous contents"
    assert list(tmp_path.iterdir()) == [target]


def test_disk_errors_become_solution_file_errors(tmp_path):
    def disk_full(file):
        raise OSError(28, "No space left on device")

    with pytest.raises(SolutionFileError, match="No space left on device"):
        export.atomic_write(tmp_path / "x.json", disk_full)
    assert list(tmp_path.iterdir()) == []


def test_a_failing_writer_leaves_an_existing_csv_untouched(solution, tmp_path):
    target = tmp_path / "plan.csv"
    target.write_text("previous contents")
    with pytest.raises(emtraj.TaskError):
        write_csv(solution, target, rate_hz=-1.0)
    assert target.read_text() == "previous contents"


def test_written_files_get_ordinary_permissions(solution, tmp_path):
    mask = os.umask(0o022)
    os.umask(mask)
    path = write_json(solution, tmp_path / "x.json")
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask
    path.chmod(0o600)
    write_json(solution, path)  # replacing a file keeps its permissions
    assert path.stat().st_mode & 0o777 == 0o600


def test_atomic_write_text(tmp_path):
    path = export.atomic_write_text(tmp_path / "table.md", "| a |\n")
    assert path.read_text() == "| a |\n" and list(tmp_path.iterdir()) == [path]
