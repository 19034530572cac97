"""Design studies: a tiny study against plans solved one by one, resuming, refusing another
study's output, the Dask path, cheap rejection, and the CLI's bad input (exit 2, one line)."""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from emtraj.cli import main
from emtraj.design import (
    Candidate,
    DesignTask,
    Study,
    StudyError,
    base_candidate,
    parse_vary,
    potential_energy_change,
    screen,
    vary_candidates,
)
from emtraj.design.evaluate import evaluate
from emtraj.model.motors import MotorTable
from emtraj.model.robot import load_robot
from emtraj.planning.paper import TASKS
from emtraj.planning.planner import Planner

ROOT = Path(__file__).resolve().parent.parent
SCARA_DIR = ROOT / "robots" / "scara_irccyn"
TASKS_FILE = ROOT / "examples" / "tasks_scara_table2.toml"
SEGMENTS = 3
MAX_DURATION = 10.0
#: Same NLP, same starts, same solver: the study's plans equal the one-by-one plans to the
#: solver's tolerance.
RTOL = 1e-6
#: Columns that depend on timing, not on the plans.
TIMING = ("wall_s",)


@pytest.fixture(scope="module")
def scara():
    return load_robot(SCARA_DIR)


@pytest.fixture(scope="module")
def tiny(scara):
    """2 x 2 candidates: joint1's torque constant times joint2's gear ratio (both NLP
    parameters: one NLP), one task (Table 2, task 3); cold starts, as one-by-one plans."""
    table = scara.motors
    candidates = []
    for k in (1.2, 1.447):
        for n in (1.0, 1.1):
            m1 = dataclasses.replace(table["joint1"], torque_constant=k)
            m2 = dataclasses.replace(table["joint2"], gear_ratio=n)
            candidates.append(Candidate(label=f"K1={k} N2={n}", motors=(m1, m2),
                                        drive_mass=float(n)))
    tasks = (DesignTask("task3", *TASKS[3]),)
    return Study(scara, tasks, candidates, segments=SEGMENTS, max_duration=MAX_DURATION,
                 warm_start="off")


