"""Tests of emtraj.planning.gap: the optimality gap printed with a plan (issue 10, item 2).

The reference is an estimate of the optimum, not a bound (docs/reference.md): a finite mesh lies
above its limit by about its last change, so the gap must be non-negative up to that stated
tolerance. The independent figures are the SCARA's fine-mesh optimum of task 3 (Chettibi &
Lemoine 2007, Table 2; T = 0.8040 s at N = 1280, mesh-converged to 0.015 %, docs/reference.md)
and J = 0.568 s at μ = 0.6 (issue 10's table): a coarse mesh may not lie below them.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from problems import SCARA_TASK3

import emtraj
from emtraj.cli import main

ROBOTS = Path(__file__).resolve().parents[1] / "robots"

#: Task 3, μ = 1: T on 1280 intervals [s] (docs/reference.md), the estimate of the optimum.
OPTIMUM_T3 = 0.8040
#: Task 3, μ = 0.6: the optimum J [s] (issue 10, mesh-converged to about 0.1 %).
OPTIMUM_J3_MU06 = 0.568
#: A coarser mesh lies above the finest one; the optima above are given to 4 and 3 digits and
#: converged to ~0.1 %: 0.2 % below them would be a reference that is too good to be true.
TOL_OPTIMUM = 2e-3
#: The gap is 100 (plan/reference − 1) exactly as computed; the solvers' tolerance on T (1e-8)
#: leaves 1e-4 % of slack in the comparison with the stated tolerance.
TOL_SOLVER_PERCENT = 1e-4


@pytest.fixture(scope="module")
def scara():
    return emtraj.load_robot(ROBOTS / "scara_irccyn")


@pytest.fixture(scope="module")
def task3_plan(scara):
    return emtraj.plan(scara, *SCARA_TASK3, mu=1.0, segments=3)


def check_gap(gap: emtraj.OptimalityGap, plan: emtraj.Solution, optimum: float) -> None:
    case = repr(gap)
    assert gap.tolerance_percent is not None, case
    assert gap.gap_percent >= -gap.tolerance_percent - TOL_SOLVER_PERCENT, case
    assert gap.gap_percent == pytest.approx(100 * (gap.plan_value / gap.reference_value - 1))
    assert gap.reference_value >= optimum * (1 - TOL_OPTIMUM), case
    assert gap.nodes == gap.history[-1][0] + 1, case
    values = [v for _, v in gap.history]
    assert values == sorted(values, reverse=True), case  # each mesh holds the coarser one
    assert gap.mesh_change_percent == pytest.approx(
        100 * abs(values[-1] - values[-2]) / values[-2]), case
    assert gap.extrapolated is not None and gap.extrapolated < values[-1], case
    assert gap.wall_time > 0, case


def test_gap_task3_minimum_time(task3_plan):
    gap = task3_plan.optimality_gap(max_intervals=80)
    assert gap.quantity == "T_f"
    assert gap.plan_value == task3_plan.duration
    assert [n for n, _ in gap.history] == [20, 40, 80]
    check_gap(gap, task3_plan, OPTIMUM_T3)
    text = gap.describe()
    assert text.startswith(f"T_f within {gap.gap_percent:.2f} % of the estimated optimum (81 "
                           "nodes, mesh "), text


def test_gap_task3_mu_06_compares_the_cost(scara):
    plan = emtraj.plan(scara, *SCARA_TASK3, mu=0.6, segments=3)
    gap = emtraj.optimality_gap(plan, max_intervals=40)
    assert gap.quantity == "J"
    assert gap.plan_value == plan.cost
    check_gap(gap, plan, OPTIMUM_J3_MU06)
    assert gap.describe().startswith("J within "), gap.describe()


def test_gap_reference_failure_is_a_clear_error(task3_plan):
    with pytest.raises(emtraj.OptimalityGapError, match="fine-mesh reference failed.*plan"):
        task3_plan.optimality_gap(max_intervals=40, solver_options={"ipopt": {"max_iter": 1}})


def test_gap_bad_option_is_a_task_error(task3_plan):
    with pytest.raises(emtraj.TaskError, match="max_wall_time"):
        task3_plan.optimality_gap(max_wall_time=0.0)


def plan_args(*extra: str) -> list[str]:
    return ["plan", str(ROBOTS / "scara_irccyn"), "--task", "3", "--segments", "3", "--quiet",
            *extra]


def test_cli_gap_in_the_summary_json(capsys, tmp_path):
    # 8 s: the reference stops at its budget, past its first meshes (it reaches the mesh cap,
    # 321 nodes, in 16 s)
    code = main(plan_args("--gap", "--gap-budget", "8", "--summary-json"))
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads(captured.out)
    gap = summary["gap"]
    assert gap["quantity"] == "T_f" and gap["plan_s"] == summary["duration_s"]
    assert gap["gap_percent"] >= -gap["tolerance_percent"] - TOL_SOLVER_PERCENT, gap
    assert gap["reference_s"] >= OPTIMUM_T3 * (1 - TOL_OPTIMUM), gap
    assert gap["nodes"] == gap["history"][-1]["intervals"] + 1, gap
    assert gap["wall_s"] <= 8 * 1.5, gap  # the budget, up to the last IPOPT iteration


def test_cli_gap_failure_still_writes_the_plan(capsys, tmp_path):
    target = tmp_path / "plan.json"
    code = main(plan_args("--gap", "--gap-budget", "0.001", "--json", str(target)))
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "warning: no optimality gap: the fine-mesh reference's first mesh" in captured.err
    assert "--gap-budget" in captured.err
    assert "Traceback" not in captured.err
    assert "optimality gap:" not in captured.out
    assert f"wrote {target}" in captured.out
    assert emtraj.load_solution(target).feasible

    code = main(plan_args("--gap", "--gap-budget", "0.001", "--summary-json"))
    captured = capsys.readouterr()
    assert code == 0
    assert "time budget of 0.001 s" in json.loads(captured.out)["gap"]["error"]


def test_cli_gap_budget_must_be_positive(capsys):
    code = main(plan_args("--gap", "--gap-budget", "0"))
    assert code == 2
    assert "--gap-budget" in capsys.readouterr().err
