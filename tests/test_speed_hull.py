"""The speed hull (emtraj.transcription.hull): the motor-speed limit on a B-spline's derivative
control points, checked against SciPy's BSpline, a dense evaluation of the curve, and a plan
that cruises at the limit.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import BSpline
from test_derivatives import assert_equal_to_casadis, random_point

import emtraj
from emtraj.constraints import DEFAULT_CONSTRAINTS, MotorSpeed
from emtraj.errors import SolverOptionError
from emtraj.ocp import Task
from emtraj.planning.planner import StartingGuess, planner_for
from emtraj.splines.bspline import BSplineFamily
from emtraj.transcription import HullBasis, SpeedHull
from emtraj.transcription.carry import carried_multipliers

ROBOTS = Path(__file__).resolve().parent.parent / "robots"

#: The constraints of eq. (14) without the RMS current (the adaptive levels' NLP).
INSTANT = tuple(c for c in DEFAULT_CONSTRAINTS if not c.over_the_move)

UNEVEN = [0.0, 0.1, 0.15, 0.4, 0.42, 0.7, 1.0]


@pytest.fixture(scope="module")
def scara():
    return emtraj.load_robot(ROBOTS / "scara_irccyn")


def slow_motors(robot):
    """The SCARA's motors at 30 % of their speed: task 2 becomes speed-bound on both joints."""
    m = robot.motor_parameters
    return dataclasses.replace(m, max_motor_speed=np.asarray(m.max_motor_speed) * 0.3)


def test_derivative_control_points_equal_scipys():
    family = BSplineFamily(5, UNEVEN, 2)
    waypoints = np.random.default_rng(0).normal(size=(family.n_waypoints, 2))
    curve = BSpline(family.knot_vector, family.bspline_control_points(waypoints), 5)
    mine = family.derivative_control_matrix @ waypoints
    np.testing.assert_allclose(mine, curve.derivative().c[:len(mine)], rtol=0, atol=1e-12)


def test_the_sub_span_hull_bounds_the_speed_and_is_tighter_than_the_spans_own():
    family = BSplineFamily(5, UNEVEN, 2)
    waypoints = np.random.default_rng(1).normal(size=(family.n_waypoints, 1))
    basis = HullBasis.of(family)
    d = basis.matrix @ waypoints[:, 0]
    tau = np.linspace(0.0, 1.0, 20001)
    speed = family.basis(tau, 1) @ waypoints[:, 0]
    # p'(τ) lies between the control points that act at τ (the convex-hull property; the two
    # at either end that eq. 13 fixes at 0 are left out of the basis)
    for i in range(0, tau.size, 97):
        acting = np.append(d[(basis.support[:, 0] <= tau[i]) & (basis.support[:, 1] >= tau[i])],
                           0.0)
        assert acting.min() - 1e-9 <= speed[i] <= acting.max() + 1e-9
    # ... and the sub-spans' hull exceeds the curve far less than the spans' own control points
    own = family.derivative_control_matrix @ waypoints[:, 0]
    peak = np.max(np.abs(speed))
    assert np.max(np.abs(d)) >= peak - 1e-9
    assert np.max(np.abs(d)) - peak < 0.25 * (np.max(np.abs(own)) - peak)
    # the Greville abscissae lie in their supports
    assert np.all((basis.greville >= basis.support[:, 0]) & (basis.greville <= basis.support[:, 1]))


def test_the_hull_widens_by_spans_and_merges_them():
    s = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    hull = SpeedHull().widened(s, 1, [0.3, 0.6])
    assert hull.intervals == ((1, 0.25, 0.75),)
    hull = hull.widened(s, 0, [0.1]).widened(s, 1, [0.8])
    assert hull.intervals == ((0, 0.0, 0.25), (1, 0.25, 1.0))
    assert hull.joints == (0, 1)
    np.testing.assert_array_equal(hull.covers(1, np.array([0.2, 0.25, 0.9, 1.0])),
                                  [False, True, True, True])
    assert not SpeedHull() and hull


