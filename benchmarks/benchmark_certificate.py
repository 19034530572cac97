"""What the certificate of a default plan is worth between the audit's samples (issue 32).

For every case (the paper's nine Table 2 cases; with ``--only arms`` the UR5 and Panda moves of
``benchmark_adaptive.py``), in a fresh process: the default plan (:func:`emtraj.plan`), then

- ``audit``: the plan's own certificate, the worst ratio to each limit;
- ``1 MHz``: the same model (emtraj's signals, exact friction) sampled every 1 µs over the whole
  move, and its largest excess over the certificate (``excess``: <= 1e-6 is the target);
- ``indep.``: an independent re-implementation (``tests/exact_model.py``: numeric Pinocchio,
  F_c·sign(q̇) moving, both extremes at rest, no emtraj dynamics) on the plan's kinematics
  every 10 µs (100 kHz);
- ``CSV``: the largest |current| / Ī and |voltage| / Ū in the CSV that ``emtraj plan --csv F
  --rate 100000`` writes (the envelope columns where the file has them);
- the audit's wall time on the plan's audit-grid samples, with the peaks between them refined
  (the certificate) and on the samples only (median of 5 runs, side by side in one process).

Run from the repository root (it also runs on a checkout without the refinement: then the
audit is the sampled one)::

    python benchmarks/benchmark_certificate.py               # the nine SCARA cases
    python benchmarks/benchmark_certificate.py --only arms
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# this checkout's emtraj, whatever is installed, and its tests' independent model
sys.path[:0] = [str(ROOT), str(ROOT / "tests"), str(ROOT / "benchmarks")]

#: The pointwise limits compared (the RMS current is an integral: not a sampling question).
POINTWISE = ("position", "motor_speed", "current", "voltage", "current_rate")


def sampled_worst(robot, solution, rate_hz: float, chunk_s: float = 0.05) -> dict[str, float]:
    """The worst ratio per limit and joint of emtraj's model sampled at ``rate_hz``."""
    import numpy as np

    import emtraj

    worst: dict[str, float] = {}
    for a in np.arange(0.0, solution.duration, chunk_s):
        t = np.arange(a, min(a + chunk_s, solution.duration), 1.0 / rate_hz)
        if len(t) < 2:
            continue
        try:
            audit = emtraj.audit_trajectory(robot, solution, times=t, refine=False)
        except TypeError:  # a checkout whose audit has no refinement
            audit = emtraj.audit_trajectory(robot, solution, times=t)
        for c in audit.checks:
            if not c.over_the_move:
                key = f"{c.constraint}/{c.joint}"
                worst[key] = max(worst.get(key, 0.0), c.ratio)
    return worst


def independent_worst(solution, rate_hz: float) -> dict[str, float]:
    """tests/exact_model.py's worst ratio per limit on kinematics sampled at ``rate_hz``."""
    import numpy as np
    from exact_model import exact_ratios

    t = np.arange(0.0, solution.duration, 1.0 / rate_hz)
    k = [solution.spline.evaluate(solution.waypoints, solution.duration, t, d) for d in range(4)]
    return exact_ratios(solution.robot, solution.motors, t, *k)


def csv_worst(solution, rate_hz: float) -> dict[str, float]:
    """The largest |I| / Ī and |U| / Ū in the plan's CSV at ``rate_hz``."""
    import numpy as np

    with tempfile.TemporaryDirectory() as folder:
        path = solution.to_csv(Path(folder) / "plan.csv", rate_hz=rate_hz)
        with path.open() as file:
            header = next(csv.reader(file))
        table = np.loadtxt(path, delimiter=",", skiprows=1)
    out = {}
    for j, joint in enumerate(solution.robot.joint_names):
        for quantity, limit in (("current", solution.motors.current_limit[j]),
                                ("voltage", solution.motors.voltage_limit[j])):
            names = [f"{joint}.{quantity}{b}" for b in ("", "_lo", "_hi")]
            cols = [header.index(n) for n in names if n in header]
            out[f"{quantity}/{joint}"] = float(np.max(np.abs(table[:, cols])) / limit)
    return out


