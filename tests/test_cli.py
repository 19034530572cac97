"""The command line: what a user types, what it prints, its exit status, and the files it leaves."""

from __future__ import annotations

import json
import math
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from emtraj.cli import main

ROBOTS = pathlib.Path(__file__).resolve().parents[1] / "robots"
SCARA = str(ROBOTS / "scara_irccyn")


def run(capsys, *argv):
    """main(argv) -> (exit status, stdout, stderr)."""
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_check_prints_every_joint_and_exits_0(capsys):
    code, out, err = run(capsys, "check", SCARA)
    assert code == 0, err
    for text in ("joint1", "joint2", "11.84", "17.18", "short τ", "cont. τ",
                 "friction model: exact: F_c·sign(q̇)", "δ = 0.01 rad/s"):
        assert text in out, text


def test_plan_summary_json_csv_and_json_files(capsys, tmp_path):
    csv, js = tmp_path / "move.csv", tmp_path / "move.json"
    code, out, err = run(
        capsys, "plan", SCARA, "--start", "0,30deg", "--goal", "45deg,0", "--segments", "3",
        "--summary-json", "--csv", str(csv), "--json", str(js), "--rate", "1000",
    )
    assert code == 0, err
    summary = json.loads(out)
    for key in ("duration_s", "cost", "solve_s", "feasible", "worst_ratio", "friction_flips"):
        assert key in summary, key
    assert summary["friction_model"] == "exact"
    for flip in summary["friction_flips"]:
        assert set(flip) == {"joint", "time_s", "delta_current_A", "flip_time_s"}, flip
    assert summary["feasible"] is True
    assert set(summary["worst_ratio"]) == {
        "position", "motor_speed", "current", "voltage", "current_rate", "rms_current"
    }
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    # 1 kHz samples, the last exactly at T_f
    assert table[-1, 0] == pytest.approx(summary["duration_s"], abs=1e-12)
    assert np.allclose(np.diff(table[:-1, 0]), 1e-3)
    np.testing.assert_allclose(table[0, [1, 7]], [0.0, math.radians(30)], atol=1e-12)
    assert json.loads(js.read_text())["trajectory"]["duration_s"] == summary["duration_s"]
    # progress off a terminal: one plain line per stage (tests/test_progress.py)
    assert all(line.startswith("emtraj: ") for line in err.splitlines())


def test_plan_human_summary_names_every_limit(capsys):
    code, out, _ = run(capsys, "plan", SCARA, "--task", "3", "--segments", "3", "--quiet")
    assert code == 0
    for text in ("transfer time T_f", "14a", "14b", "14c", "14d", "14e", "14f", "feasible"):
        assert text in out, text


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--start", "0", "--goal", "1,1"], "--start has 1 values but the robot has 2 joints"),
        (["--start", "0,abc", "--goal", "1,1"], "'abc' for joint 'joint2' is not a number"),
        (["--start", "0,200deg", "--goal", "1,1"],
         "joint 'joint2' at 3.49066, outside its limits [-3.14159, 3.14159]"),
        (["--start", "0,0", "--goal", "4,0"], "the goal puts joint 'joint1' at 4"),
        (["--task", "1", "--mu", "1.5"], "μ must be in [0, 1]"),
        (["--task", "1", "--spline", "cubic", "--segments", "2"], "at least 3 segments"),
        (["--task", "1", "--spline", "septic"], "unknown spline kind 'septic'"),
        (["--task", "1", "--csv", "/nonexistent/folder/x.csv"],
         "/nonexistent/folder does not exist"),
        (["--task", "1", "--plot", "x.pdf"], "expected a .png or .svg"),
        (["--task", "1", "--start", "0,0"], "either --task or --start and --goal"),
        (["--goal", "1,1"], "give --start and --goal"),
        (["--task", "1", "--max-duration", "0"],
         "--max-duration 0: expected a finite bound in (0.01, 3600] s"),
        (["--task", "1", "--rate", "inf"], "--rate: 'inf' is not a number"),
        (["--task", "1", "--binding-plot", "x.foo"], "--binding-plot x.foo: expected a .png"),
    ],
)
def test_bad_plan_input_is_one_line_and_exit_2(capsys, argv, message):
    code, out, err = run(capsys, "plan", SCARA, *argv)
    assert code == 2, (argv, out, err)
    assert message in err, err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err


