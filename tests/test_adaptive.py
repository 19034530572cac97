"""The adaptive default planner (issue 10): the B-spline family against SciPy, refinement that
never loses, exact position limits, the JSON round trip, the second stage at μ = 1, and the
command line's bad input."""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import time
import warnings

import numpy as np
import pytest
from problems import SCARA_TASK3
from scipy.interpolate import BSpline, PPoly

import emtraj
from emtraj.cli import main
from emtraj.cli.plan import _family_text
from emtraj.io import load_solution, write_json
from emtraj.model.robot import load_robot
from emtraj.planning import adaptive
from emtraj.planning.adaptive import SECOND_STAGE_SHARE, SECOND_STAGE_TOLERANCE, AdaptiveOptions
from emtraj.planning.family import FamilySolve, SolveSettings, Tightening
from emtraj.planning.planner import ADAPTIVE_STARTS, DEFAULT_STARTS, default_spline, planner_for
from emtraj.planning.repairs import STRETCH_RTOL, peak_points, stretched, warm_duals
from emtraj.splines.bspline import BSplineFamily
from emtraj.splines.polynomial import make_spline
from emtraj.transcription.carry import carried_multipliers, carried_row_scale
from emtraj.transcription.deadline import REPAIR_RISE, VALUE_SETTLED, Settled

ROBOTS = pathlib.Path(__file__).resolve().parent.parent / "robots"
SCARA = str(ROBOTS / "scara_irccyn")


# -- the family ---------------------------------------------------------------------------------


@pytest.mark.parametrize("degree, continuity", [(5, 2), (5, 4), (3, 2), (4, 3), (7, 2)])
def test_the_family_is_scipys_bspline_at_random_points(degree, continuity):
    rng = np.random.default_rng(degree * 10 + continuity)
    breakpoints = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0.0, 1.0, 7)]))
    family = BSplineFamily(degree, breakpoints, continuity)
    waypoints = rng.normal(size=(family.n_waypoints, 2))
    control = family.bspline_control_points(waypoints)
    reference = BSpline(family.knot_vector, control, degree)
    tau = rng.uniform(0.0, 1.0, 400)
    for k in range(degree + 1):
        want = reference(tau, nu=k)
        got = family.basis(tau, k) @ waypoints
        assert np.allclose(got, want, rtol=1e-11, atol=1e-11 * np.abs(want).max()), k
    # the piecewise-polynomial form: SciPy's PPoly of the same B-spline, span by span
    for j in range(2):
        ppoly = PPoly.from_spline(BSpline(family.knot_vector, control[:, j], degree))
        assert np.allclose(family.basis(tau, 0) @ waypoints[:, j], ppoly(tau), rtol=1e-11,
                           atol=1e-12)


def test_rest_to_rest_ends_and_knot_multiplicities():
    family = BSplineFamily(5, [0.0, 0.2, 0.7, 1.0], [2, 3])
    waypoints = np.random.default_rng(1).normal(size=(family.n_waypoints, 3))
    ends = np.array([0.0, 1.0])
    assert np.allclose(family.basis(ends, 0) @ waypoints, waypoints[[0, -1]], rtol=0,
                       atol=1e-14)
    for k in (1, 2):  # eq. (13b, 13c)
        assert np.allclose(family.basis(ends, k) @ waypoints, 0.0, atol=1e-9)
    # C2 at 0.2 (multiplicity 3), C3 at 0.7 (multiplicity 2): 6 + 3 + 2 control points
    assert family.knot_vector.tolist() == [0.0] * 6 + [0.2] * 3 + [0.7] * 2 + [1.0] * 6
    assert family.n_control == 11 and family.n_free == 5