def audit_seconds(solution) -> tuple[float | None, float]:
    """Median wall time [s] of the plan's audit on its audit grid's samples, with the peaks
    between them refined (None on a checkout without the refinement) and without."""
    import emtraj

    kinematics = ("q", "qd", "qdd", "qddd")
    t = solution.audit_times()
    samples = {"t": t} | {name: solution.spline.evaluate(solution.waypoints, solution.duration,
                                                         t, k)
                          for k, name in enumerate(kinematics)}
    args = (solution.robot, samples, solution.motors, solution.constraints)

    def timed(**options) -> float:
        runs = []
        for _ in range(5):
            started = time.perf_counter()
            emtraj.audit_trajectory(*args, mu=solution.mu, **options)
            runs.append(time.perf_counter() - started)
        return statistics.median(runs)

    try:
        from emtraj.audit.dense import spline_evaluator
    except ImportError:  # a checkout before the refinement
        return None, timed()
    exact = spline_evaluator(solution.spline, solution.waypoints, solution.duration)
    return timed(between=exact), timed()


def run_case(case: list) -> dict:
    """One case in this process."""
    from benchmark_adaptive import ARM_MOVES, OPTIMUM

    import emtraj

    warnings.simplefilter("ignore")
    if case[0] == "scara":
        try:
            from emtraj.planning.paper import TASKS
        except ImportError:  # a checkout before the layers
            from emtraj.paper import TASKS

        task, mu = case[1], case[2]
        robot = emtraj.load_robot(ROOT / "robots" / "scara_irccyn")
        start, goal = TASKS[task]
        optimum = OPTIMUM[(task, mu)]
    else:
        folder, start, goal, mu = ARM_MOVES[case[1]]
        lock = {"panda_finger_joint1": 0.02} if folder == "panda" else None
        robot = emtraj.load_robot(ROOT / "robots" / folder, lock=lock)
        optimum = None
    started = time.perf_counter()
    solution = emtraj.plan(robot, start, goal, mu=mu)
    wall = time.perf_counter() - started
    audit = {f"{c.constraint}/{c.joint}": c.ratio for c in solution.audit.checks
             if c.constraint in POINTWISE}
    mhz = sampled_worst(robot, solution, 1e6)
    refined, sampled = audit_seconds(solution)
    return {
        "value": solution.duration if mu == 1.0 else solution.cost,
        "ratio": None if optimum is None else solution.cost / optimum,
        "wall": wall, "audit": max(audit.values()), "mhz": max(mhz.values()),
        "excess": max(mhz[k] - audit[k] for k in mhz),
        "indep": max(v for k, v in independent_worst(solution, 1e5).items() if k in POINTWISE),
        "csv": max(csv_worst(solution, 1e5).values()),
        "refined_s": refined, "sampled_s": sampled,
    }


def main() -> None:
    """Every case in a fresh process, one table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", choices=("scara", "arms"), default="scara")
    parser.add_argument("--case", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.case:
        print(json.dumps(run_case(json.loads(args.case))))
        return
    from benchmark_adaptive import ARM_MOVES

    cases = ([["scara", task, mu] for mu in (1.0, 0.6, 0.2) for task in (1, 2, 3)]
             if args.only == "scara" else [["arm", name] for name in ARM_MOVES])
    print(f"{'case':<18} {'T_f or J':>9} {'/opt':>7} {'wall':>6} {'audit':>9} {'1 MHz':>9} "
          f"{'excess':>9} {'indep.':>9} {'CSV':>9} {'audit s':>8} {'sampled':>8}")
    for case in cases:
        done = subprocess.run([sys.executable, __file__, "--case", json.dumps(case)],
                              capture_output=True, text=True, check=False, cwd=ROOT)
        name = " ".join(str(c) for c in case[1:])
        if done.returncode != 0:
            print(f"{name:<18} failed: {(done.stderr.strip().splitlines() or ['?'])[-1]}")
            continue
        r = json.loads(done.stdout.strip().splitlines()[-1])
        ratio = f"{r['ratio']:.4f}" if r["ratio"] is not None else "-"
        refined = f"{r['refined_s']:.3f}" if r["refined_s"] is not None else "-"
        print(f"{name:<18} {r['value']:>9.4f} {ratio:>7} {r['wall']:>6.1f} {r['audit']:>9.6f} "
              f"{r['mhz']:>9.6f} {r['excess']:>9.1e} {r['indep']:>9.6f} {r['csv']:>9.6f} "
              f"{refined:>8} {r['sampled_s']:>8.3f}", flush=True)


if __name__ == "__main__":
    main()
