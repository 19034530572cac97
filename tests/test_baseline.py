"""The constant-limit baseline (emtraj.planning.baseline): the double-S profile against its closed
forms
and a numerical integration, its B-spline against SciPy's, its limits against a hand
derivation, and the adaptive planner never slower than it (issue 10, item 4)."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest
import scipy.integrate
import scipy.interpolate
from conftest import UR5_DIR
from problems import double_integrator

import emtraj
from emtraj.errors import TaskError
from emtraj.model.robot import load_robot
from emtraj.planning import baseline
from emtraj.planning.adaptive import AdaptiveOptions, plan_adaptive
from emtraj.planning.planner import DEFAULT_STARTS, planner_for

# The double integrator's limits in the speed-bound case: v [rad/s], a [rad/s²], j [rad/s³]
SPEED, CURRENT, CURRENT_RATE = 1.5, 4.0, 400.0


def _limits(v: float, a: float, j: float) -> baseline.ConstantLimits:
    return baseline.ConstantLimits(np.array([v]), np.array([a]), np.array([j]))


@pytest.mark.parametrize("h, v, a, j, duration", [
    # cruise with the acceleration limit reached: T = h/v + v/a + a/j (hand derivation:
    # 2 T_a + T_v with T_a = a/j + v/a, T_v = h/v − T_a)
    (2.0, 1.5, 4.0, 400.0, 2.0 / 1.5 + 1.5 / 4.0 + 4.0 / 400.0),
    # cruise, the acceleration limit not reached (v j < a²): T = h/v + 2 sqrt(v/j)
    (2.0, 1.5, 40.0, 40.0, 2.0 / 1.5 + 2 * math.sqrt(1.5 / 40.0)),
    # jerk phases only (h < 2 a³/j²): T = 4 (h / (2 j))^(1/3)
    (1e-4, 1.5, 4.0, 400.0, 4 * (1e-4 / 800.0) ** (1 / 3)),
    # no cruise, the acceleration limit reached: T = 2 T_a, T_a = a/(2j) + sqrt(a²/(4j²) + h/a)
    (0.3, 1.5, 4.0, 400.0, 2 * (4.0 / 800.0 + math.sqrt(16.0 / 640000.0 + 0.3 / 4.0))),
])
def test_double_s_reaches_the_goal_in_its_closed_form_time(h, v, a, j, duration):
    profile = baseline.jerk_limited_profile(np.zeros(1), np.array([h]), _limits(v, a, j))
    assert profile.duration == pytest.approx(duration, rel=1e-12)
    t = np.linspace(0.0, profile.duration, 200_001)
    q, qd, qdd, qddd = (profile.evaluate(t, k)[:, 0] for k in range(4))
    # the derivatives integrate to one another (independent of the piecewise formulas; the
    # trapezoid rule misplaces each of the jerk's 8 steps by up to one sample)
    dt = t[1] - t[0]
    for lower, upper in ((qddd, qdd), (qdd, qd), (qd, q)):
        integral = scipy.integrate.cumulative_trapezoid(lower, t, initial=0.0) + upper[0]
        assert np.max(np.abs(integral - upper)) <= 8 * np.max(np.abs(lower)) * dt
    assert (q[0], qd[0], qdd[0]) == (0.0, 0.0, 0.0)
    assert q[-1] == pytest.approx(h, rel=1e-12)
    assert abs(qd[-1]) <= 1e-12 * v and abs(qdd[-1]) <= 1e-9 * a
    assert np.all(np.diff(q) >= 0.0)  # monotone: within the joint limits if its ends are
    assert qd.max() <= v * (1 + 1e-12)
    assert np.abs(qdd).max() <= a * (1 + 1e-12)
    assert np.abs(qddd).max() == pytest.approx(j, rel=1e-12)


def test_joints_are_stretched_to_the_slowest_and_a_joint_that_stays_stays():
    limits = baseline.ConstantLimits(np.array([1.5, 3.0, 1.0]), np.array([4.0, 9.0, 1.0]),
                                     np.array([400.0, 900.0, 1.0]))
    profile = baseline.jerk_limited_profile(np.array([0.0, 1.0, 0.5]),
                                            np.array([2.0, -1.0, 0.5]), limits)
    slowest = baseline.jerk_limited_profile(np.zeros(1), np.array([2.0]), _limits(1.5, 4, 400))
    assert profile.duration == slowest.duration
    t = np.linspace(0.0, profile.duration, 1001)
    q = profile.evaluate(t, 0)
    assert q[-1] == pytest.approx([2.0, -1.0, 0.5], abs=1e-12)
    assert np.all(q[:, 2] == 0.5) and np.all(profile.evaluate(t, 1)[:, 2] == 0.0)
    assert np.all(np.diff(q[:, 1]) <= 0.0)  # the second joint moves down, monotonically
    # time scaling by λ = T_i / T: the stretched joint's jerk is λ³ times its own
    own = baseline.jerk_limited_profile(np.zeros(1), np.array([2.0]), _limits(3.0, 9, 900))
    lam = own.duration / profile.duration
    assert np.abs(profile.evaluate(t, 3)[:, 1]).max() == pytest.approx(900.0 * lam**3)
    # the joint that sets T paces the move: its six interior switches, no other joint's
    starts = slowest.phase_starts[0]
    np.testing.assert_allclose(profile.pacing_switches, starts[1:-1] / starts[-1], rtol=1e-15)
    assert profile.breakpoints.size > profile.pacing_switches.size + 2
    with pytest.raises(TaskError, match="same configuration"):
        baseline.jerk_limited_profile(np.zeros(3), np.zeros(3), limits)


def _ur5():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the URDF's placeholder transmissions (test_real_arms)
        return load_robot(UR5_DIR)


@pytest.mark.parametrize("start, goal", [
    # the UR5's six joints (37 spans, some a few μs long) and its base+wrists swing
    ((0.5, -1.2, 1.0, -1.4, -1.57, 0.0), (-0.5, -1.8, 2.0, -0.6, -0.8, 1.0)),
    ((-1.5, -1.57, 1.57, -1.57, -1.57, -1.5), (1.5, -1.57, 1.57, -1.57, 1.43, 1.5)),
])
def test_the_bspline_is_the_profile_against_scipy(start, goal):
    robot = _ur5()
    limits = baseline.constant_limits(robot, robot.motor_parameters)
    profile = baseline.jerk_limited_profile(np.array(start), np.array(goal), limits)
    family, waypoints = baseline.as_bspline(profile)
    assert family.degree == 5 and np.all(family.continuity == 2)
    spline = scipy.interpolate.BSpline(family.knot_vector,
                                       family.bspline_control_points(waypoints), 5)
    s = family.knot_fractions
    rng = np.random.default_rng(3)
    # inside the spans (at a breakpoint the jerk steps: either side is right)
    tau = (s[:-1, None] + np.diff(s)[:, None] * rng.uniform(0.05, 0.95, (s.size - 1, 20))).ravel()
    t = tau * profile.duration
    # exact to rounding: the k-th derivative carries the control points' rounding (~1e-16 rad)
    # times (1/span)^k, and the shortest spans last 11–20 μs where two joints switch nearly
    # together
    for k, tolerance in enumerate((1e-12, 1e-9, 1e-5, 1e-3)):
        exact = profile.evaluate(t, k)
        ours = spline(tau, nu=k) / profile.duration**k
        scale = np.max(np.abs(exact))  # over all joints (some stay still)
        assert np.max(np.abs(ours - exact) / scale) <= tolerance, k



def test_constant_limits_of_the_double_integrator_by_hand(tmp_path):
    """Unit inertia, no gravity, K = N = η = 1: the speed is the motor's, the acceleration is
    what the peak current leaves after friction (Ī − F_c − F_v v̄), the jerk the current rate."""
    folder = double_integrator(tmp_path / "di", CURRENT, SPEED, coulomb=0.5, viscous=0.2,
                               current_rate=CURRENT_RATE)
    robot = emtraj.load_robot(folder)
    limits = baseline.constant_limits(robot, robot.motor_parameters)
    assert limits.speed == pytest.approx([SPEED])
    assert limits.acceleration == pytest.approx([CURRENT - 0.5 - 0.2 * SPEED], rel=1e-9)
    assert limits.jerk == pytest.approx([CURRENT_RATE], rel=1e-9)
    # a drive of twice the rotor inertia (J_m·N² = 1): the joint inertia doubles
    heavier = dataclasses.replace(robot.motor_parameters, rotor_inertia=np.array([1.0]))
    assert baseline.constant_limits(robot, heavier).jerk == pytest.approx([CURRENT_RATE / 2])
    weak = double_integrator(tmp_path / "weak", 1.0, SPEED, viscous=1.0)
    robot = emtraj.load_robot(weak)
    with pytest.raises(TaskError, match="joint 'axis'.*no constant acceleration limit"):
        baseline.constant_limits(robot, robot.motor_parameters)


def test_speed_bound_plan_is_never_slower_than_the_double_s(tmp_path):
    """On a speed-bound double integrator the double-S is the minimum time itself (speed,
    current and current-rate bounds of a triple integrator): the default plan ends at it, and
    is never slower (the baseline is its floor); the plan file rebuilds it exactly."""
    robot = emtraj.load_robot(double_integrator(tmp_path / "di", CURRENT, SPEED,
                                                current_rate=CURRENT_RATE))
    optimum = 2.0 / SPEED + SPEED / CURRENT + CURRENT / CURRENT_RATE
    solution = emtraj.plan(robot, [0.0], [2.0], mu=1.0, time_budget=20.0)
    peer = solution.metadata["baseline"]
    assert peer["feasible"] and peer["duration"] == pytest.approx(optimum, rel=1e-12)
    assert solution.feasible
    # the second stage (least energy within 0.1 % of the minimum time) stays under the
    # profile too, to the solver's bound relaxation (1e-7)
    assert optimum * (1 - 1e-3) <= solution.duration <= optimum * (1 + 2e-7)
    assert peer["used"] == (solution.stats.status == baseline.BASELINE_STATUS)
    path = solution.to_json(tmp_path / "plan.json")
    again = emtraj.load_solution(path, robot)
    t = np.linspace(0.0, solution.duration, 513)
    for name in ("q", "qd", "qdd", "qddd"):
        assert np.array_equal(getattr(again.evaluate(t), name), getattr(solution.evaluate(t), name))


def test_the_baseline_is_the_plan_when_the_refinement_stops_short():
    """The UR5 pan swing with no level past level 0 (max_segments = 3): the paper's quintic on
    3 segments is far slower than the constant-limit profile, which passes the audit: the plan
    is the profile, audited, with no second stage."""
    robot = _ur5()
    start, goal = (0.0, -1.57, 1.57, -1.57, -1.57, 0.0), (2.0, -1.57, 1.57, -1.57, -1.57, 0.0)
    solution = emtraj.plan(robot, start, goal, mu=1.0, max_segments=3,
                           starts=DEFAULT_STARTS[:1])
    levels = solution.metadata["levels"]
    assert len(levels) == 1 and levels[0]["duration"] > solution.duration
    assert solution.metadata["baseline"]["used"]
    assert solution.stats.status == baseline.BASELINE_STATUS
    assert solution.metadata["second_stage"]["applied"] is False
    assert solution.feasible
    again = emtraj.audit_trajectory(robot, solution)
    assert again.feasible and again.worst_by_constraint()["motor_speed"].ratio == pytest.approx(
        1.0, abs=1e-9)  # it cruises at the pan joint's motor-speed limit
    # the profile itself, independent of the planner: T of the slowest joint's double-S
    limits = baseline.constant_limits(robot, robot.motor_parameters)
    pan = baseline.jerk_limited_profile(np.zeros(1), np.array([2.0]), baseline.ConstantLimits(
        limits.speed[:1], limits.acceleration[:1], limits.jerk[:1]))
    assert solution.duration == pytest.approx(pan.duration, rel=1e-12)


def test_no_baseline_below_minimum_time_or_when_switched_off(tmp_path):
    robot = emtraj.load_robot(double_integrator(tmp_path / "di", CURRENT, SPEED,
                                                current_rate=CURRENT_RATE))
    planner = planner_for(robot)
    motors = robot.motor_parameters
    options = AdaptiveOptions(max_segments=3, second_stage=False)
    for mu, switched in ((0.5, options), (1.0, AdaptiveOptions(max_segments=3, baseline=False))):
        task = planner.check_task([0.0], [2.0], mu, motors)
        solution = plan_adaptive(planner, task, motors, options=switched,
                                 starts=DEFAULT_STARTS[:1])
        assert "baseline" not in solution.metadata
        assert solution.stats.status != baseline.BASELINE_STATUS


def test_a_baseline_that_fails_the_audit_says_where(scara):
    """SCARA task 1: the constant limits neglect the coupling, and the profile exceeds the
    current limit (what benchmarks/benchmark_toppra.py reports for it)."""
    planner = planner_for(scara)
    motors = scara.motor_parameters
    task = planner.check_task([0.0, -math.pi / 4], [2 * math.pi / 3, math.pi / 4], 1.0, motors)
    profile = baseline.jerk_limited_profile(task.start, task.goal,
                                            baseline.constant_limits(scara, motors))
    peer = baseline.constant_limit_solution(scara, profile, 1.0, motors, planner.constraints,
                                            planner.audit_friction, 6, 64)
    assert not peer.feasible
    assert peer.audit.violations[0].constraint == "current"


def test_the_command_line_says_the_plan_is_the_profile(capsys, tmp_path):
    """``emtraj plan`` on that move: the summary names the profile and the refinement's best,
    and the plan file holds the profile."""
    from emtraj.cli import main

    code = main(["plan", str(UR5_DIR), "--start", "0,-1.57,1.57,-1.57,-1.57,0",
                 "--goal", "2,-1.57,1.57,-1.57,-1.57,0", "--max-segments", "3",
                 "--json", str(tmp_path / "plan.json")])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "the constant-limit jerk-limited profile (a B-spline of degree 5, C2" in out
    assert "faster than the adaptive refinement's best" in out
    saved = emtraj.load_solution(tmp_path / "plan.json")
    assert saved.stats.status == baseline.BASELINE_STATUS and saved.feasible
    assert saved.metadata["baseline"]["used"] is True