@pytest.fixture(scope="module")
def tiny_result(tiny, tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny") / "study.csv"
    return tiny.run(out, workers=1), out


def _plans(rows):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


def test_tiny_study_ranking_equals_one_by_one_plans(tiny, tiny_result):
    result, _ = tiny_result
    one_by_one = {}
    for c in tiny.candidates:
        robot = load_robot(SCARA_DIR, motors=MotorTable("check", c.motors))
        solution = Planner(robot, duration_bounds=(0.01, MAX_DURATION)).plan(
            *TASKS[3], mu=1.0, segments=SEGMENTS)
        one_by_one[c.label] = solution.duration
    # the study's order is the one-by-one plans' order (candidates whose T_f agree to the
    # solver's tolerance are a tie: joint 2's gear does not bind when joint 1's current does)
    assert sorted(r["candidate"] for r in result.rows) == sorted(one_by_one)
    ranked = [one_by_one[r["candidate"]] for r in result.rows]
    assert all(b >= a * (1 - RTOL) for a, b in zip(ranked[:-1], ranked[1:], strict=True)), ranked
    for r in result.rows:
        assert r["status"] == "feasible", r
        assert r["cycle_time_s"] == pytest.approx(one_by_one[r["candidate"]], rel=RTOL)
        assert r["task3.T_f_s"] == pytest.approx(r["cycle_time_s"], rel=1e-12)
    best = result.best
    assert best is not None and best["worst.current"] == pytest.approx(1.0, abs=2e-3)


def test_gear_candidates_reuse_one_nlp_and_warm_starts_agree(tiny, tiny_result):
    """Every drive field is an NLP parameter: only the first candidate builds a Planner; the
    others, other gear ratios included, re-solve it. Warm-started from the nearest solved
    candidate, every plan is feasible and its T_f within 3 % of the cold multi-start plan (a
    warm start may reach another local optimum; on this study it is never a worse one)."""
    result, _ = tiny_result
    cold = {r["candidate"]: r["task3.T_f_s"] for r in result.rows}
    spec = dataclasses.replace(tiny.spec, max_duration=9.5, warm_start="nearest")  # fresh caches
    evaluations = [evaluate(spec, c) for c in tiny.candidates]
    assert [e.built for e in evaluations] == [True, False, False, False]
    for e in evaluations:
        assert e.status == "feasible", e
        warm = e.tasks[0].duration
        assert warm == pytest.approx(cold[e.label], rel=0.03)
        assert warm <= cold[e.label] * (1 + RTOL), (e.label, warm, cold[e.label])


def test_resume_gives_the_same_table(tiny, tiny_result, tmp_path):
    full, full_path = tiny_result
    out = tmp_path / "study.csv"
    partial = tiny.run(out, workers=1, stop_after=2)
    assert partial.solved == 2
    lines = out.read_text().splitlines()
    assert len(lines) == 2 + 2  # header comment, column names, two rows
    with out.open("a") as f:     # a row cut short by a kill
        f.write("1,K1=1.447 N2=1.0,feas")
    resumed = tiny.run(out, workers=1)
    assert resumed.solved == 2
    assert _plans(resumed.rows) == _plans(full.rows)
    again = tiny.run(out, workers=1)   # nothing left to do
    assert again.solved == 0 and _plans(again.rows) == _plans(full.rows)
    assert out.read_text().splitlines()[0] == full_path.read_text().splitlines()[0]


def test_refuses_an_output_of_another_study(tiny, tiny_result, scara, tmp_path):
    _, path = tiny_result
    before = path.read_bytes()
    other = Study(scara, (DesignTask("task1", *TASKS[1]),), tiny.candidates, segments=SEGMENTS)
    with pytest.raises(StudyError, match="different study"):
        other.run(path, workers=1)
    assert path.read_bytes() == before
    stranger = tmp_path / "notes.csv"
    stranger.write_text("a,b\n1,2\n")
    with pytest.raises(StudyError, match="not an emtraj design study"):
        tiny.run(stranger, workers=1)
    assert stranger.read_text() == "a,b\n1,2\n"


def test_dask_local_cluster_gives_the_same_table(tiny, tiny_result, tmp_path):
    distributed = pytest.importorskip("distributed")
    full, _ = tiny_result
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  protocol="tcp://", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        by_address = tiny.run(tmp_path / "dask.csv", scheduler=cluster.scheduler_address)
        with distributed.Client(cluster) as client:
            by_client = tiny.run(None, executor=client)
    assert _plans(by_address.rows) == _plans(full.rows)
    assert _plans(by_client.rows) == _plans(full.rows)


def test_scheduler_that_does_not_answer(tiny, tmp_path):
    pytest.importorskip("distributed")
    out = tmp_path / "never.csv"
    started = time.perf_counter()
    with pytest.raises(StudyError, match="no Dask scheduler answered"):
        tiny.run(out, scheduler="tcp://127.0.0.1:9", scheduler_timeout=1.0)
    assert time.perf_counter() - started < 30
    assert not out.exists()


# -- cheap rejection ------------------------------------------------------------------------


def test_screening_rejects_before_solving(scara):
    table = scara.motors
    task = (DesignTask("task1", *TASKS[1]),)
    slow = (dataclasses.replace(table["joint1"], max_motor_speed=0.01), table["joint2"])
    reason = screen(scara, slow, task, MAX_DURATION)
    assert reason and "joint 'joint1'" in reason and "motor-speed bound" in reason
    # Peak joint torques 0.2 and 0.05 N m, well below the Coulomb friction 0.62 and 0.17 N m.
    weak = tuple(dataclasses.replace(m, peak_current=c / m.torque_constant,
                                     continuous_current=c / m.torque_constant)
                 for m, c in zip(table.motors, (0.2, 0.05), strict=True))
    reason = screen(scara, weak, task, MAX_DURATION)
    assert reason and "energy" in reason
    assert screen(scara, table.motors, task, MAX_DURATION) is None
    study = Study(scara, task, [Candidate("slow", slow)], segments=SEGMENTS)
    row = study.run(None, workers=1).rows[0]
    assert row["status"] == "rejected" and row["plans"] == 0 and "motor-speed" in row["reason"]


def test_static_hold_rejection_and_potential_energy_on_ur5():
    ur5 = load_robot("ur5")
    start, goal = np.zeros(6), np.array([0.0, -1.2, 0.8, 0.0, 0.0, 0.0])
    data = ur5.model.createData()
    expected = (pin.computePotentialEnergy(ur5.model, data, goal)
                - pin.computePotentialEnergy(ur5.model, data, start))
    assert potential_energy_change(ur5, start, goal) == pytest.approx(expected, rel=1e-8)
    motors = list(ur5.motors.motors)
    motors[1] = dataclasses.replace(motors[1], continuous_current=1.0)
    reason = screen(ur5, motors, (DesignTask("lift", tuple(start), tuple(goal)),), 10.0)
    assert reason and "cannot hold the start" in reason and "shoulder_lift_joint" in reason


def test_vary_grid_and_random(scara):
    base = base_candidate(scara, scara.joint_names)
    grid = vary_candidates([base], [parse_vary("gear_ratio=1:2:3")])
    assert len(grid) == 9
    assert sorted({m.gear_ratio for c in grid for m in c.motors}) == [1.0, 1.5, 2.0]
    sample = vary_candidates([base], [parse_vary("gear_ratio=1:50:10:log")], sample=5, seed=1)
    assert len(sample) == 5
    assert all(1.0 <= m.gear_ratio <= 50.0 for c in sample for m in c.motors)


# -- the command line ------------------------------------------------------------------------


def _cli(capsys, *args):
    code = main(["design", *map(str, args), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    return code, err


def test_cli_bad_input_exits_2_with_one_line(capsys, tmp_path):
    from emtraj.drives.catalog import SHIPPED_CATALOG

    base = [SCARA_DIR, "--tasks", TASKS_FILE, "--workers", 1, "--segments", SEGMENTS]
    out = tmp_path / "s.csv"
    bad_catalog = tmp_path / "cat"
    bad_catalog.mkdir()
    for name in ("motors.toml", "gearheads.toml", "amplifiers.toml"):
        text = (SHIPPED_CATALOG / name).read_text()
        (bad_catalog / name).write_text(text.replace("resistance = 0.365", "resistance = -1", 1))
    far = tmp_path / "far.toml"
    far.write_text('[tasks.far]\nstart = [0.0, 0.0]\ngoal = [4.0, 0.0]\n')
    cases = [
        ([*base, "--catalog", bad_catalog, "--out", out], "'resistance'"),
        ([SCARA_DIR, "--tasks", far, "--out", out], "outside its limits"),
        ([*base, "--joints", "joint9", "--out", out], "no joint 'joint9'"),
        ([*base, "--catalog", SHIPPED_CATALOG, "--motors", "nothing*", "--out", out],
         "matches no catalogue entry"),
        ([*base, "--vary", "gear_ratio=5:1:3", "--out", out], "empty range"),
        ([*base, "--vary", "gear_ratio=-1:2:3", "--out", out], "not physical"),
        ([*base, "--vary", "gear_efficiency=0.5,1.5", "--out", out], "not physical"),
        ([*base, "--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", 1, "--out", out],
         "no Dask scheduler answered"),
    ]
    for args, fragment in cases:
        code, err = _cli(capsys, *args)
        assert code == 2 and len(err) == 1 and fragment in err[0], (args, err)
        assert not out.exists(), args
    other = tmp_path / "other.csv"
    other.write_text("# emtraj design study fingerprint=0123 robot=x candidates=1\nrank\n")
    before = other.read_bytes()
    code, err = _cli(capsys, *base, "--vary", "torque_constant=1.4", "--out", other)
    assert code == 2 and len(err) == 1 and "different study" in err[0]
    assert other.read_bytes() == before


def test_empty_candidate_set(scara):
    with pytest.raises(StudyError, match="candidate set is empty"):
        Study(scara, (DesignTask("t", *TASKS[3]),), [])


def test_cli_runs_a_small_vary_study(capsys, tmp_path):
    out = tmp_path / "s.csv"
    tasks = tmp_path / "t.toml"
    tasks.write_text('[tasks.task3]\nstart = [0.0, "30deg"]\ngoal = ["45deg", 0.0]\n')
    code = main(["design", str(SCARA_DIR), "--tasks", str(tasks), "--workers", "1",
                 "--segments", str(SEGMENTS), "--vary", "amplifier.max_voltage=30,40",
                 "--joints", "joint2", "--out", str(out), "--quiet"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "2 candidates" in captured.out and "#1 cycle" in captured.out
    lines = out.read_text().splitlines()
    assert lines[0].startswith("# emtraj design study fingerprint=") and len(lines) == 4
    assert not math.isnan(float(lines[2].split(",")[5]))
