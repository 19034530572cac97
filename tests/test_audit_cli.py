"""``emtraj audit``: a trajectory planned elsewhere, checked against the robot's motors."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

import emtraj
from emtraj.cli import main
from emtraj.io.external import read_sampled_trajectory

SCARA = str(Path(__file__).resolve().parent.parent / "robots" / "scara_irccyn")


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """The SCARA's task-1 plan and its CSV at 1 kHz (q, qd, qdd and the signals per joint)."""
    robot = emtraj.load_robot(SCARA)
    solution = emtraj.Planner(robot).plan((0.0, -np.pi / 4), (2 * np.pi / 3, np.pi / 4),
                                          segments=3)
    path = tmp_path_factory.mktemp("audit") / "plan.csv"
    solution.to_csv(path, rate_hz=1000.0)
    return solution, path


def read(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open() as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def write(path: Path, header: list[str], data: np.ndarray) -> Path:
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows([[repr(float(x)) for x in row] for row in data])
    return path


def positions_only(path: Path, out: Path, speed: float = 1.0) -> Path:
    """t and <joint>.q only, played ``speed`` times as fast (t -> t / speed)."""
    header, data = read(path)
    keep = [i for i, name in enumerate(header) if name == "t" or name.endswith(".q")]
    table = data[:, keep].copy()
    table[:, 0] /= speed
    return write(out, [header[i] for i in keep], table)


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_the_plans_own_csv_passes_with_the_same_worst_ratios(capsys, planned):
    solution, path = planned
    code, out, _ = run(capsys, "audit", SCARA, str(path), "--summary-json", "--quiet")
    assert code == 0
    summary = json.loads(out)
    assert summary["feasible"] is True
    assert summary["from_file"] == ["q", "qd", "qdd"] and summary["from_spline"] == ["qddd"]
    assert summary["duration_s"] == pytest.approx(solution.duration, abs=1e-12)
    for name, worst in solution.audit.worst_by_constraint().items():
        assert summary["worst_ratio"][name]["ratio"] == pytest.approx(worst.ratio, abs=2e-3), name


def test_ten_percent_faster_exceeds_a_limit_exit_1(capsys, planned, tmp_path):
    _, path = planned
    faster = positions_only(path, tmp_path / "faster.csv", speed=1.1)
    code, out, _ = run(capsys, "audit", SCARA, str(faster), "--quiet")
    assert code == 1
    assert "INFEASIBLE" in out and "EXCEEDED" in out
    assert "from the file: q; from the interpolant: qd, qdd, qddd" in out


def test_positions_only_at_the_plans_pace_passes(capsys, planned, tmp_path):
    _, path = planned
    same = positions_only(path, tmp_path / "same.csv")
    code, out, _ = run(capsys, "audit", SCARA, str(same), "--quiet")
    assert code == 0, out
    assert "quintic not-a-knot interpolating spline of q" in out


def test_spline_derivatives_match_the_plans(planned, tmp_path):
    """The interpolant's q̇, q̈, q⃛ from positions alone against the plan's exact spline."""
    solution, path = planned
    robot = solution.robot
    trajectory = read_sampled_trajectory(positions_only(path, tmp_path / "q.csv"), robot)
    t = np.linspace(0.05, solution.duration - 0.05, 200)
    got, exact = trajectory.evaluate(t), solution.evaluate(t)
    for name, tol in (("qd", 1e-6), ("qdd", 1e-4), ("qddd", 1e-2)):
        scale = np.abs(getattr(exact, name)).max()
        assert np.abs(got[name] - getattr(exact, name)).max() < tol * scale, name


def test_plots_are_written(capsys, planned, tmp_path):
    pytest.importorskip("matplotlib")
    _, path = planned
    plot, binding = tmp_path / "a.png", tmp_path / "b.png"
    code, _, _ = run(capsys, "audit", SCARA, str(path), "--plot", str(plot), "--binding-plot",
                     str(binding), "--quiet")
    assert code == 0
    assert plot.stat().st_size > 10_000 and binding.stat().st_size > 10_000


def _bad(header, rows):
    return header, np.array(rows, dtype=float)


@pytest.mark.parametrize("case, expected", [
    ("unknown", "joint 'elbow', which robot"),
    ("missing", "no column 'joint2.q'"),
    ("backwards", "not strictly increasing"),
    ("nan_time", "column 't' has the non-finite value nan"),
    ("single", "1 sample(s)"),
])
def test_bad_trajectory_is_one_line_exit_2_nothing_written(capsys, tmp_path, case, expected):
    t = np.linspace(0.0, 1.0, 8)
    q = np.column_stack([0.1 * t, -0.1 * t])
    header, data = ["t", "joint1.q", "joint2.q"], np.column_stack([t, q])
    if case == "unknown":
        header = ["t", "joint1.q", "elbow.q"]
    elif case == "missing":
        header, data = ["t", "joint1.q"], data[:, :2]
    elif case == "backwards":
        data[3, 0] = data[2, 0]
    elif case == "nan_time":
        data[4, 0] = np.nan
    elif case == "single":
        data = data[:1]
    path = write(tmp_path / "bad.csv", header, data)
    plot = tmp_path / "plot.png"
    code, out, err = run(capsys, "audit", SCARA, str(path), "--plot", str(plot), "--quiet")
    assert code == 2
    assert expected in err and str(path) in err
    assert len(err.strip().splitlines()) == 1 and out == ""
    assert not plot.exists()
