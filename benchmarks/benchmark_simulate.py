"""Wall time of the simulator per simulated second, on the SCARA and the UR5.

Each robot plays a rest-to-rest quintic (1 s, then 0.2 s at rest) between the moves of
examples/05_simulate_section_v.py, with the default settings (200 Hz controller, 1 kHz current
loops, RK4 step min(L/R)/20 or less). Prints the step, the steps per simulated second, the wall
time and the CPU time of this process per simulated second, the wall time per step, and the
machine's load average (the simulator runs on one core; on a loaded machine the CPU time is the
steadier figure)::

    python benchmarks/benchmark_simulate.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

import emtraj
from emtraj.planning.paper import TASKS
from emtraj.simulation import DesiredTrajectory, simulate

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
MOVES = {
    "scara_irccyn": (TASKS[3][0], TASKS[3][1]),
    "ur5": ((0.0, -1.4, 2.4, -1.57, -1.57, 0.0), (0.5, -0.9, 1.9, -1.57, -1.57, 0.0)),
}


def quintic(robot: emtraj.Robot, start, goal, duration: float = 1.0) -> DesiredTrajectory:
    t = np.linspace(0.0, duration, 201)
    s = (t / duration)[:, None]
    d = np.asarray(goal) - np.asarray(start)
    q = np.asarray(start) + d * (10 * s**3 - 15 * s**4 + 6 * s**5)
    qd = d * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    qdd = d * (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    return DesiredTrajectory.from_arrays(t, q, qd, qdd, joint_names=robot.joint_names,
                                         source=f"{robot.name} quintic")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per robot (best is kept)")
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"{'robot':<14}{'dof':>4}{'step µs':>9}{'steps/s':>9}{'wall/sim s':>12}"
          f"{'cpu/sim s':>11}{'µs/step':>9}{'runs':>6}")
    for name, (start, goal) in MOVES.items():
        robot = emtraj.load_robot(ROBOTS / name)
        trajectory = quintic(robot, start, goal)
        ratios, cpu = [], []
        for _ in range(args.repeat):
            began = time.process_time()
            result = simulate(trajectory, robot)
            cpu.append((time.process_time() - began) / result.t[-1])
            ratios.append(result.wall_time_s / result.t[-1])
        steps_per_second = 1.0 / result.step_s
        best = min(ratios)
        print(f"{name:<14}{robot.dof:>4}{result.step_s * 1e6:>9.1f}{steps_per_second:>9.0f}"
              f"{best:>12.2f}{min(cpu):>11.2f}{best / steps_per_second * 1e6:>9.1f}"
              f"{args.repeat:>6}   (wall of all runs: {', '.join(f'{r:.2f}' for r in ratios)})")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