def test_a_robot_that_does_not_exist(capsys):
    code, _, err = run(capsys, "check", "no/such/robot")
    assert code == 2 and "no/such/robot: no such file or folder" in err


def test_a_motor_table_with_a_bad_field(capsys, tmp_path):
    bad = tmp_path / "motors.toml"
    text = open(f"{SCARA}/motors.toml", encoding="utf-8").read()
    bad.write_text(text.replace("resistance = 2.8", "resistance = -2.8"))
    code, _, err = run(capsys, "check", f"{SCARA}/robot.urdf", "--motors", str(bad))
    assert code == 2
    assert f"{bad}: joint 'joint2': field 'resistance': got -2.8, expected > 0" in err


def test_a_goal_the_motors_cannot_hold(capsys, tmp_path):
    folder = tmp_path / "weak_ur5"
    folder.mkdir()
    text = open(ROBOTS / "ur5" / "motors.toml", encoding="utf-8").read()
    start = text.index("[joints.shoulder_lift_joint]")
    head, tail = text[:start], text[start:]
    tail = tail.replace("continuous_current = 8.0", "continuous_current = 0.5", 1)
    (folder / "motors.toml").write_text(head + tail)
    code, _, err = run(capsys, "plan", str(folder), "--start", "0,-1.5708,0,-1.5708,0,0",
                       "--goal", "0,0,0,-1.5708,0,0", "--segments", "3")
    assert code == 2, err
    assert "joint 'shoulder_lift_joint' needs" in err and "0.500 A" in err, err


def test_no_feasible_trajectory_is_exit_1_and_writes_no_file(capsys, tmp_path):
    csv = tmp_path / "never.csv"
    code, _, err = run(capsys, "plan", SCARA, "--task", "2", "--segments", "3",
                       "--max-duration", "0.5", "--csv", str(csv))
    assert code == 1, err
    assert "no feasible trajectory" in err and "Try more segments" in err, err
    assert not csv.exists()
    assert list(tmp_path.iterdir()) == []


def test_every_command_has_help_with_an_example(capsys):
    for command in ("check", "plan", "reproduce"):
        with pytest.raises(SystemExit) as done:
            main([command, "--help"])
        assert done.value.code == 0
        out, _ = capsys.readouterr()
        assert "example" in out, command


def test_the_console_script_fails_without_a_traceback(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "emtraj.cli", "plan", SCARA, "--start", "0,x", "--goal", "1,1"],
        capture_output=True, text=True, check=False,
    )
    assert done.returncode == 2
    assert done.stderr.startswith("emtraj: error: --start: 'x' for joint 'joint2'"), done.stderr
    assert "Traceback" not in done.stderr


def test_the_summary_and_the_solution_file_name_the_plans_facts_alike(capsys, tmp_path):
    """One spelling (emtraj.io.keys): T_f, the spline, the solver times, the binding spans, the
    friction flips and the time of a worst ratio have the same keys and values in both."""
    js = tmp_path / "move.json"
    code, out, err = run(capsys, "plan", SCARA, "--task", "3", "--segments", "3", "--quiet",
                         "--summary-json", "--json", str(js))
    assert code == 0, err
    summary, doc = json.loads(out), json.loads(js.read_text())
    trajectory = doc["trajectory"]
    for key in ("duration_s", "spline", "segments", "mu", "cost", "energy"):
        assert summary[key] == trajectory[key], key
    assert summary["feasible"] is doc["audit"]["feasible"] is True
    for key in ("solve_s", "build_s"):
        assert summary[key] == doc["stats"][key], key
    assert summary["binding"] == doc["binding"] and summary["binding"]
    assert len(summary["friction_flips"]) == len(doc["audit"]["friction_flips"])
    for flip, stored in zip(summary["friction_flips"], doc["audit"]["friction_flips"],
                            strict=True):
        assert flip == {key: stored[key] for key in flip}
    checks = {(c["constraint"], c["joint"]): c for c in doc["audit"]["checks"]}
    for name, worst in summary["worst_ratio"].items():
        stored = checks[(name, worst["joint"])]
        assert {key: stored[key] for key in worst} == worst, name
