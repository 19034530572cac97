"""Progress: the stages load_robot and Planner.plan report, the compile's estimate, and what the
command line prints on a terminal, off one, and with --quiet.
"""

from __future__ import annotations

import io
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import emtraj
from emtraj.cli import main
from emtraj.support.codegen import compiled
from emtraj.support.progress import Stage, StderrReporter, reporting

SCARA = str(Path(__file__).resolve().parent.parent / "robots" / "scara_irccyn")


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_load_and_plan_report_their_stages():
    stages: list[Stage] = []
    robot = emtraj.load_robot(SCARA, progress=stages.append)
    assert [s.name for s in stages] == ["urdf"] and "robot.urdf" in stages[0].message
    stages.clear()
    emtraj.Planner(robot).plan((0.0, -np.pi / 4), (2 * np.pi / 3, np.pi / 4), segments=[3, 4],
                               progress=stages.append)
    names = [s.name for s in stages]
    assert names[0] == "segments" and stages[0].message.endswith("(1 of 2)")
    assert stages[0].fraction == 0.0
    assert names.count("segments") == 2 and names.count("nlp") >= 2
    assert names.count("start") >= 8  # four starts per segment count
    assert all(isinstance(s, Stage) for s in stages)


def test_compile_reports_an_estimate_and_completion(tmp_path, monkeypatch):
    monkeypatch.setenv("EMTRAJ_CACHE_DIR", str(tmp_path))
    x = ca.SX.sym("x", 60)
    expression = ca.vertcat(*[ca.sin(x[i] * x[j]) + ca.cos(x[i] - x[j])
                              for i in range(60) for j in range(i, min(i + 6, 60))])
    f = ca.Function("progress_probe", [x], [expression, ca.jacobian(expression, x)])
    assert f.n_instructions() > 2000
    stages: list[Stage] = []
    with reporting(stages.append):
        (g,) = compiled([f])
    compile_stages = [s for s in stages if s.name == "compile"]
    assert compile_stages, "no compile stage reported"
    assert "progress_probe" in compile_stages[0].message
    assert compile_stages[0].estimate_s is not None and compile_stages[0].estimate_s > 0
    assert compile_stages[-1].fraction == 1.0
    arg = np.linspace(0.1, 1.0, 60)
    np.testing.assert_allclose(np.asarray(g(arg)[0]), np.asarray(f(arg)[0]), rtol=1e-14)


def test_small_functions_stay_in_the_virtual_machine(tmp_path, monkeypatch):
    monkeypatch.setenv("EMTRAJ_CACHE_DIR", str(tmp_path))
    x = ca.SX.sym("x", 3)
    f = ca.Function("tiny", [x], [ca.sin(x) * x])
    assert compiled([f])[0] is f
    assert not list(tmp_path.glob("*.so"))


def test_reporter_off_a_terminal_writes_one_line_per_stage():
    stream = io.StringIO()
    reporter = StderrReporter(stream)
    assert not reporter.live
    reporter(Stage("compile", "compiling em_jac", 0.0, 12.0))
    reporter(Stage("compile", "compiling em_jac", 0.5, 12.0))
    reporter(Stage("compile", "compiling em_jac", 1.0, 12.0))
    reporter(Stage("start", "start 1 of 4"))
    reporter("a plain message")
    assert stream.getvalue().splitlines() == [
        "emtraj: compiling em_jac (about 12 s)", "emtraj: start 1 of 4", "emtraj: a plain message"]


def test_reporter_on_a_terminal_redraws_one_line_with_a_bar():
    stream = Tty()
    reporter = StderrReporter(stream)
    assert reporter.live
    reporter(Stage("compile", "compiling", 0.25, 8.0))
    reporter(Stage("compile", "compiling", 0.5, 8.0))
    reporter(Stage("start", "start 1 of 4"))
    reporter.close()
    text = stream.getvalue()
    assert text.count("\r") == 3 and text.count("\n") == 2
    assert "[#####" in text and " 50 %" in text and "(about 8.0 s)" in text


def test_cli_prints_stages_on_stderr_and_quiet_silences_them(capsys):
    argv = ["plan", SCARA, "--task", "3", "--segments", "3", "--summary-json"]
    assert main(argv) == 0
    err = capsys.readouterr().err.splitlines()
    assert err and all(line.startswith("emtraj: ") for line in err)
    assert any("3 segments: start 1 of 4" in line for line in err)
    assert any("reading robot.urdf" in line for line in err)
    assert main([*argv, "--quiet"]) == 0
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("fraction", [None, 0.3])
def test_stage_text_says_the_estimate(fraction):
    assert str(Stage("compile", "compiling", fraction, 42.0)) == "compiling (about 42 s)"
    assert str(Stage("nlp", "building")) == "building"