@pytest.mark.parametrize("spline, intervals, constraints, fragment", [
    (emtraj.make_spline("quintic", 3), ((0, 0.0, 0.5),), INSTANT, "needs a B-spline family"),
    (BSplineFamily.uniform(4), ((2, 0.0, 0.5),), INSTANT, "joint index in 0 .. 1"),
    (BSplineFamily.uniform(4), ((0, 0.5, 0.5),), INSTANT, "0 <= start < end <= 1"),
    (BSplineFamily.uniform(4), ((0, 0.0, 0.5),),
     tuple(c for c in INSTANT if not isinstance(c, MotorSpeed)), "no motor-speed limit"),
])
def test_a_hull_the_nlp_cannot_take_is_refused(scara, spline, intervals, constraints, fragment):
    ocp = emtraj.OptimalControlProblem(scara, constraints)
    with pytest.raises(SolverOptionError, match=fragment):
        emtraj.SplineTranscription(ocp, spline, 4, speed_hull=SpeedHull(intervals))


def test_the_hull_rows_are_the_speed_on_the_control_points(scara):
    ocp = emtraj.OptimalControlProblem(scara, INSTANT)
    family = BSplineFamily(5, UNEVEN, 2)
    hull = SpeedHull(((0, 0.15, 0.7),))
    nlp = emtraj.SplineTranscription(ocp, family, 4, speed_hull=hull)
    rng = np.random.default_rng(2)
    start, goal = rng.uniform(-1.0, 1.0, (2, 2))
    motors = scara.motor_parameters
    x = np.concatenate([[1.3], rng.uniform(-1.0, 1.0, nlp.n_free)])
    g = np.asarray(nlp._g(x, nlp.parameters(Task(start, goal, 1.0), motors))).ravel()
    waypoints = np.vstack([start, x[1:].reshape(2, -1).T, goal])
    matrix, tau = hull.rows(HullBasis.of(family), 0)
    expected = (matrix @ waypoints[:, 0]) * motors.gear_ratio[0] / (
        1.3 * motors.max_motor_speed[0])
    (block,) = [b for b in nlp.blocks if b.kind == "hull"]
    assert block.joint == 0 and block.constraint == MotorSpeed.name
    np.testing.assert_allclose(g[block.first:block.last], expected, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(nlp.hull_tau(0), tau)
    assert nlp.hull_tau(1).size == 0
    # the grid rows of the motor speed of joint 0 are unbounded where the hull holds them
    bounds = nlp.bounds()
    (grid,) = [b for b in nlp.blocks if b.kind == "grid" and b.constraint == MotorSpeed.name
               and b.joint == 0]
    free = np.isinf(bounds["ubg"][grid.first:grid.last])
    np.testing.assert_array_equal(free, (nlp.tau >= 0.15) & (nlp.tau <= 0.7))


def test_pointwise_derivatives_take_the_hull_rows(scara):
    ocp = emtraj.OptimalControlProblem(scara, INSTANT)
    nlp = emtraj.SplineTranscription(ocp, BSplineFamily(5, UNEVEN, 2), 4,
                                     speed_hull=SpeedHull(((0, 0.1, 0.42), (1, 0.7, 1.0))))
    assert nlp.pointwise_available
    x, p, lam_f, lam_g = random_point(nlp, 3)
    assert_equal_to_casadis(nlp.pointwise_functions(), nlp, x, p, lam_f, lam_g)


def test_hull_multipliers_carry_to_a_finer_family(scara):
    ocp = emtraj.OptimalControlProblem(scara, INSTANT)
    coarse_family = BSplineFamily.uniform(4)
    hull = SpeedHull(((1, 0.25, 0.75),))
    coarse = emtraj.SplineTranscription(ocp, coarse_family, 4, speed_hull=hull)
    fine = emtraj.SplineTranscription(
        ocp, coarse_family.with_breakpoints(np.linspace(0.0, 1.0, 9)), 4, speed_hull=hull)
    rows = coarse.blocks[-1].last
    lam_g = np.zeros(rows)
    (block,) = [b for b in coarse.blocks if b.kind == "hull"]
    lam_g[block.first:block.last] = np.random.default_rng(4).uniform(0.0, 1.0, block.last
                                                                     - block.first)
    _, carried = carried_multipliers(fine, coarse, np.zeros(1 + coarse.n_free), lam_g)
    (mine,) = [b for b in fine.blocks if b.kind == "hull"]
    assert mine.last - mine.first > block.last - block.first
    # the multipliers are masses at the rows' Greville abscissae, each spread over its cell
    # (half-way to its neighbours): the new rows hold at least the old cells that lie within
    # theirs, and no more than the old total
    new, old = fine.hull_tau(1), coarse.hull_tau(1)
    edges = np.concatenate([[old[0]], 0.5 * (old[1:] + old[:-1]), [old[-1]]])
    within = (edges[:-1] >= new[0]) & (edges[1:] <= new[-1])
    total = carried[mine.first:mine.last].sum()
    assert lam_g[block.first:block.last][within].sum() - 1e-12 <= total <= lam_g.sum() + 1e-12
    assert np.all(carried[mine.first:mine.last] >= 0.0)
    assert np.count_nonzero(carried) == mine.last - mine.first  # the grid rows had none


def solve_slow(scara, start, goal, segments, **kwargs):
    """One uniform B-spline family of the SCARA with 30 % motor speeds, as a level solves it."""
    planner = planner_for(scara)
    motors = slow_motors(scara)
    task = planner.check_task(start, goal, 1.0, motors)
    family = BSplineFamily.uniform(segments)
    guess = planner.starting_guess(family, task, motors, StartingGuess("minimum_jerk", 1.0), 0)
    return planner.solve_family(task, family, 6, [guess], motors=motors, tightening="local",
                                lazy_means=True, warm=True, **kwargs)


def test_a_speed_bound_b_spline_plan_cruises_at_the_limit_under_a_hull(scara):
    run = solve_slow(scara, (0.0, 0.0), (math.pi, 0.0), 4, hull_after=0)
    audit = run.solution.audit
    assert audit.feasible
    # the audit found the speed exceeded between grid points on the first solve: the hull
    # repaired it on the spans that held the excess, on both joints
    assert run.solution.stats.refinements >= 1
    assert run.speed_hull.joints == (0, 1)
    assert run.problem.speed_hull == run.speed_hull
    # ... so that the plan cruises at the limit (a tightened grid stops short of it: 0.9986)
    speed = audit.worst_by_constraint()["motor_speed"]
    assert 0.9999 <= speed.ratio <= 1.0 + MotorSpeed.tolerance
    # the limits that set T_f name the motor speed at the hull rows' times (their control
    # points' Greville abscissae), not over the whole move
    times = run.problem.row_times(run.solution.duration)
    hull_times = np.concatenate([times[("hull", j)] for j in run.speed_hull.joints])
    ends = np.array([t for s in run.solution.binding if s.constraint == MotorSpeed.name
                     for t in (s.t_start, s.t_end)])
    assert ends.size
    assert np.min(np.abs(ends[:, None] - hull_times[None, :])) < 1e-12
    assert np.all(ends < run.solution.duration)


@pytest.mark.parametrize("hull_after, hull_joints, repairs", [(1, (1,), 2), (None, (), None)])
def test_by_default_the_hull_comes_after_one_tightening(scara, hull_after, hull_joints, repairs):
    """SCARA task 1 with 30 % motor speeds on 10 spans: the elbow's speed is exceeded between
    grid points, tightened once, and exceeded again: the default (one tightening) then takes
    the hull on the span that holds the excess; without the hull the grid is tightened on."""
    run = solve_slow(scara, (0.0, -math.pi / 4), (2 * math.pi / 3, math.pi / 4), 10,
                     hull_after=hull_after)
    assert run.solution.feasible
    assert run.speed_hull.joints == hull_joints
    if repairs is not None:
        assert run.solution.stats.refinements == repairs
        (interval,) = run.speed_hull.intervals
        assert math.isclose(interval[2] - interval[1], 0.1)  # one span of ten
