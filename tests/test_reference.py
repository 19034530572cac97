"""Tests of emtraj.reference.refinement: the fine-mesh, jerk-controlled optimal-control reference.

1. A unit-inertia double integrator under a torque bound a, whose minimum rest-to-rest time over
   a distance d is the bang-bang 2·sqrt(d/a): the reference must approach it from above.
2. The SCARA's task 3 at μ = 1 (Chettibi & Lemoine 2007, Table 2): the reference must lie below
   the spline plans (a smaller trajectory family) and, for the quintic, not far below.
3. The same task at μ = 0.2: a lower cost than the spline's, and a longer move than at μ = 1.

Every tolerance is named and explained where it is defined.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest
from problems import double_integrator

import emtraj
from emtraj.reference.refinement import ReferenceSolution, reference_solution

ROBOTS = Path(__file__).resolve().parents[1] / "robots"

#: IPOPT solves to tol = 1e-8 and its constraint violation at the end is ~1e-10, so a node can
#: exceed the torque bound by ~1e-10 relative and T fall below the bang-bang time by about as
#: much; 1e-6 (relative) leaves a wide margin and is still far below any discretisation effect.
TOL_SOLVER = 1e-6
#: With q̈(0) = q̈(T) = 0 and piecewise-constant jerk the acceleration needs one interval to rise
#: to a and one to fall back, so T exceeds 2·sqrt(d/a) by about one interval h: measured
#: T_N ≈ 2·sqrt(d/a)·(1 + 1/N), 0.31 % at N = 320. 2 % is the brief's bound on the finest mesh.
TOL_BANG_BANG = 0.02
#: Refining N -> 2N keeps every old node and jerk (the old trajectory is feasible on the new mesh;
#: for the double integrator the node constraints are exact since q̈ is linear between nodes),
#: so T may not rise, up to the solver's tolerance on T (absolute, in s).
TOL_MONOTONE = 1e-6
#: The spline plans of emtraj.plan are dense-audited and in a smaller family, so the reference
#: (constraints at the nodes only) lies below them; the brief bounds the gap by 15 % for the
#: quintic with 5 segments (measured 9.1 %: T_ref 0.8053 s against 0.8862 s).
TOL_CUBIC_GAP = 0.20  # the cubic's smaller family: 17 % measured on task 3 (README)
TOL_SPLINE_GAP = 0.15
#: Costs are compared directly: the spline's J is its dense-audited value, the reference's the
#: trapezoid on its nodes; 1e-6 s absorbs the solvers' tolerances only.
TOL_COST = 1e-6

TASK3 = ([0.0, math.pi / 6], [math.pi / 4, 0.0])

def unit_inertia_robot(folder: Path, a: float, speed: float = 1e6):
    """The one-joint unit-inertia robot of tests/problems.py: current (= torque) bound a [A],
    motor-speed bound ``speed`` [rad/s]."""
    return emtraj.load_robot(double_integrator(folder, a, speed))


@pytest.fixture(scope="module")
def scara_mu1(scara) -> ReferenceSolution:
    """Task 3 at μ = 1 from the default minimum-jerk guess."""
    return reference_solution(scara, *TASK3, mu=1.0)


def test_double_integrator_approaches_bang_bang(tmp_path):
    a, d = 2.0, 1.0
    ref = reference_solution(unit_inertia_robot(tmp_path, a), [0.0], [d], mu=1.0)
    bang_bang = 2.0 * math.sqrt(d / a)
    case = f"double integrator a={a} d={d}: history {ref.history}, bang-bang {bang_bang:.6f} s"

    assert ref.intervals == ref.history[-1][0], case
    assert ref.duration >= bang_bang * (1.0 - TOL_SOLVER), case
    assert ref.duration <= bang_bang * (1.0 + TOL_BANG_BANG), case
    durations = np.array([t for _, t, _ in ref.history])
    assert np.all(np.diff(durations) <= TOL_MONOTONE), case
    # the bound binds: the node currents reach ±a (the motor model is the double integrator)
    assert np.max(np.abs(ref.current)) == pytest.approx(a, rel=TOL_SOLVER), case
    assert ref.q[0, 0] == pytest.approx(0.0, abs=TOL_SOLVER), case
    assert ref.q[-1, 0] == pytest.approx(d, abs=TOL_SOLVER), case
    # the exact piecewise cubic passes through its own nodes (evaluation is exact arithmetic
    # of the same polynomials, so only rounding: TOL_SOLVER is ample)
    assert np.allclose(ref.evaluate(ref.t)["q"], ref.q, atol=TOL_SOLVER), case


def test_infeasible_task_raises(tmp_path):
    # a motor-speed bound of 1e-3 rad/s makes a 1 rad move last >= 1000 s, beyond T <= 60 s
    robot = unit_inertia_robot(tmp_path, a=2.0, speed=1e-3)
    with pytest.raises(emtraj.InfeasibleTrajectoryError, match="did not converge"):
        reference_solution(robot, [0.0], [1.0], mu=1.0, max_intervals=20)


@pytest.mark.parametrize(("spline", "segments"), [("quintic", 5), ("cubic", 6)])
def test_scara_task3_below_spline(scara, scara_mu1, scara_task3_plan, spline, segments):
    # the quintic on 5 segments is the session's plan of task 3 (conftest.py)
    plan = (scara_task3_plan if (spline, segments) == ("quintic", 5)
            else emtraj.plan(scara, *TASK3, mu=1.0, spline=spline, segments=segments))
    ref = scara_mu1
    case = (f"SCARA task 3, mu=1, {spline} l={segments}: T_ref={ref.duration:.4f} s, "
            f"T_spline={plan.duration:.4f} s, history {ref.history}")
    assert ref.duration <= plan.duration, case
    assert ref.cost == pytest.approx(ref.duration, rel=TOL_SOLVER), case
    # The quintic is within 15 % of the optimum (9 % measured); the 6-segment cubic, with only
    # 3 free control points per joint, within 20 % (17 % measured: 0.975 s against 0.805 s).
    gap = TOL_SPLINE_GAP if spline == "quintic" else TOL_CUBIC_GAP
    assert ref.duration >= plan.duration * (1.0 - gap), case


def test_scara_task3_mu02_below_spline_cost(scara, scara_mu1):
    plan = emtraj.plan(scara, *TASK3, mu=0.2, spline="quintic", segments=5)
    ref = reference_solution(scara, *TASK3, mu=0.2, initial=plan)
    case = (f"SCARA task 3, mu=0.2, quintic l=5 start: J_ref={ref.cost:.5f} s, "
            f"J_spline={plan.cost:.5f} s, T_ref={ref.duration:.4f} s, "
            f"T_ref(mu=1)={scara_mu1.duration:.4f} s, history {ref.history}")
    assert ref.cost <= plan.cost + TOL_COST, case
    assert ref.duration > scara_mu1.duration, case
    energy = ref.meshes[-1].energy
    assert ref.cost == pytest.approx(0.2 * ref.duration + 0.8 * energy, rel=TOL_SOLVER), case


#: A budget is kept up to what cannot be interrupted: the IPOPT iteration under way when it ends
#: and the mesh's setup (~0.1 s for the SCARA on 160 intervals once built; the test below took
#: 2.0–2.7 s alone and 3.005 s once within the whole suite, at load 1, when it timed the first
#: build too, and 4.35 s in CI's second run of the suite, the installed package's).
TOL_BUDGET = 3.0  # s


def test_the_time_budget_stops_a_running_mesh(scara):
    # task 1 at μ = 1 on 160 intervals from the minimum-jerk guess: ~10 s measured (IPOPT's own
    # run); the budget of 1 s ends it, and a first mesh that did not finish is an error. The
    # first call builds (and may compile) the mesh's NLP, which no budget interrupts; the
    # second, timed, runs on it.
    budget = 1.0
    task1 = ([0.0, -math.pi / 4], [2 * math.pi / 3, math.pi / 4])
    for _ in ("build", "timed"):
        started = time.perf_counter()
        with pytest.raises(emtraj.InfeasibleTrajectoryError) as raised:
            reference_solution(scara, *task1, mu=1.0, first_intervals=160, max_intervals=160,
                               max_wall_time=budget)
        assert raised.value.statuses == ("User_Requested_Stop",)
    assert time.perf_counter() - started <= budget + TOL_BUDGET
