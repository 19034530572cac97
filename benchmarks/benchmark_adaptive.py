"""The default (adaptive) planner on the paper's three SCARA tasks and on UR5 and Panda moves,
beside the paper's quintic with its search over segment counts.

Issue 10's targets: T_f <= 1.01 x optimum at μ = 1 and J <= 1.01 x optimum at μ = 0.6 and 0.2
on the three Table 2 tasks, every plan audited feasible under the exact friction model; median
wall time <= 10 s per SCARA case and <= 60 s per UR5 / Panda move.

Every case runs in a fresh process (so that the peak resident memory, ``ru_maxrss``, is that
case's own and nothing is kept from an earlier case), once with :func:`emtraj.plan`'s options
of ``spline="adaptive"`` (the B-spline of :mod:`emtraj.planning.adaptive`: tolerance 0.2 %, at most
48
segments, the default 55 s time budget) and once, side by side, with the paper's quintic and
its search over 2..6 segments (``spline="quintic"`` without ``segments``), each timed from
loading the robot to the returned plan (NLP builds included; the compile cache of
:mod:`emtraj.support.codegen` is warm after the first case). Printed per case: T_f (μ = 1) or J (μ
< 1),
its ratio to the fine-mesh optimum of issue 10 (SCARA only), the segments it ended with, the
segments of every level, why the refinement stopped, wall time and peak memory; for the arm
moves also the largest excursion [rad or m] of the joints commanded to stay put (start = goal).
Run from the repository root::

    python benchmarks/benchmark_adaptive.py                 # everything
    python benchmarks/benchmark_adaptive.py --only scara --repeat 3
    python benchmarks/benchmark_adaptive.py --only arms --methods adaptive
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
PI = 3.141592653589793

#: Fine-mesh optima of issue 10 (Coulomb friction tanh(q̇/0.001), flips out of dI/dt): T_f at
#: μ = 1, J below [s].
OPTIMUM = {
    (1, 1.0): 1.347, (2, 1.0): 1.615, (3, 1.0): 0.806,
    (1, 0.6): 0.930, (2, 0.6): 1.111, (3, 0.6): 0.568,
    (1, 0.2): 0.387, (2, 0.2): 0.462, (3, 0.2): 0.236,
}

#: Arm moves (robot folder, start, goal [rad or m], μ): a base swing and a lift of the UR5 with
#: idle joints, all six UR5 joints, and a Panda move with its fingers locked at 2 cm.
ARM_MOVES = {
    "ur5 pan swing": ("ur5", (0.0, -1.57, 1.57, -1.57, -1.57, 0.0),
                      (2.0, -1.57, 1.57, -1.57, -1.57, 0.0), 1.0),
    "ur5 lift": ("ur5", (0.0, -0.3, 0.3, -1.57, -1.57, 0.0),
                 (0.0, -1.8, 1.8, -1.57, -1.57, 0.0), 1.0),
    "ur5 six joints": ("ur5", (0.5, -1.2, 1.0, -1.4, -1.57, 0.0),
                       (-0.5, -1.8, 2.0, -0.6, -0.8, 1.0), 1.0),
    "panda reach": ("panda", (0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.8),
                    (1.0, 0.2, 0.3, -1.2, 0.4, 1.8, 0.2), 1.0),
}


#: The planners compared: emtraj.plan(spline="adaptive"), and the paper's quintic with the
#: search over segment counts (spline="quintic", no segments: the former default).
METHODS = ("adaptive", "search")


def run_case(case: list) -> dict:
    """One case in this process: plan with the defaults, and return the figures."""
    import numpy as np

    import emtraj
    from emtraj.planning.paper import TASKS

    method = case[-1]
    started = time.perf_counter()
    if case[0] == "scara":
        task, mu = case[1], case[2]
        robot = emtraj.load_robot(ROBOTS / "scara_irccyn")
        start, goal = TASKS[task]
    else:
        folder, start, goal, mu = ARM_MOVES[case[1]]
        lock = {"panda_finger_joint1": 0.02} if folder == "panda" else None
        robot = emtraj.load_robot(ROBOTS / folder, lock=lock)
    # the adaptive family, or the paper's quintic with its search over segment counts
    solution = emtraj.plan(robot, start, goal, mu=mu,
                           spline="adaptive" if method == "adaptive" else "quintic")
    wall = time.perf_counter() - started
    idle = np.flatnonzero(np.asarray(start) == np.asarray(goal))
    q = solution.evaluate(solution.audit_times()).q
    excursion = float(np.max(np.abs(q[:, idle] - np.asarray(start)[idle]))) if idle.size else 0.0
    worst = solution.audit.worst()
    second = solution.metadata.get("second_stage", {})
    return {
        "duration": solution.duration, "cost": solution.cost, "segments": solution.segments,
        "wall": wall, "feasible": solution.audit.feasible,
        "levels": [level["segments"] for level in solution.metadata.get("levels", [])],
        "stopped_by": solution.metadata.get("stopped_by", "search"),
        "second_stage": bool(second.get("applied", False)),
        "first_stage": second.get("first_stage_duration"),
        "worst": f"{worst.constraint}/{worst.joint} {worst.ratio:.4f}",
        "idle_excursion": excursion,
        "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def run_in_child(case: list) -> dict | str:
    """The figures of one case from a fresh process, or the last line of its error."""
    out = subprocess.run([sys.executable, __file__, "--case", json.dumps(case)],
                         capture_output=True, text=True, check=False)
    if out.returncode != 0:
        return (out.stderr.strip().splitlines() or ["?"])[-1]
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    """Run the cases and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=("scara", "arms"), help="only these cases")
    parser.add_argument("--tasks", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--mu", type=float, nargs="+", default=[1.0, 0.6, 0.2])
    parser.add_argument("--repeat", type=int, default=1, help="runs per case (median wall)")
    parser.add_argument("--methods", nargs="+", choices=METHODS, default=list(METHODS),
                        help="the adaptive family and/or the quintic's search over 2..6 "
                             "segments (the former default), each case side by side")
    parser.add_argument("--case", help=argparse.SUPPRESS)  # internal: one case, JSON out
    args = parser.parse_args()
    if args.case:
        print(json.dumps(run_case(json.loads(args.case))))
        return
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start")
    print(f"{'case':<16} {'mu':>4} {'method':>8} {'T_f|J [s]':>10} {'ratio':>7} {'segs':>5} "
          f"{'wall [s]':>8} {'MB':>5}  levels, stop, worst audited ratio", flush=True)
    cases: list[tuple[str, list, float]] = []
    if args.only != "arms":
        cases += [(f"scara task {t}", ["scara", t, mu, m], mu)
                  for mu in args.mu for t in args.tasks for m in args.methods]
    if args.only != "scara":
        cases += [(name, ["arm", name, m], ARM_MOVES[name][3])
                  for name in ARM_MOVES for m in args.methods]
    walls: dict[tuple[str, str], list[float]] = {}
    for name, case, mu in cases:
        method = case[-1]
        runs = [run_in_child(case) for _ in range(args.repeat)]
        failed = [r for r in runs if isinstance(r, str)]
        if failed:
            print(f"{name:<16} {mu:>4g} {method:>8}  failed: {failed[0]}", flush=True)
            continue
        ok = [r for r in runs if isinstance(r, dict)]
        wall = statistics.median(r["wall"] for r in ok)
        walls.setdefault((case[0], method), []).append(wall)
        r = ok[0]
        value = r["duration"] if mu == 1.0 else r["cost"]
        optimum = OPTIMUM.get((case[1], mu)) if case[0] == "scara" else None
        ratio = f"{value / optimum:7.4f}" if optimum else f"{'-':>7}"
        extra = "" if r["feasible"] else " INFEASIBLE"
        if case[0] != "scara":
            extra += f", idle joints move <= {r['idle_excursion']:.4f}"
        if r["second_stage"]:
            extra += f", stage 1 T_f {r['first_stage']:.4f}"
        print(f"{name:<16} {mu:>4g} {method:>8} {value:>10.4f} {ratio} {r['segments']:>5} "
              f"{wall:>8.1f} {r['rss_mb']:>5.0f}  {r['levels']}, {r['stopped_by']}, "
              f"{r['worst']}{extra}", flush=True)
    for (kind, method), values in walls.items():
        print(f"median wall, {kind}, {method}: {statistics.median(values):.1f} s over "
              f"{len(values)} cases")
    print(f"load average at end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
