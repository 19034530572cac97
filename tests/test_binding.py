"""Tests of emtraj.audit.binding: which limits set T_f, from the NLP's multipliers.

1. A hand-made set of rows: spans merge consecutive active grid points only, and a row counts
   only where its multiplier pushes against a bound it is on (the KKT sign convention).
2. The unit-inertia double integrator (tests/problems.py), whose only reachable limit is the
   current: the spline plan and the fine-mesh reference must name the current and nothing
   else, the reference over essentially the whole move (bang-bang), and the multipliers must
   obey the envelope theorem. Scaling the current bound Ī by k scales every feasible motion's
   time by 1/√k (q(t) -> q(√k t)), so T*(b) = T*(1)/√b for a common bound b on the ratio rows
   I/Ī, and Σ|λ| = −dT*/db = T*/(2b) over the current rows.
3. The SCARA's task 3 (Chettibi & Lemoine 2007, Table 2): every binding family is one the dense
   audit finds at its limit, the current of joint 1 among them; the spans survive the JSON file.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from problems import double_integrator

import emtraj
from emtraj.audit.binding import BindingSpan, binding_spans, describe_binding
from emtraj.cli import main
from emtraj.ocp import RowBlock

ROBOTS = Path(__file__).resolve().parents[1] / "robots"

#: After a failed dense audit the planner tightens the current rows on its grid by the ratio
#: found (a back-off b < 1, here ~0.998), so Σ|λ| = T/(2b) lies above T/2 by 1 − b; 1 %
#: bounds it with a margin and is far below a wrong sensitivity (a missing or doubled span).
TOL_ENVELOPE_SPLINE = 0.01
#: The mesh has no back-off; its regularisation ε·E (E ~ 1e-9 s here: R = 1e-3 Ω) and IPOPT's
#: tolerance leave ~1e-4 (measured).
TOL_ENVELOPE_MESH = 1e-3
#: The mesh's current is at its bound at every node but the two ends (q̈ = 0 there) and the
#: switch: at N = 80 it is active over 95 % of T (measured); 90 % is "essentially the whole move".
MIN_ACTIVE_FRACTION = 0.9
#: A family the multipliers name must be at its limit on the dense audit, up to the back-off.
MIN_BINDING_RATIO = 0.99


def test_spans_merge_consecutive_active_points_with_consistent_signs():
    blocks = [RowBlock("grid", 0, 6, "current", 0), RowBlock("grid", 6, 12, "voltage", 1),
              RowBlock("interval", 12, 13)]
    times = np.arange(6) * 0.1
    lam = np.array([0.0, 0.5, 0.4, 0.0, 0.3, 0.0,  # current: on the upper bound at 1, 2, 4
                    -0.2, 0.2, 0.0, 0.0, 0.0, 0.0,  # voltage: lower at 0; λ > 0 at the lower
                    9.0])  # a continuity row: no constraint name, never reported
    g = np.array([0.5, 1.0, 1.0, 0.9, 1.0, 0.2,
                  -1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    lbg = np.r_[np.full(12, -1.0), 0.0]
    ubg = np.r_[np.full(12, 1.0), 0.0]
    spans = binding_spans(blocks, lam, g, lbg, ubg, {"grid": times}, ["a", "b"], 0.5)
    assert spans == (
        BindingSpan("voltage", "b", 0.0, 0.0, 0.2, 0.2),
        BindingSpan("current", "a", 0.1, 0.2, 0.5, 0.9),
        BindingSpan("current", "a", 0.4, 0.4, 0.3, 0.3),
    )
    assert describe_binding(spans) == "current a 0.10–0.20, 0.40 s; voltage b 0.00 s"
    assert describe_binding(()) == "none reported"


@pytest.fixture(scope="module")
def unit_inertia(tmp_path_factory):
    return emtraj.load_robot(double_integrator(tmp_path_factory.mktemp("di"), 2.0))


def test_double_integrator_plan_is_set_by_the_current(unit_inertia):
    solution = emtraj.plan(unit_inertia, [0.0], [1.0], mu=1.0, segments=6)
    spans = solution.binding
    case = f"T = {solution.duration:.6f} s, spans {spans}"
    assert spans, case
    assert {(s.constraint, s.joint) for s in spans} == {("current", "axis")}, case
    middle = solution.duration / 2
    assert any(s.t_end < middle for s in spans), case  # accelerating
    assert any(s.t_start > middle for s in spans), case  # braking
    total = sum(s.total for s in spans)
    assert total == pytest.approx(solution.duration / 2, rel=TOL_ENVELOPE_SPLINE), case
    assert total >= solution.duration / 2, case  # the back-off only tightens


def test_double_integrator_reference_is_bang_bang_in_current(unit_inertia):
    ref = emtraj.reference_solution(unit_inertia, [0.0], [1.0], mu=1.0, max_intervals=80)
    spans = ref.binding
    case = f"T = {ref.duration:.6f} s on {ref.intervals} intervals, spans {spans}"
    assert {(s.constraint, s.joint) for s in spans} == {("current", "axis")}, case
    covered = sum(s.t_end - s.t_start for s in spans)
    assert covered >= MIN_ACTIVE_FRACTION * ref.duration, case
    assert len(spans) == 2, case  # accelerate, switch, brake
    assert spans[0].t_end < ref.duration / 2 < spans[1].t_start, case
    total = sum(s.total for s in spans)
    assert total == pytest.approx(ref.duration / 2, rel=TOL_ENVELOPE_MESH), case


@pytest.fixture(scope="module")
def scara_task3(scara_task3_plan):
    """Task 3 at μ = 1 on the paper's 5-segment quintic (the session's plan, conftest.py)."""
    return scara_task3_plan


def test_scara_task3_binding_matches_the_audit(scara_task3, tmp_path):
    solution = scara_task3
    spans = solution.binding
    worst = {(c.constraint, c.joint): c.ratio for c in solution.audit.checks}
    case = f"spans {spans}; audit {worst}"
    assert ("current", "joint1") in {(s.constraint, s.joint) for s in spans}, case
    for s in spans:
        assert worst[(s.constraint, s.joint)] >= MIN_BINDING_RATIO, case
        assert 0.0 <= s.t_start <= s.t_end <= solution.duration, case
        assert s.multiplier > 0 and s.total >= s.multiplier, case
    # what the multipliers price is what T_f would gain: all positive, summing to less than T_f
    assert sum(s.total for s in spans) < solution.duration, case

    path = solution.to_json(tmp_path / "plan.json")
    assert emtraj.load_solution(path, robot=solution.robot).binding == spans


def test_cli_prints_and_summarises_the_binding(capsys):
    code = main(["plan", str(ROBOTS / "scara_irccyn"), "--task", "3", "--segments", "3",
                 "--quiet", "--summary-json"])
    out = capsys.readouterr().out
    assert code == 0
    summary = json.loads(out)
    families = {(b["constraint"], b["joint"]) for b in summary["binding"]}
    assert ("current", "joint1") in families, summary["binding"]
    assert summary["gap"] is None
    for b in summary["binding"]:
        assert 0.0 <= b["t_start_s"] <= b["t_end_s"] <= summary["duration_s"] + 1e-12
    code = main(["plan", str(ROBOTS / "scara_irccyn"), "--task", "3", "--segments", "3",
                 "--quiet"])
    out = capsys.readouterr().out
    assert code == 0
    line = next(x for x in out.splitlines() if x.strip().startswith("set by:"))
    assert "current joint1" in line, out


def test_spans_closer_than_the_printed_resolution_print_as_one():
    """A refined plan binds on many short spans; printed to 0.01 s, those at most 0.01 s apart
    are one (hand-made spans: 0.010, 0.012–0.020 and 0.030 join, 0.500 stays apart)."""
    spans = [BindingSpan("current", "joint1", t0, t1, m) for t0, t1, m in
             [(0.030, 0.030, 0.1), (0.010, 0.010, 0.3), (0.012, 0.020, 0.2),
              (0.500, 0.500, 0.05)]]
    spans.append(BindingSpan("voltage", "joint2", 0.2, 0.2, 0.01))
    assert describe_binding(spans) == "current joint1 0.01–0.03, 0.50 s; voltage joint2 0.20 s"
