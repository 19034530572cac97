"""Tests of emtraj.transcription.deadline.Settled: IPOPT's iteration callback that ends a run once
the value sought has settled at a feasible iterate, and of the reference's use of it.

The callback's rule is stated in its docstring (the value within ``rtol`` of the current one
over the last ``window`` iterations, every row and variable within ``feasibility`` of its
bounds); the unit tests feed it iterates by hand and check each decision against that rule.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from problems import double_integrator

import emtraj
from emtraj.reference.refinement import MESH_CONVERGED, reference_solution
from emtraj.transcription.deadline import REPAIR_RISE, VALUE_SETTLED, Settled

#: IPOPT's tolerance on T is ~1e-8 relative at tol = 1e-8; a settled run stops within the
#: callback's rtol (1e-9) of its last iterates, at an iterate feasible to 1e-6: 1e-6 relative on
#: T leaves a wide margin for both.
TOL_SOLVER = 1e-6


def iterate(x: list[float], f: float, g: list[float]) -> list:
    """nlpsol's outputs in the callback's order (x, f, g, lam_x, lam_g, lam_p)."""
    values = {"x": ca.DM(x), "f": ca.DM(f), "g": ca.DM(g), "lam_x": ca.DM(np.zeros(len(x))),
              "lam_g": ca.DM(np.zeros(len(g))), "lam_p": ca.DM()}
    return [values[str(ca.nlpsol_out(i))] for i in range(ca.nlpsol_n_out())]


@pytest.fixture
def watch() -> Settled:
    """Watching T = x[0] of x = (T, y) with one row g in [0, 1] and T in [0.1, 10]."""
    callback = Settled(2, 1, window=4, rtol=1e-9, feasibility=1e-6)
    callback.arm("x0", [0.1, -np.inf], [10.0, np.inf], [0.0], [1.0])
    return callback


def test_a_steady_feasible_value_stops_the_run_after_its_window(watch):
    # y may move: only T is watched
    decisions = [watch.eval(iterate([1.5, float(k)], 1.5, [0.5]))[0] for k in range(4)]
    assert decisions == [0, 0, 0, 1]
    assert watch.stopped


def test_a_moving_value_never_stops_the_run(watch):
    # 2e-9 relative per iteration: over a window of 4 more than rtol = 1e-9 from the current
    decisions = [watch.eval(iterate([1.5 * (1 + 2e-9 * k), 0.0], 1.5, [0.5]))[0]
                 for k in range(12)]
    assert decisions == [0] * 12
    assert not watch.stopped


def test_an_infeasible_iterate_does_not_stop_the_run(watch):
    row_out = [watch.eval(iterate([1.5, 0.0], 1.5, [1.0 + 2e-6]))[0] for _ in range(5)]
    variable_out = watch.eval(iterate([0.1 - 2e-6, 0.0], 1.5, [0.5]))[0]
    not_finite = watch.eval(iterate([1.5, np.nan], 1.5, [0.5]))[0]
    assert row_out == [0] * 5 and variable_out == 0 and not_finite == 0
    # feasible within 1e-6 again: it stops once the iterate at T = 0.1 has left the window of
    # four (with the non-finite iterate's T = 1.5, the third feasible one)
    after = [watch.eval(iterate([1.5, 0.0], 1.5, [1.0 + 5e-7]))[0] for _ in range(3)]
    assert after == [0, 0, 1]


def test_the_objective_is_watched_and_an_unarmed_run_only_has_its_deadline(watch):
    watch.arm("f", [0.1, -np.inf], [10.0, np.inf], [0.0], [1.0])
    moving_t = [watch.eval(iterate([1.0 + 0.1 * k, 0.0], 2.0, [0.5]))[0] for k in range(4)]
    assert moving_t == [0, 0, 0, 1]
    watch.arm(None)
    assert [watch.eval(iterate([1.5, 0.0], 1.5, [0.5]))[0] for _ in range(8)] == [0] * 8
    watch.at = 0.0  # the deadline has passed
    assert watch.eval(iterate([1.5, 0.0], 1.5, [0.5]))[0] == 1
    with pytest.raises(ValueError, match="watch must be"):
        watch.arm("T")


def test_armed_below_its_start_a_run_settles_only_under_its_first_value(watch):
    bounds = ([0.1, -np.inf], [10.0, np.inf], [0.0], [1.0])
    watch.arm("x0", *bounds, rise=0.0)
    # a warm start pushed inward: T rises from 1.0 to 1.2 and rests there, feasible
    above = [watch.eval(iterate([t, 0.0], t, [0.5]))[0] for t in [1.0] + [1.2] * 8]
    assert above == [0] * 9 and not watch.stopped
    below = [watch.eval(iterate([0.9, 0.0], 0.9, [0.5]))[0] for _ in range(4)]
    assert below == [0, 0, 0, 1] and watch.stopped
    # the next run forgets the start and the rule
    watch.arm("x0", *bounds)
    assert [watch.eval(iterate([1.2, 0.0], 1.2, [0.5]))[0] for _ in range(4)] == [0, 0, 0, 1]


def test_a_repair_settles_a_little_above_its_start_and_not_far_above_it(watch):
    bounds = ([0.1, -np.inf], [10.0, np.inf], [0.0], [1.0])
    # a re-solve after a tightening: from T = 1.0 its value must rise; up to 2 % it settles
    watch.arm("x0", *bounds, rise=REPAIR_RISE)
    near = [watch.eval(iterate([t, 0.0], t, [0.5]))[0] for t in [1.0] + [1.019] * 4]
    assert near == [0, 0, 0, 0, 1] and watch.stopped
    # resting 80 % above its start it has not found the tightened optimum: it goes on
    watch.arm("x0", *bounds, rise=REPAIR_RISE)
    far = [watch.eval(iterate([t, 0.0], t, [0.5]))[0] for t in [1.0] + [1.8] * 8]
    assert far == [0] * 9 and not watch.stopped
    # the bound is relative to the start's magnitude (a J of either sign)
    watch.arm("f", *bounds, rise=0.5)
    negative = [watch.eval(iterate([1.0, 0.0], f, [0.5]))[0] for f in [-2.0] + [-1.1] * 4]
    assert negative == [0, 0, 0, 0, 1]
    with pytest.raises(ValueError, match="rise must be >= 0"):
        watch.arm("x0", *bounds, rise=-0.1)


def test_a_run_may_set_its_own_tolerance(watch):
    bounds = ([0.1, -np.inf], [10.0, np.inf], [0.0], [1.0])
    watch.arm("x0", *bounds, rtol=1e-3)  # 1e-4 relative per iteration settles now
    steps = [watch.eval(iterate([1.5 * (1 + 1e-4 * k), 0.0], 1.5, [0.5]))[0] for k in range(4)]
    assert steps == [0, 0, 0, 1] and watch.rtol == 1e-3


def test_the_reference_with_settling_finds_the_same_time(tmp_path: Path):
    robot = emtraj.load_robot(double_integrator(tmp_path / "di", current=2.0))
    settled = reference_solution(robot, [0.0], [1.0], mu=1.0, max_intervals=80)
    full = reference_solution(robot, [0.0], [1.0], mu=1.0, max_intervals=80, settle=False)
    case = f"settled {settled.history}, IPOPT's own {full.history}"
    assert settled.duration == pytest.approx(full.duration, rel=TOL_SOLVER), case
    assert all(m.status in MESH_CONVERGED for m in settled.meshes), case
    assert all(m.status != VALUE_SETTLED for m in full.meshes), case
