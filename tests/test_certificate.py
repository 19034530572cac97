"""The certificate holds at every instant: the audit refines every peak between its samples.

Checked against a closed form (a pulse narrower than the samples' spacing) and against the
same model sampled every microsecond on real plans: no ratio at 1 MHz above the audit's by more
than 1e-6.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import emtraj
from emtraj.audit.peaks import refined_peaks
from emtraj.errors import SolutionFileError
from emtraj.io import load_solution
from emtraj.planning.paper import TASKS


def pulse(t: np.ndarray, centre: float, height: float, width: float) -> np.ndarray:
    return 0.5 + (height - 0.5) * np.exp(-((t - centre) / width) ** 2)


def test_a_pulse_between_two_samples_is_found_to_its_peak():
    """Two joints, each a Gaussian pulse 0.2 ms wide between samples 1 ms apart: the samples see
    0.52 and 0.51; the refined peaks are the closed form's, height and time."""
    t = np.linspace(0.0, 1.0, 1001)
    centres, heights = (0.40037, 0.70061), (1.1, 0.97)

    def ratios_at(x):
        return [np.column_stack([pulse(x, c, h, 2e-4) for c, h in zip(centres, heights,
                                                                       strict=True)])]
    sampled = ratios_at(t)[0]
    assert np.all(sampled.max(axis=0) < 0.53)
    [(peak, when)] = refined_peaks(t, [sampled], ratios_at)
    np.testing.assert_allclose(peak, heights, rtol=1e-8)
    np.testing.assert_allclose(when, centres, atol=1e-7)


def test_a_plateau_is_one_bracket_and_the_samples_peak_stands_when_nothing_hides():
    """A ratio flat at 0.95 with one sampled maximum: nothing between the samples beats it, so
    the samples' peak and time are returned as they are."""
    t = np.linspace(0.0, 1.0, 201)
    calls = []

    def ratios_at(x):
        calls.append(x.size)
        return [np.where(np.abs(x - 0.5) < 1e-12, 0.99, 0.95)[:, None]]
    [(peak, when)] = refined_peaks(t, ratios_at(t), ratios_at)
    assert peak[0] == 0.99 and when[0] == 0.5
    # the plateau's first sample and the peak: two brackets, not two hundred
    assert calls[1] == 2 * 17


def mhz_worst(solution) -> dict[tuple[str, str], float]:
    """The worst ratio per pointwise limit and joint of the model sampled every 1 µs."""
    worst: dict[tuple[str, str], float] = {}
    for a in np.arange(0.0, solution.duration, 0.05):
        t = np.arange(a, min(a + 0.05, solution.duration), 1e-6)
        if len(t) < 2:
            continue
        for c in emtraj.audit_trajectory(solution.robot, solution, times=t,
                                         refine=False).checks:
            if not c.over_the_move:
                key = (c.constraint, c.joint)
                worst[key] = max(worst.get(key, 0.0), c.ratio)
    return worst


@pytest.fixture(scope="module")
def default_task3(scara):
    """The default plan of Table 2's task 3 at μ = 1: before the refinement its voltage peaked
    at 1.0095 Ū for 37 µs between two audit samples, 1 ms before the stop."""
    return emtraj.plan(scara, *TASKS[3], mu=1.0)


@pytest.mark.parametrize("plan", ["default_task3", "scara_task3_plan", "ur5_folded_plan"])
def test_no_ratio_sampled_at_1_mhz_exceeds_the_certificate(plan, request):
    solution = request.getfixturevalue(plan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the UR5's placeholder transmissions
        worst = mhz_worst(solution)
    audit = {(c.constraint, c.joint): c.ratio for c in solution.audit.checks}
    excess = {key: worst[key] - audit[key] for key in worst}
    assert max(excess.values()) <= 1e-6, max(excess.items(), key=lambda kv: kv[1])
    assert solution.feasible and max(worst.values()) <= 1.0 + 1e-3


def benchmark_moves() -> list:
    """The nine Table 2 cases and the four arm moves of benchmarks/benchmark_adaptive.py."""
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
    from benchmark_adaptive import ARM_MOVES
    scara = [("scara", (task, mu)) for mu in (1.0, 0.6, 0.2) for task in (1, 2, 3)]
    return scara + [("arm", ARM_MOVES[name]) for name in ARM_MOVES]


@pytest.mark.slow
@pytest.mark.parametrize("kind, move", benchmark_moves(),
                         ids=lambda v: v if isinstance(v, str) else str(v[0]))
def test_every_benchmark_plan_keeps_its_certificate_at_1_mhz(kind, move):
    """The default plan of every Table 2 case and every arm move of the adaptive benchmark,
    sampled every microsecond: no ratio above the certificate by more than 1e-6 (about 8 min in
    all; ``benchmarks/benchmark_certificate.py`` prints the same figures)."""
    root = Path(__file__).resolve().parent.parent / "robots"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if kind == "scara":
            robot = emtraj.load_robot(root / "scara_irccyn")
            start, goal, mu = *TASKS[move[0]], move[1]
        else:
            folder, start, goal, mu = move
            lock = {"panda_finger_joint1": 0.02} if folder == "panda" else None
            robot = emtraj.load_robot(root / folder, lock=lock)
        solution = emtraj.plan(robot, start, goal, mu=mu)
        worst = mhz_worst(solution)
    audit = {(c.constraint, c.joint): c.ratio for c in solution.audit.checks}
    excess = {key: worst[key] - audit[key] for key in worst}
    assert max(excess.values()) <= 1e-6, max(excess.items(), key=lambda kv: kv[1])


def test_the_certificate_of_a_plan_is_the_audit_of_its_trajectory(default_task3):
    """A plan's certificate is what the public audit finds on it, refined peaks included, and
    the peaks' times lie inside the move."""
    s = default_task3
    assert emtraj.audit_trajectory(s.robot, s) == s.audit
    assert all(0.0 <= c.time <= s.duration for c in s.audit.checks)


DATA = Path(__file__).resolve().parent / "data"


def test_an_old_file_audited_on_its_samples_only_is_refused_where_it_peaks_between_them(scara):
    """The default plan of task 3 at μ = 1 as the code before the refinement wrote it (format
    3): its stored audit is what its samples give, but its voltage peaks at 1.0095 Ū between
    them: refused, naming the limit, joint, ratio and instant."""
    path = DATA / "scara_task3_format3_hidden_peak.json"
    with pytest.raises(SolutionFileError, match=r"exceeds the voltage limit of joint 'joint2' "
                       r"between its samples \(ratio 1\.0095\d* at t = 0\.8062"):
        load_solution(path, robot=scara)


def test_an_old_file_that_keeps_its_limits_loads_with_the_certificate_of_every_instant(scara):
    loaded = load_solution(DATA / "scara_format3.json", robot=scara)
    assert loaded.audit == emtraj.audit_trajectory(loaded.robot, loaded)
    assert loaded.feasible
