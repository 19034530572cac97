"""Plans per second of a small SCARA design study: NLPs rebuilt for every candidate vs reused,
cold vs warm-started from the nearest solved neighbour, and 1 vs 2 worker processes.

    PYTHONPATH=. python benchmarks/benchmark_design.py [--candidates 12]

The candidates change joint 1's torque constant and joint 2's gear ratio and rotor inertia
(N = 1, J_m = 0 or N = 1.5, J_m = 1e-4 kg·m²): every drive field is an NLP parameter, so a
reusing worker builds one NLP and re-solves it with ``motors=``; the baseline (``reuse=False``)
loads the robot with the candidate's table and builds a Planner for every candidate, as a
hand-written loop over motor tables would. Warm starts (``warm_start="nearest"``) start each
solve from the nearest solved candidate's T_f and control points alone (the default starts
when that fails); ``"add"`` tries it with the default starts. The script prints how far each
mode's transfer times are from the cold reused ones. The 2-worker figure includes starting the
worker processes (each imports emtraj and builds its own NLP).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np

from emtraj.design import Candidate, DesignTask, Study
from emtraj.model.robot import load_robot
from emtraj.planning.paper import TASKS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", type=int, default=12,
                        help="candidates (a multiple of 2; default 12)")
    args = parser.parse_args()
    robot = load_robot("scara_irccyn")
    joint1, joint2 = robot.motors["joint1"], robot.motors["joint2"]
    candidates = []
    for k in np.linspace(1.2, 1.6, max(args.candidates // 2, 1)):
        for gear, rotor in ((1.0, 0.0), (1.5, 1e-4)):
            candidates.append(Candidate(
                label=f"K1={k:.4f} N2={gear}",
                motors=(dataclasses.replace(joint1, torque_constant=float(k)),
                        dataclasses.replace(joint2, gear_ratio=gear, rotor_inertia=rotor))))
    tasks = (DesignTask("task3", *TASKS[3]),)
    plans = len(candidates) * len(tasks)
    print(f"SCARA, {len(candidates)} candidates x {len(tasks)} task, quintic, 3 segments; "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start")
    durations = {}
    for name, reuse, warm, workers in (
            ("rebuilt every time, cold, 1 worker", False, "off", 1),
            ("reused, cold, 1 worker", True, "off", 1),
            ("reused, warm (nearest), 1 worker", True, "nearest", 1),
            ("reused, warm (add), 1 worker", True, "add", 1),
            ("reused, cold, 2 workers", True, "off", 2),
            ("reused, warm (nearest), 2 workers", True, "nearest", 2)):
        study = Study(robot, tasks, candidates, segments=3, reuse=reuse, warm_start=warm)
        started = time.perf_counter()
        result = study.run(None, workers=workers, progress=False)
        wall = time.perf_counter() - started
        durations[name] = {r["candidate"]: r["task3.T_f_s"] for r in result.rows}
        feasible = sum(r["status"] == "feasible" for r in result.rows)
        print(f"  {name:<36} {wall:7.2f} s  {plans / wall:6.2f} plans/s  "
              f"({feasible}/{len(candidates)} feasible)")
    reference = durations["reused, cold, 1 worker"]
    for name, values in durations.items():
        gaps = [abs(values[c] - reference[c]) / reference[c] for c in reference]
        print(f"  {name:<36} T_f vs 'reused, cold, 1 worker': largest relative difference "
              f"{max(gaps):.2e}, mean {np.mean(gaps):.2e}")
    print(f"load average {os.getloadavg()[0]:.2f} at end")


if __name__ == "__main__":
    main()
