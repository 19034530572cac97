"""Issue 9's done-when: the plans of the README, of the reproduction and of the benchmarks keep
every limit under the exact friction model, re-checked independently (tests/exact_model.py:
numeric Pinocchio, F_c·sign(q̇) moving, both extremes in [−F_c, F_c] at rest).

A representative subset (the full set is ``benchmarks/benchmark_friction.py``): the README's
main job (task 1, μ = 0.6, default options: the adaptive family), Table 2's task 3 at μ = 1 with
the paper's quintic and its search over five segment counts, the UR5's folded move (the paper's
quintic on 3 segments at μ = 1), and one reproduction case per spline kind (Table 4's quintic
task 3 with 5 segments, Table 3's cubic task 3 with 6). The planner of ``emtraj.plan`` keeps its
NLPs for the whole session, so the builds are paid once.
"""

from __future__ import annotations

import numpy as np
import pytest
from exact_model import exact_ratios, solution_exact_ratios

import emtraj
from emtraj.planning.paper import TASKS

#: A ratio up to this passes (the audit's own tolerance, 1 + 1e-3).
LIMIT = 1.0 + 1e-3


def _worst_exact(solution: emtraj.Solution) -> dict[str, float]:
    """The exact model's worst ratios on 4001 even times and on the plan's own audit times
    (which hold t = 0, T_f and every closed-form root of q̇)."""
    even = solution_exact_ratios(solution)
    t = solution.audit_times()
    s = solution.evaluate(t)
    own = exact_ratios(solution.robot, solution.motors, t, s.q, s.qd, s.qdd, s.qddd)
    return {name: max(even[name], own[name]) for name in even}


def _assert_within(solution: emtraj.Solution, what: str) -> None:
    assert solution.feasible, (what, solution.audit.violations)
    worst = _worst_exact(solution)
    assert max(worst.values()) <= LIMIT, (what, worst)


@pytest.fixture(scope="module")
def default_plans(scara):
    """README's main job (the default, adaptive family) and Table 2's task 3 at μ = 1 with the
    paper's quintic and its search over segment counts (tasks 1 and 2 at μ = 1, on the paper's
    segment counts, are in ``benchmarks/benchmark_friction.py``)."""
    return {"README: task 1, μ = 0.6": emtraj.plan(scara, *TASKS[1], mu=0.6),
            "task 3, μ = 1": emtraj.plan(scara, *TASKS[3], mu=1.0, spline="quintic")}


def test_the_readme_and_table_2_plans_keep_their_limits(default_plans):
    for what, solution in default_plans.items():
        _assert_within(solution, what)


def test_the_ur5_folded_move_keeps_its_limits(ur5_folded_plan):
    _assert_within(ur5_folded_plan, "UR5 folded move")


def test_one_reproduction_case_per_spline_kind_keeps_its_limits(scara, scara_task3_plan):
    _assert_within(scara_task3_plan, "quintic, task 3, μ = 1, 5 segments")
    cubic = emtraj.plan(scara, *TASKS[3], mu=1.0, spline="cubic", segments=6)
    _assert_within(cubic, "cubic, task 3, μ = 1, 6 segments")


def test_the_start_counts_the_full_breakaway_friction(default_plans):
    """At t = 0 every joint is at rest: the audit's current there is |Γ_rigid| + F_c, which
    is what the exact model allows (here G = 0: the SCARA's axes are vertical)."""
    for what, solution in default_plans.items():
        robot = solution.robot
        start = solution.evaluate(0.0)
        k = solution.motors.gear_ratio * solution.motors.gear_efficiency \
            * solution.motors.torque_constant
        at_rest = (np.abs(robot.gravity_torque(start.q[0])) + robot.coulomb_friction) / k
        np.testing.assert_allclose(start.current_hi[0], at_rest, rtol=1e-12, err_msg=what)
        np.testing.assert_allclose(start.current_lo[0], -at_rest, rtol=1e-12, err_msg=what)
