"""The spline NLP against known optima, against itself under other settings, and against an
independent re-evaluation of its constraints with numeric Pinocchio."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from exact_model import solution_exact_ratios
from problems import SCARA_TASK3, double_integrator

import emtraj
from emtraj.errors import TaskError


@pytest.fixture(scope="module")
def task3_min_time(scara_task3_plan):
    return scara_task3_plan


def test_double_integrator_approaches_bang_bang_from_above(tmp_path):
    current, distance = 4.0, 1.0
    robot = emtraj.load_robot(double_integrator(tmp_path / "di", current))
    bang_bang = 2.0 * math.sqrt(distance / current)  # 1.0 s
    durations = []
    for segments in (2, 4, 8):
        solution = emtraj.plan(robot, [0.0], [distance], mu=1.0, segments=segments)
        assert solution.feasible, f"{segments} segments: {solution.audit.violations}"
        durations.append(solution.duration)
    # A rest-to-rest spline with zero end accelerations can never reach the bang-bang time;
    # AUDIT slack: the audit admits ratios up to 1 + 1e-3, i.e. T may be up to ~0.05 % short.
    slack = 1.0 - 0.5e-3
    for segments, duration in zip((2, 4, 8), durations, strict=True):
        assert duration >= bang_bang * slack, f"{segments} segments beat bang-bang: {duration}"
    # More segments, more freedom: T decreases (a 1e-6 s allowance for solver tolerance) ...
    assert all(a >= b - 1e-6 for a, b in zip(durations, durations[1:], strict=False)), durations
    # ... and 8 quintic segments get within 10 % of the bang-bang time (measured: see README).
    assert durations[-1] <= 1.10 * bang_bang, durations


def test_minimum_time_is_faster_and_hungrier_than_minimum_energy(scara):
    fast = emtraj.plan(scara, *SCARA_TASK3, mu=1.0, segments=3)
    frugal = emtraj.plan(scara, *SCARA_TASK3, mu=0.0, segments=3)
    assert fast.duration < frugal.duration, (fast.duration, frugal.duration)
    assert fast.energy > frugal.energy, (fast.energy, frugal.energy)
    assert fast.feasible and frugal.feasible


def test_scara_task3_minimum_time_is_audit_feasible(task3_min_time):
    solution = task3_min_time
    assert solution.feasible, solution.audit.violations
    worst = solution.audit.worst()
    # A minimum-time move rides at least one limit (within the audit tolerance).
    assert 0.99 <= worst.ratio <= 1.0 + 1e-3, worst
    assert solution.audit.n_points >= 20 * (solution.stats.grid_points - 1)
    # Within 0.5 % of the paper's 0.912 s (Table 4), and not more than 1 % under the 0.887 s
    # measured under the exact friction model (issue 9). The NLP has local optima near there,
    # 0.887, 0.904 and 0.916 s; which one IPOPT ends at follows the machine's floating point
    # (0.887 s where issue 9 measured it, 0.9043 s on an AMD EPYC machine on 2026-12-23, 0.9156 s
    # on another on 2026-12-24, with the code before and after issue 28 alike).
    assert 0.99 * 0.887 <= solution.duration < 1.005 * 0.912, solution.duration


def test_independent_recheck_with_numeric_pinocchio(scara, task3_min_time):
    """Currents and voltages rebuilt from pinocchio.rnea, F_c·sign(q̇) and finite differences,
    not CasADi; and every worst ratio of the audit re-found by tests/exact_model.py (numeric
    Pinocchio, the exact friction model: sign(q̇) moving, both extremes at rest)."""
    solution = task3_min_time
    model, data = scara.model, scara.model.createData()
    motors = scara.motor_parameters
    rng = np.random.default_rng(7)
    h = 1e-6  # central-difference step [s] for dI/dt
    flips = np.array([f.time for f in solution.audit.flips])

    def current_at(time, sign):
        s = solution.evaluate(time)
        q, qd, qdd = s.q[0], s.qd[0], s.qdd[0]
        tau = pin.rnea(model, data, q, qd, qdd)
        tau = tau + scara.coulomb_friction * sign + scara.viscous_friction * qd
        return tau / (motors.gear_ratio * motors.torque_constant), qd

    for t in np.sort(rng.uniform(h, solution.duration - h, 200)):
        if flips.size and np.min(np.abs(flips - t)) < 10 * h:
            continue  # dI/dt excludes the friction flip: no difference across it
        sign = np.sign(solution.evaluate(t).qd[0])
        current, qd = current_at(t, sign)
        # the smooth part's rate: the same friction sign on both sides
        rate = (current_at(t + h, sign)[0] - current_at(t - h, sign)[0]) / (2 * h)
        voltage = motors.inductance * rate + motors.resistance * current \
            + motors.torque_constant * motors.gear_ratio * qd
        # FD error of dI/dt ~ h² I''' ≈ 1e-12 · 1e6 A/s³; 1e-4 relative is ample.
        s = solution.evaluate(t)
        np.testing.assert_allclose(s.current[0], current, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(s.voltage[0], voltage, rtol=1e-4, atol=1e-4)
        assert np.all(np.abs(current) <= motors.current_limit * (1 + 1e-3)), (t, current)
        assert np.all(np.abs(voltage) <= motors.voltage_limit * (1 + 1e-3) + 1e-4), (t, voltage)
    # the exact model at 4001 even times agrees with the audit's worst ratios (the audit's grid
    # is finer and holds the closed-form extrema and velocity roots: each grid misses what lies
    # between its points, O(h²) ~ 1e-6 here; the even grid may miss a peak by up to 2e-3). The
    # RMS current is an integral: the two grids' quadratures differ by their own O(h²) error
    # (1.6e-5 of the ratio on the 0.9156 s plan), so it is compared to 5e-5.
    independent = solution_exact_ratios(solution)
    for name, check in solution.audit.worst_by_constraint().items():
        above = 5e-5 if check.over_the_move else 1e-5
        assert independent[name] <= check.ratio + above, (name, independent[name], check.ratio)
        assert independent[name] >= check.ratio - 2e-3, (name, independent[name], check.ratio)


def test_boundary_conditions_and_holding_after_the_move(task3_min_time):
    s = task3_min_time
    start = s.evaluate(0.0)
    end = s.evaluate(s.duration)
    later = s.evaluate(s.duration + 1.0)
    np.testing.assert_allclose(start.q[0], SCARA_TASK3[0], atol=1e-12)
    np.testing.assert_allclose(end.q[0], SCARA_TASK3[1], atol=1e-12)
    for sample in (start, end, later):
        np.testing.assert_allclose(sample.qd[0], 0.0, atol=1e-10)
        np.testing.assert_allclose(sample.qdd[0], 0.0, atol=1e-9)
    np.testing.assert_allclose(later.q[0], SCARA_TASK3[1], atol=1e-12)


def test_sqp_agrees_with_ipopt(scara):
    ipopt = emtraj.plan(scara, *SCARA_TASK3, mu=0.6, segments=3)
    sqp = emtraj.plan(scara, *SCARA_TASK3, mu=0.6, segments=3, solver="sqp")
    # Both are local solvers on the same NLP from the same starts; 0.5 % covers a different
    # local optimum of equal quality, while a broken transcription would differ far more.
    assert sqp.feasible
    assert abs(sqp.cost - ipopt.cost) <= 5e-3 * ipopt.cost, (sqp.cost, ipopt.cost)


def test_the_nlp_is_built_once_and_resolved(scara):
    planner = emtraj.Planner(scara)
    first = planner.plan(*SCARA_TASK3, mu=1.0, segments=3)
    problems = planner.problems
    second = planner.plan([0.0, 0.0], [1.0, 0.5], mu=0.6, segments=3)
    assert first.stats.build_time > 0
    assert second.stats.build_time < 0.05 * first.stats.build_time, second.stats
    assert all(any(p is q for q in planner.problems) for p in problems)
    assert second.feasible


def test_cubic_spline_plans_too(scara):
    solution = emtraj.plan(scara, *SCARA_TASK3, mu=1.0, spline="cubic", segments=6)
    assert solution.feasible
    # The cubic's jerk, hence dI/dt and the voltage, jumps at its knots: the audit must see the
    # left side of every knot too (read here 1e-7 s before it, from the left segment).
    voltage_limit = scara.motor_parameters.voltage_limit
    left = solution.evaluate(solution.knots[1:-1] - 1e-7)
    worst_left = np.max(np.abs(left.voltage) / voltage_limit)
    assert solution.audit.worst("voltage").ratio >= worst_left - 1e-6, worst_left
    assert solution.control_points.shape == (7, 2)
    # The paper's cubic with 6 segments reached 0.899 s (Table 3); ours, audited on the dense
    # grid, 0.973 s (see the README's reproduction table): within 10 % of the paper's.
    assert solution.duration < 1.10 * 0.899, solution.duration


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"start": [0.0], "goal": [0.1, 0.2]}, "has 1 joint values"),
        ({"start": [0.0, 4.0], "goal": [0.1, 0.2]}, "joint 'joint2' at 4"),
        ({"goal": [0.1, -3.5]}, "the goal puts joint 'joint2' at -3.5"),
        ({"mu": 1.5}, "μ must be in [0, 1]"),
        ({"spline": "septic"}, "unknown spline kind 'septic'"),
        ({"spline": "cubic", "segments": 2}, "at least 3 segments"),
        ({"segments": 0}, "at least 1 segment (got 0)"),
        ({"solver": "snopt"}, "unknown solver 'snopt'"),
        ({"goal": [0.0, 0.0]}, "the start and the goal are the same"),
        ({"mu": True}, "μ must be in [0, 1]"),
    ],
)
def test_bad_tasks_are_refused_with_the_joint_and_value(scara, kwargs, message):
    args = {"start": [0.0, 0.0], "goal": [0.1, 0.2], **kwargs}
    with pytest.raises(TaskError) as caught:
        emtraj.plan(scara, args.pop("start"), args.pop("goal"), **args)
    assert message in str(caught.value)


def test_a_motor_sizing_study_resolves_without_rebuilding(scara):
    """Stronger motors (more current, same gear) make the move faster, on the same NLP."""
    import dataclasses

    planner = emtraj.Planner(scara)
    base = planner.plan(*SCARA_TASK3, mu=1.0, segments=3)
    stronger = dataclasses.replace(
        scara.motor_parameters, current_limit=1.5 * scara.motor_parameters.current_limit
    )
    faster = planner.plan(*SCARA_TASK3, mu=1.0, segments=3, motors=stronger)
    assert faster.stats.build_time < 0.05 * base.stats.build_time, faster.stats
    assert faster.duration < base.duration, (faster.duration, base.duration)
    assert faster.feasible
    np.testing.assert_array_equal(faster.motors.current_limit, stronger.current_limit)
    # The audit holds it to the motors it was planned for, not the shipped ones.
    assert faster.audit.worst("current").ratio <= 1 + 1e-3
    # Gear ratios are parameters too (tests/test_parametric_drives.py); motor data for
    # another number of joints are not motor data of this robot.
    with pytest.raises(TaskError, match="motors.gear_ratio has 3 values"):
        planner.plan(*SCARA_TASK3, segments=3, motors=dataclasses.replace(
            scara.motor_parameters, gear_ratio=np.ones(3)))