def test_inserting_breakpoints_keeps_the_trajectory_exactly():
    rng = np.random.default_rng(2)
    coarse = BSplineFamily.uniform(5)
    waypoints = rng.normal(size=(coarse.n_waypoints, 2))
    fine = coarse.with_breakpoints(np.union1d(coarse.knot_fractions, [0.13, 0.5, 0.91]))
    projected = fine.project(coarse, waypoints)
    tau = rng.uniform(0.0, 1.0, 300)
    for k in range(4):
        assert np.allclose(fine.basis(tau, k) @ projected, coarse.basis(tau, k) @ waypoints,
                           rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("segments", [2, 3, 5])
def test_the_papers_quintic_is_a_c2_bspline_on_its_knots(segments):
    """Level 0 is the paper's C4 quintic; the next level starts from it projected into the C2
    quintic B-spline on the same breakpoints, which holds it exactly: SciPy's BSpline of the
    projected control points against emtraj's quintic, derivatives up to jerk.
    """
    rng = np.random.default_rng(segments)
    quintic = make_spline("quintic", segments)
    waypoints = rng.normal(size=(quintic.n_waypoints, 2))
    family = BSplineFamily(5, quintic.knot_fractions, 2)
    projected = family.project(quintic, waypoints)
    curve = BSpline(family.knot_vector, family.bspline_control_points(projected), 5)
    tau = rng.uniform(0.0, 1.0, 500)
    for k in range(4):
        expected = quintic.basis(tau, k) @ waypoints
        assert np.allclose(curve.derivative(k)(tau) if k else curve(tau), expected,
                           rtol=0, atol=1e-9 * max(1.0, np.abs(expected).max())), k


@pytest.mark.parametrize("args, message", [
    ((2, [0.0, 1.0], 2), "degree must be an int in 3 .. 7"),
    ((5, [0.0, 0.5, 0.5, 1.0], 2), "strictly increasing"),
    ((5, [0.0, 0.5, 1.0], 1), "continuity at each interior breakpoint must be in 2 .. 4"),
    ((5, [0.0, 0.5, 1.0], [2, 2]), "one int or 1 ints"),
    ((3, [0.0, 0.5, 1.0], 2), "at least 6 are needed"),
    ((5, [0.1, 1.0], 2), "start at exactly 0.0"),
])
def test_a_bad_family_is_refused(args, message):
    with pytest.raises(emtraj.SplineError, match=message):
        BSplineFamily(*args)


# -- planning -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def adaptive_plan(scara):
    """Task 3 at μ = 0.6 with the default planner (no spline, no segments: the adaptive
    family), refined to at most 22 segments (a segment budget)."""
    return emtraj.plan(scara, *SCARA_TASK3, mu=0.6, max_segments=22)


def test_the_default_plan_is_an_audited_adaptive_bspline(adaptive_plan):
    plan = adaptive_plan
    assert plan.spline_kind == "bspline" and isinstance(plan.spline, BSplineFamily)
    assert plan.feasible and plan.audit == emtraj.audit_trajectory(plan.robot, plan)
    levels = plan.metadata["levels"]
    assert len(levels) >= 2 and levels[0]["segments"] == AdaptiveOptions().initial_segments
    assert plan.segments <= 22 and plan.stats.segments_tried == len(levels)


def test_refinement_never_returns_a_worse_plan_than_its_first_level(adaptive_plan):
    levels = adaptive_plan.metadata["levels"]
    feasible = [level["cost"] for level in levels if level["feasible"]]
    assert adaptive_plan.cost == min(feasible) <= levels[0]["cost"]
    assert levels[0]["feasible"]


def test_position_limits_hold_exactly_between_grid_points(adaptive_plan):
    plan = adaptive_plan
    control = plan.spline.bspline_control_points(plan.waypoints)
    lower, upper = plan.robot.lower, plan.robot.upper
    assert np.all(control >= lower) and np.all(control <= upper)  # convex hull: q within stops
    q = plan.evaluate(np.linspace(0.0, plan.duration, 20001)).q
    assert np.all(q >= lower) and np.all(q <= upper)
    assert plan.audit.worst("position").tolerance <= 1e-9


def test_an_adaptive_plan_round_trips_through_json_bit_for_bit(adaptive_plan, tmp_path):
    path = write_json(adaptive_plan, tmp_path / "adaptive.json")
    doc = json.loads(path.read_text())
    family = doc["trajectory"]["family"]
    assert doc["format_version"] == 4 and family["degree"] == 5
    assert family["knot_vector"] == adaptive_plan.spline.knot_vector.tolist()
    loaded = load_solution(path)
    assert loaded.spline.key == adaptive_plan.spline.key
    t = np.linspace(0.0, adaptive_plan.duration, 1001)
    a, b = loaded.evaluate(t), adaptive_plan.evaluate(t)
    for name in ("q", "qd", "qdd", "qddd", "current", "voltage"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    # any B-spline evaluator reads the file without emtraj's family
    curve = BSpline(np.array(family["knot_vector"]), np.array(family["control_points"]),
                    family["degree"])
    assert np.allclose(curve(t / adaptive_plan.duration), a.q, rtol=0, atol=1e-12)


def test_altered_control_points_in_a_file_are_refused(adaptive_plan, tmp_path):
    path = write_json(adaptive_plan, tmp_path / "adaptive.json")
    doc = json.loads(path.read_text())
    doc["trajectory"]["family"]["control_points"][4][0] += 1e-9
    path.write_text(json.dumps(doc))
    with pytest.raises(emtraj.SolutionFileError, match="control_points"):
        load_solution(path)


def test_a_bad_tolerance_is_refused_before_anything_is_built(scara):
    for bad in (0.0, -0.01, math.nan, math.inf):
        with pytest.raises(emtraj.TaskError, match="tolerance"):
            emtraj.plan(scara, *SCARA_TASK3, mu=1.0, spline="adaptive", tolerance=bad)


def test_the_first_level_is_the_papers_quintic(adaptive_plan):
    first = adaptive_plan.metadata["levels"][0]
    options = AdaptiveOptions()
    assert options.initial_family == "quintic" and first["segments"] == options.initial_segments


def test_a_quintic_first_level_needs_degree_five_or_more(scara):
    with pytest.raises(emtraj.TaskError, match="initial_family 'quintic' needs degree >= 5"):
        AdaptiveOptions(degree=3).check()
    with pytest.raises(emtraj.TaskError, match="initial_family 'cubic': use 'quintic' or"):
        AdaptiveOptions(initial_family="cubic").check()
    AdaptiveOptions(degree=3, initial_family="bspline", initial_segments=8).check()


# -- warm starts between runs and levels ---------------------------------------------------------


@pytest.fixture(scope="module")
def level_pair(scara):
    """Task 3 at μ = 0.6 solved cold on 6 uniform B-spline spans, and the NLP of the same
    trajectory space refined to 9 spans (three spans split)."""
    planner = planner_for(scara)
    motors = planner.ocp.motors(None)
    task = planner.check_task(*SCARA_TASK3, 0.6, motors)
    coarse_family = BSplineFamily.uniform(6)
    coarse = planner.family_problem(coarse_family, 4, means=False)
    duration, free = planner.starting_guess(coarse_family, task, motors, DEFAULT_STARTS[0], 0)
    run = coarse.solve(task, duration, free)
    assert run.status == "Solve_Succeeded"
    fine_family = coarse_family.with_breakpoints(
        np.union1d(coarse_family.knot_fractions, [1 / 12, 5 / 12, 11 / 12]))
    fine = planner.family_problem(fine_family, 4, means=False)
    return planner, task, coarse, run, fine


def test_multipliers_carried_to_the_same_grid_are_unchanged(level_pair):
    _, _, coarse, run, _ = level_pair
    lam_x, lam_g = carried_multipliers(coarse, coarse, run.lam_x, run.lam_g)
    assert np.allclose(lam_g, run.lam_g, rtol=0, atol=1e-12 * np.abs(run.lam_g).max())
    assert lam_x[0] == run.lam_x[0] and not np.any(lam_x[1:])


def test_multipliers_carried_to_a_finer_grid_keep_each_constraints_total(level_pair):
    """A path constraint's multipliers are a mass per unit of normalised time: spread over the
    finer grid, each constraint and joint keeps its sum (and its sign where it has one)."""
    _, _, coarse, run, fine = level_pair
    _, lam_g = carried_multipliers(fine, coarse, run.lam_x, run.lam_g)
    assert len(fine.blocks) == len(coarse.blocks)
    checked = 0
    for block, other in zip(fine.blocks, coarse.blocks, strict=True):
        assert (block.kind, block.constraint, block.joint) == (
            other.kind, other.constraint, other.joint)
        old, new = run.lam_g[other.first:other.last], lam_g[block.first:block.last]
        assert math.isclose(new.sum(), old.sum(), rel_tol=1e-9, abs_tol=1e-12)
        if np.all(old >= 0):
            assert np.all(new >= -1e-15)
        checked += bool(np.any(old))
    assert checked >= 2  # some limits bind at that optimum


def test_a_warm_start_from_the_optimum_stays_there(level_pair):
    """The finer NLP holds the coarse optimum exactly; started there with the carried
    multipliers, IPOPT improves on it a little within few iterations (14–15 measured; from the
    same point without them 13–16: on this small NLP a cold start is as quick, so the two are
    not ordered), ending where the cold start ends, and a re-solve of the same NLP from its own
    primal-dual optimum returns it at once."""
    planner, task, coarse, run, fine = level_pair
    fine_family = fine.spline
    waypoints = np.vstack([task.start, run.free_points, task.goal])
    projected = fine_family.project(coarse.spline, waypoints)[1:-1]
    cold = fine.solve(task, run.duration, projected)
    warm = fine.solve(task, run.duration, projected,
                      multipliers=carried_multipliers(fine, coarse, run.lam_x, run.lam_g))
    assert warm.status == cold.status == "Solve_Succeeded"
    assert warm.cost <= run.cost * (1 + 1e-9) and cold.cost <= run.cost * (1 + 1e-9)
    assert warm.iterations <= 20, (warm.iterations, cold.iterations)
    assert math.isclose(warm.cost, cold.cost, rel_tol=1e-6)
    again = coarse.solve(task, run.duration, run.free_points,
                         multipliers=(run.lam_x, run.lam_g))
    assert again.iterations <= 5 and math.isclose(again.cost, run.cost, rel_tol=1e-8)


def test_a_deadline_stops_ipopt_and_the_next_run_is_free_again(level_pair):
    _, task, coarse, run, _ = level_pair
    stopped = coarse.solve(task, run.duration * 1.2, run.free_points,
                           deadline=time.perf_counter() - 1.0)
    assert stopped.status == "User_Requested_Stop" and stopped.iterations <= 1
    again = coarse.solve(task, run.duration * 1.2, run.free_points)
    assert again.status == "Solve_Succeeded" and math.isclose(again.cost, run.cost,
                                                               rel_tol=1e-6)


def test_an_unfinished_run_is_audited_only_when_allowed(level_pair):
    """A run cut short by its iteration cap from a slow, feasible start: refused as not
    converged by default; with ``unfinished=True`` its last iterate passes the same dense audit
    as any plan and comes back with the solver's status."""
    planner, task, coarse, run, _ = level_pair
    guess = [(run.duration * 1.3, run.free_points)]
    capped = {"ipopt": {"max_iter": 2}}
    kwargs = {"solver_options": capped, "tightening": "local", "lazy_means": True}
    with pytest.raises(emtraj.InfeasibleTrajectoryError, match="did not converge"):
        planner.solve_family(task, coarse.spline, 4, guess, **kwargs)
    plan = planner.solve_family(task, coarse.spline, 4, guess, unfinished=True,
                                    **kwargs).solution
    assert plan.stats.status == "Maximum_Iterations_Exceeded"
    assert plan.feasible and plan.audit == emtraj.audit_trajectory(plan.robot, plan)
    assert plan.cost > run.cost


def test_a_refined_run_settles_where_ipopt_would_end(level_pair):
    """``settle``: the run from the coarse optimum ends once J has stayed within the tolerance
    for 10 iterations below its start, sooner than IPOPT's own tests and at their J. This run
    converges in ~15 iterations, before the levels' 3e-4 would end it: 10 % lets the rule act
    (it bounds the last iterations' change, not the distance to the optimum; started at the
    coarse optimum, J moves by 1e-6 here)."""
    planner, task, coarse, run, fine = level_pair
    waypoints = np.vstack([task.start, run.free_points, task.goal])
    projected = fine.spline.project(coarse.spline, waypoints)[1:-1]
    duals = carried_multipliers(fine, coarse, run.lam_x, run.lam_g)
    full = fine.solve(task, run.duration, projected, multipliers=duals)
    settled = fine.solve(task, run.duration, projected, multipliers=duals, settle=0.1)
    assert full.status == "Solve_Succeeded" and settled.status == VALUE_SETTLED
    assert settled.iterations < full.iterations
    assert settled.cost <= run.cost and math.isclose(settled.cost, full.cost, rel_tol=1e-5)
    lbg, ubg = settled.bounds
    assert np.all(settled.g >= lbg - 1e-6) and np.all(settled.g <= ubg + 1e-6)
    # the next run of the same NLP is not watched unless it asks
    again = fine.solve(task, run.duration, projected, multipliers=duals)
    assert again.status == "Solve_Succeeded" and again.iterations == full.iterations


def test_grid_points_added_within_a_family_carry_its_tightening_and_multipliers(level_pair):
    """The same family on a grid with two more points: each old row's tightening goes to the
    new rows nearest it in time (so the old rows keep theirs exactly, the new points take a
    neighbour's), and the multipliers are carried block by block (each limit's total kept) with
    the control points' bound multipliers as they were (the same variables)."""
    planner, task, coarse, run, _ = level_pair
    pinned = planner.family_problem(coarse.spline, 4, (0.3017, 0.7481), means=False)
    assert pinned.n_points == coarse.n_points + 2
    rng = np.random.default_rng(5)
    scale = rng.uniform(0.9, 1.0, coarse.blocks[-1].last)
    carried = carried_row_scale(pinned, coarse, scale)
    for block, other in zip(pinned.blocks, coarse.blocks, strict=True):
        new, old = carried[block.first:block.last], scale[other.first:other.last]
        if block.kind == "grid" and block.last - block.first == pinned.n_points:
            nearest = np.abs(pinned.tau[:, None] - coarse.tau[None, :]).argmin(axis=1)
            assert np.array_equal(new, old[nearest])
            kept = np.isin(pinned.tau, coarse.tau)
            assert np.array_equal(new[kept], old)
        else:
            assert np.array_equal(new, old)
    lam_x, lam_g = warm_duals(run, pinned, coarse)
    assert np.array_equal(lam_x, run.lam_x)
    for block, other in zip(pinned.blocks, coarse.blocks, strict=True):
        assert math.isclose(lam_g[block.first:block.last].sum(),
                            run.lam_g[other.first:other.last].sum(), rel_tol=1e-9,
                            abs_tol=1e-12)


class _Check:
    def __init__(self, constraint, t, over_the_move=False):
        self.constraint, self.time, self.over_the_move = constraint, t, over_the_move


class _Audit:
    def __init__(self, *violations):
        self.violations = violations


def test_the_peak_points_are_where_a_grid_limit_but_the_speed_was_exceeded(level_pair):
    _, _, coarse, _, _ = level_pair
    audit = _Audit(_Check("current", 0.25), _Check("voltage", 0.5), _Check("motor_speed", 0.75),
                   _Check("rms_current", 0.0, over_the_move=True), _Check("current", 2.5))
    assert peak_points(audit, coarse, 2.0) == (0.125, 0.25, 1.0)
    assert peak_points(_Audit(), coarse, 2.0) == coarse.extra_points


def test_a_minimum_time_repair_pins_the_peaks_as_grid_points(scara, monkeypatch):
    """Minimum time on 6 B-spline spans of 4 grid intervals each: the current peaks between the
    grid points; the local repair puts each peak's instant into the grid (a new NLP of the
    same family), and the plan passes the dense audit on that grid. The first run may settle
    only below its start, the repairs' re-solves up to REPAIR_RISE above theirs (their T_f
    must rise)."""
    planner = planner_for(scara)
    motors = planner.ocp.motors(None)
    task = planner.check_task(*SCARA_TASK3, 1.0, motors)
    family = BSplineFamily.uniform(6)
    guess = planner.starting_guess(family, task, motors, DEFAULT_STARTS[0], 0)
    armed: list[float] = []
    original = Settled.arm

    def spy(self, *args, rise=math.inf, **kwargs):
        armed.append(rise)
        return original(self, *args, rise=rise, **kwargs)

    monkeypatch.setattr(Settled, "arm", spy)
    run = planner.solve_family(task, family, 4, [guess], tightening="local", lazy_means=True,
                               warm=True, settle=3e-4)
    assert run.solution.stats.refinements >= 1
    assert armed == [0.0] + [REPAIR_RISE] * (len(armed) - 1) and len(armed) >= 2
    assert run.problem.extra_points and run.problem.spline is family
    plain = planner.family_problem(family, 4)
    assert run.problem.n_points == plain.n_points + len(run.problem.extra_points)
    assert set(run.problem.extra_points) <= set(run.problem.tau)
    assert run.solution.feasible
    # at μ < 1 the repairs tighten the rows only
    energy = planner.check_task(*SCARA_TASK3, 0.6, motors)
    guess = planner.starting_guess(family, energy, motors, DEFAULT_STARTS[0], 0)
    slow = planner.solve_family(energy, family, 4, [guess], tightening="local",
                                lazy_means=True, warm=True)
    assert slow.solution.stats.refinements >= 1 and not slow.problem.extra_points


def test_the_least_stretch_is_found_by_bisection():
    """A closed form: the audit passes from T* on; the T_f returned passes and is within the
    tolerance above T*; none when even the longest fails."""
    class Passes:
        def __init__(self, feasible):
            self.feasible = feasible

    calls: list[float] = []

    def audit_at(duration):
        calls.append(duration)
        return Passes(duration >= 1.0123)

    found = stretched(audit_at, 1.0, 0.03)
    assert found is not None and 1.0123 <= found[0] <= 1.0123 + STRETCH_RTOL
    assert found[1].feasible and len(calls) <= 2 + math.ceil(math.log2(0.03 / STRETCH_RTOL))
    assert stretched(audit_at, 1.0, 0.01) is None


def test_a_plan_whose_repairs_ended_may_pass_slowed_down(scara):
    """Minimum time on 6 B-spline spans of 4 grid intervals each, with no repair allowed: the
    current peaks between the grid points, so no plan passes; with ``stretch`` the same run
    slowed down by the least factor found passes the same dense audit as any plan, on the same
    control points, and says so; never past the solve's bound on T_f."""
    planner = planner_for(scara)
    motors = planner.ocp.motors(None)
    task = planner.check_task(*SCARA_TASK3, 1.0, motors)
    family = BSplineFamily.uniform(6)
    guess = planner.starting_guess(family, task, motors, DEFAULT_STARTS[0], 0)
    kwargs = {"tightening": "local", "lazy_means": True, "max_refinements": 0}
    with pytest.raises(emtraj.InfeasibleTrajectoryError, match="after 0 grid refinements"):
        planner.solve_family(task, family, 4, [guess], **kwargs)
    run = planner.solve_family(task, family, 4, [guess], stretch=0.2, **kwargs)
    plan = run.solution
    factor = plan.metadata["stretched"]
    assert 1.0 < factor <= 1.2
    assert plan.feasible and plan.audit == emtraj.audit_trajectory(plan.robot, plan)
    assert math.isclose(plan.duration, run.result.duration) and run.result.x[0] == plan.duration
    unstretched = run.problem.solve(task, *guess)
    assert math.isclose(plan.duration, unstretched.duration * factor, rel_tol=1e-9)
    assert np.array_equal(plan.waypoints[1:-1], unstretched.free_points)
    assert plan.binding == () and not run.solution.audit.violations
    assert f"slowed down by {100 * (factor - 1):.2f} %" in _family_text(plan)
    # the same run, stretched within T_f's upper bound or not at all (the family's own steps)
    longest = unstretched.duration * (1 + (factor - 1) / 2)
    settings = SolveSettings(tightening=Tightening.LOCAL, lazy_means=True, max_refinements=0,
                             stretch=0.2)
    solve = FamilySolve(planner, task, family, 4, [guess], motors, settings)
    solve.solve_guesses()
    audited = solve.audit_converged()
    solve.settings = dataclasses.replace(settings, duration_bounds=(0.01, longest))
    with pytest.raises(emtraj.InfeasibleTrajectoryError, match="after 0 grid refinements"):
        solve.slowed_down(audited, late=False)
    solve.settings = dataclasses.replace(settings, duration_bounds=(0.01, math.inf))
    (audit, *_), again = solve.slowed_down(audited, late=False)
    assert again == factor and audit == plan.audit


class Scripted:
    """A stand-in for the planner behind the adaptive strategy (its FamilySolver protocol): it
    answers every family's solve through the real planner, records what it was asked, and lets
    the test replace the answer (``alter(call number, solve) -> FamilyRun``)."""

    def __init__(self, planner, alter=None):
        self.planner, self.alter, self.asked = planner, alter, []
        self.robot, self.constraints = planner.robot, planner.constraints
        self.audit_friction = planner.audit_friction

    def family_problem(self, *args, **kwargs):
        return self.planner.family_problem(*args, **kwargs)

    def starting_guess(self, *args):
        return self.planner.starting_guess(*args)

    def solve_family(self, task, family, intervals, guesses, settings=None, start=None, *,
                     motors=None):
        self.asked.append((task.mu, family.segments, intervals, len(guesses), settings))

        def solve():
            return self.planner.solve_family(task, family, intervals, guesses, settings, start,
                                             motors=motors)
        return solve() if self.alter is None else self.alter(len(self.asked), solve)


def plan_with(solver, mu, **options):
    """What emtraj.plan(robot, *SCARA_TASK3, mu=mu, ...) plans, through ``solver``."""
    motors = solver.planner.ocp.motors(None)
    options = {"time_budget": adaptive.DEFAULT_TIME_BUDGET} | options
    return adaptive.plan_adaptive(solver, solver.planner.check_task(*SCARA_TASK3, mu, motors),
                                  motors, options=AdaptiveOptions(**options),
                                  starts=DEFAULT_STARTS[:ADAPTIVE_STARTS])


def test_the_scripted_planner_plans_as_the_planner(scara):
    """The stand-in changes nothing by itself: the same plan, to the bit."""
    plan = plan_with(Scripted(planner_for(scara)), 0.6, max_segments=12)
    same = emtraj.plan(scara, *SCARA_TASK3, mu=0.6, max_segments=12)
    assert plan.duration == same.duration and np.array_equal(plan.waypoints, same.waypoints)


def test_a_refined_level_without_a_plan_is_solved_again_on_a_denser_grid(scara):
    """A refined level whose repairs give no audited plan is solved once more with
    DENSER_GRID times its grid intervals per span (the levels after it too); a second such
    level ends the refinement with the best plan so far."""
    def failing(call, solve):
        if call in (2, 4):  # the first refined level, and the next level after the retry
            raise emtraj.InfeasibleTrajectoryError("no audited plan (test)")
        return solve()

    solver = Scripted(planner_for(scara), failing)
    plan = plan_with(solver, 0.6, max_segments=48)
    (_, s0, i0, *_), (_, s1, i1, *_), (_, s2, i2, *_), (_, s3, i3, *_) = solver.asked
    def denser(spans):
        return adaptive.intervals_per_span(BSplineFamily.uniform(spans), AdaptiveOptions(), 0.6,
                                           adaptive.DENSER_GRID)

    assert s1 == s2 and s3 > s2 and i2 == denser(s2) >= 1.8 * i1 and i3 == denser(s3)
    levels = plan.metadata["levels"]
    assert [lv["feasible"] for lv in levels] == [True, False, True, False]
    assert [lv["intervals"] for lv in levels] == [i0, i1, i2, i3]
    assert plan.metadata["stopped_by"] == "infeasible_level"
    assert plan.metadata["stopped_by"] is adaptive.StopReason.INFEASIBLE_LEVEL
    assert plan.feasible and plan.cost == levels[2]["cost"]


def test_a_level_that_passes_only_slowed_down_is_retried_and_stays_a_candidate(scara):
    """A refined level whose plan passed the audit only slowed down (its repairs ran out)
    while the budget lasts counts as failed: the same family runs again on the denser grid,
    from the best plan before it; its slowed plan still competes at the end (here made the
    cheapest, so it is the plan)."""
    def slowed(call, solve):
        run = solve()
        if call == 2:
            solution = dataclasses.replace(
                run.solution, cost=0.5 * run.solution.cost,
                metadata=run.solution.metadata | {"stretched": 1.01})
            run = dataclasses.replace(run, solution=solution)
        return run

    solver = Scripted(planner_for(scara), slowed)
    plan = plan_with(solver, 0.6, max_segments=48, time_budget=1e9)
    (_, s1, i1, *_), (_, s2, i2, *_) = solver.asked[1], solver.asked[2]
    assert s1 == s2 and i2 == adaptive.intervals_per_span(
        BSplineFamily.uniform(s2), AdaptiveOptions(), 0.6, adaptive.DENSER_GRID) > i1
    levels = plan.metadata["levels"]
    assert levels[1]["feasible"] and "slowed down by 1.00 %" in levels[1]["failure"]
    assert plan.metadata["stretched"] == 1.01 and plan.cost == levels[1]["cost"]
    assert all(plan.cost < lv["cost"] for i, lv in enumerate(levels) if i != 1)


def test_only_the_refined_levels_may_stretch(scara):
    """Level 0 tries its other starting guesses instead, and the second stage keeps the first
    stage's plan instead: neither is slowed down; every refined level may be, by
    LEVEL_STRETCH."""
    solver = Scripted(planner_for(scara))
    plan = plan_with(solver, 1.0, max_segments=12, time_budget=1e9)
    levels = [settings.stretch for mu, *_, settings in solver.asked
              if settings.duration_bounds is None]
    assert len(levels) == len(plan.metadata["levels"]) >= 2
    assert levels[0] == 0.0 and set(levels[1:]) == {adaptive.LEVEL_STRETCH}
    assert [settings.stretch for *_, settings in solver.asked
            if settings.duration_bounds is not None] == [0.0]


def test_a_level_cut_short_does_not_end_the_refinement_by_its_tolerance(scara):
    """With a 50 % tolerance level 1 ends the refinement ("tolerance"); when its run is marked
    cut short (its cap or the budget ended it), its small gain proves nothing and level 2 is
    solved too."""
    def cut_at_level_1(call, solve):
        run = solve()
        if call == 2:
            run = dataclasses.replace(run, result=dataclasses.replace(
                run.result, status="Maximum_WallTime_Exceeded"))
            assert run.cut_short
        return run

    plans = {cut: plan_with(Scripted(planner_for(scara), alter), 0.6, tolerance=0.5)
             for cut, alter in ((None, None), (1, cut_at_level_1))}
    plain, cut = [[lv["segments"] for lv in plans[k].metadata["levels"]] for k in (None, 1)]
    assert len(plain) == 2 and plans[None].metadata["stopped_by"] == "tolerance", plain
    assert cut[:2] == plain and len(cut) == 3, cut
    assert plans[1].metadata["stopped_by"] == "tolerance"


class _Stop(Exception):
    """Ends a plan at its first level (the test has what it asked)."""


def test_the_first_level_settles_at_minimum_time_only(scara):
    """Level 0 ends once T has settled (INITIAL_SETTLE_RTOL) at μ = 1; at μ < 1 it runs to
    IPOPT's end (a first run from a guess may rest far above the optimum of J)."""
    def stop(call, solve):
        raise _Stop

    asked = []
    for mu in (1.0, 0.6):
        solver = Scripted(planner_for(scara), stop)
        with pytest.raises(_Stop):
            plan_with(solver, mu)
        asked += [(mu, guesses, settings.settle) for mu, _, _, guesses, settings in solver.asked]
    assert asked == [(1.0, 1, adaptive.INITIAL_SETTLE_RTOL), (0.6, 1, None)]
    assert adaptive.INITIAL_SETTLE_RTOL > 0


def test_the_first_level_is_solved_from_one_guess_unless_it_fails():
    """Level 0 from the first starting guess; the others only when it gives no audited plan
    (and an error only when none does)."""
    calls: list[int] = []

    class Planner:
        def __init__(self, failing: int):
            self.failing = failing

        def solve_family(self, task, family, intervals, guesses, settings, start, *, motors):
            calls.append(len(guesses))
            if len(calls) <= self.failing:
                raise emtraj.InfeasibleTrajectoryError("no audited plan")
            return guesses

    guesses = [(1.0, None), (2.0, None), (3.0, None)]

    def level(failing, first):
        strategy = adaptive.AdaptivePlan(Planner(failing), None, None, AdaptiveOptions(),
                                         SolveSettings(), ())
        strategy.family, strategy.guesses = None, guesses
        return strategy.solve_family(SolveSettings(), 4, first=first)

    assert level(0, True) == guesses[:1]
    assert calls == [1]
    calls.clear()
    assert level(1, True) == guesses[1:]
    assert calls == [1, 2]
    calls.clear()
    with pytest.raises(emtraj.InfeasibleTrajectoryError):
        level(2, True)
    calls.clear()
    assert level(0, False) == guesses
    assert calls == [3]


def test_the_rms_rows_join_the_next_level_once_they_reach_half_their_bound(scara, monkeypatch):
    """Task 3 at μ = 1 on level 0's quintic: the RMS current of joint 1 reaches 0.73 of its
    bound (below the 0.97 at which a level's own audit puts the rows in), so the next level's
    NLP has them from its start, with the carried multipliers sized for it; with the threshold
    above that ratio it has not."""
    planner = planner_for(scara)
    motors = planner.ocp.motors(None)
    task = planner.check_task(*SCARA_TASK3, 1.0, motors)
    family = make_spline("quintic", 3)
    guess = [planner.starting_guess(family, task, motors, DEFAULT_STARTS[0], 0)]
    run = planner.solve_family(task, family, 22, guess, tightening="local", lazy_means=True)
    rms = max(c.ratio for c in run.solution.audit.checks if c.over_the_move)
    assert not run.means and adaptive.MEANS_EAGER_RATIO < rms < 0.97
    finer = BSplineFamily(5, np.linspace(0.0, 1.0, 7), 2)
    carried = adaptive.carried(planner, run, finer, 12)
    assert carried.lazy_means is False
    with_means = planner.family_problem(finer, 12, means=True)
    assert len(carried.start.multipliers[0][1]) == with_means.blocks[-1].last
    monkeypatch.setattr(adaptive, "MEANS_EAGER_RATIO", rms + 0.01)
    carried = adaptive.carried(planner, run, finer, 12)
    assert carried.lazy_means is True
    assert len(carried.start.multipliers[0][1]) == planner.family_problem(
        finer, 12, means=False).blocks[-1].last


# -- the second stage at μ = 1 ------------------------------------------------------------------


def test_the_second_stage_keeps_idle_joints_still():
    """The UR5 (shoulder lift, elbow and first wrist locked) swings its base 2 rad; its other two
    wrists are commanded 0 -> 0: minimum time leaves them free, the second stage's least energy
    keeps them within a small band while T_f stays within its tolerance of the first stage's,
    and takes less energy than the first stage's plan (measured: 11 % less). The band: the
    second stage run to convergence leaves the last wrist 0.049 rad from rest when the first
    stage had no speed hull, 0.070 rad when the first stage's idle wrist took one (its swing
    exceeded the motor speed between grid points); the first stage's plan leaves it 0.115 rad
    from rest, at up to its speed limit (3.1 rad/s).
    (On the SCARA an idle elbow is not free: folding it shortens the swing of the base.)
    The constant-limit profile is left out (``baseline=False``): within 8 spans it is faster
    than the refinement on this speed-bound move, and would be the plan, with no second stage.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the URDF's placeholder transmissions
        robot = load_robot(ROBOTS / "ur5", lock={"shoulder_lift_joint": -1.57,
                                                "elbow_joint": 1.57, "wrist_1_joint": -1.57})
    start, goal = (0.0, -1.57, 0.0), (2.0, -1.57, 0.0)
    planner = planner_for(robot)
    motors = robot.motor_parameters
    options = AdaptiveOptions(max_segments=8, time_budget=adaptive.DEFAULT_TIME_BUDGET,
                              baseline=False)
    plan = adaptive.plan_adaptive(planner, planner.check_task(start, goal, 1.0, motors), motors,
                                  options=options, starts=DEFAULT_STARTS[:ADAPTIVE_STARTS])
    second = plan.metadata["second_stage"]
    assert second["applied"], second
    first = second["first_stage_duration"]
    assert first <= plan.duration <= first * (1 + SECOND_STAGE_TOLERANCE) * (1 + 1e-7)
    assert plan.energy <= 0.95 * second["first_stage_energy"]
    q = plan.evaluate(plan.audit_times()).q
    idle = q[:, 1:] - np.asarray(start)[1:]
    assert np.max(np.abs(idle)) < 0.1, np.max(np.abs(idle), axis=0)
    assert plan.feasible


def test_at_mu_1_the_levels_leave_the_second_stage_its_share_of_the_budget(scara):
    """Every refined level stops at (1 - SECOND_STAGE_SHARE) of the time budget, the second
    stage at the budget's end: the whole plan ends within it."""
    solver = Scripted(planner_for(scara))
    budget = 30.0
    before = time.perf_counter()
    plan = plan_with(solver, 1.0, time_budget=budget, max_segments=6)
    after = time.perf_counter()
    calls = [(mu, settings.deadline) for mu, *_, settings in solver.asked]
    levels = [d for mu, d in calls if mu == 1.0 and d is not None]
    second = [d for mu, d in calls if mu == 0.0]
    assert levels and second and plan.metadata["second_stage"]["applied"]
    share = budget * (1 - SECOND_STAGE_SHARE)
    # the plan started between `before` and `after`
    assert all(before + share <= d <= after + share for d in levels)
    assert all(before + budget <= d <= after + budget for d in second)


# -- the command line ---------------------------------------------------------------------------


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("argv, message", [
    (["--tolerance", "0"], "--tolerance 0: expected a relative improvement in (0, 1)"),
    (["--tolerance", "-0.01"], "--tolerance -0.01"),
    (["--tolerance", "nan"], "--tolerance: 'nan' is not a number"),
    (["--max-segments", "2"], "--max-segments: got 2, expected an integer in [3,"),
    (["--time-budget", "0"], "--time-budget 0: expected a positive number of seconds"),
    (["--segments", "12"], "--segments: not with --spline adaptive"),
])
def test_bad_refinement_options_are_one_line_and_exit_2(capsys, argv, message):
    code, out, err = run(capsys, "plan", SCARA, "--task", "3", "--spline", "adaptive", *argv)
    assert code == 2, (out, err)
    assert message in err and len(err.strip().splitlines()) == 1, err


def test_a_time_budget_returns_the_best_plan_with_a_warning(capsys, tmp_path):
    out_json = tmp_path / "plan.json"
    code, out, err = run(capsys, "plan", SCARA, "--task", "3", "--mu", "0.6", "--quiet",
                         "--spline", "adaptive",
                         "--time-budget", "0.001", "--json", str(out_json))
    assert code == 0, err
    assert "warning: the refinement stopped (--time-budget reached)" in err, err
    assert ("quintic spline, 3 segments (the adaptive refinement's level 0: no finer level "
            "improved it)") in out, out
    assert load_solution(out_json).feasible


@pytest.mark.parametrize("argv", [["--tolerance", "0.01"], ["--max-segments", "12"],
                                  ["--time-budget", "5"]])
@pytest.mark.parametrize("family", [["--segments", "4"], ["--spline", "cubic"]])
def test_refinement_options_need_the_adaptive_family(capsys, argv, family):
    code, out, err = run(capsys, "plan", SCARA, "--task", "3", *family, *argv)
    assert code == 2, (out, err)
    assert f"{argv[0]}: only with --spline adaptive, the default without --segments" in err, err
    assert len(err.strip().splitlines()) == 1, err


def test_the_default_family_is_adaptive_and_segments_choose_the_papers():
    assert default_spline(None, None) == "adaptive"
    assert default_spline(None, 5) == "quintic" and default_spline(None, (3, 4)) == "quintic"
    assert default_spline("cubic", None) == "cubic"


def test_in_python_too(scara):
    with pytest.raises(emtraj.TaskError, match="tolerance: only for spline='adaptive'"):
        emtraj.plan(scara, *SCARA_TASK3, mu=1.0, segments=4, tolerance=0.01)
    with pytest.raises(emtraj.TaskError, match="segments: not with spline='adaptive'"):
        emtraj.plan(scara, *SCARA_TASK3, mu=1.0, spline="adaptive", segments=12)


def test_nothing_feasible_is_exit_1(capsys, tmp_path):
    csv = tmp_path / "never.csv"
    code, _, err = run(capsys, "plan", SCARA, "--task", "2", "--max-duration", "0.5",
                       "--spline", "adaptive",
                       "--quiet", "--csv", str(csv))
    assert code == 1, err
    assert not csv.exists()
