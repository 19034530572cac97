"""01 — A first plan: the paper's SCARA, Table 2's task 1, at μ = 0.6 (mostly time, some energy).

Loads the shipped robot folder ``robots/scara_irccyn`` by name, plans the move (the number of
spline segments is searched), prints the transfer time T_f, the cost J of eq. (12) and the worst
ratio to each limit of eq. (14) on the audit grid, and writes the trajectory at 200 Hz as CSV into
a new temporary folder, or into the folder given as the first argument. About 10 s.

    python examples/01_first_plan.py [OUT_DIR]
"""

from __future__ import annotations

import math
import sys
import tempfile
from pathlib import Path

import emtraj

#: Table 2, task 1: start and goal joint angles [rad].
START = (0.0, -math.pi / 4)
GOAL = (2 * math.pi / 3, math.pi / 4)
MU = 0.6


def main(argv: list[str]) -> int:
    out_dir = Path(argv[0]) if argv else Path(tempfile.mkdtemp(prefix="emtraj_01_"))
    out_dir.mkdir(parents=True, exist_ok=True)

    robot = emtraj.load_robot("scara_irccyn")
    solution = emtraj.plan(robot, START, GOAL, mu=MU, spline="quintic")

    print(f"{robot.name}: quintic spline, {solution.segments} segments, μ = {MU}")
    print(f"  transfer time T_f = {solution.duration:.4f} s, cost J = {solution.cost:.4f} s")
    print(f"  audit on {solution.audit.n_points} points: "
          f"{'feasible' if solution.audit.feasible else 'INFEASIBLE'}")
    print("  worst ratio to each limit:")
    for name, check in solution.audit.worst_by_constraint().items():
        where = "over the move" if check.over_the_move else f"at t = {check.time:.3f} s"
        print(f"    {name:<13} (eq. {check.equation})  {check.ratio:.4f}  "
              f"joint {check.joint}, {where}")

    csv_path = out_dir / "scara_task1.csv"
    solution.to_csv(csv_path, rate_hz=200.0)
    print(f"  trajectory at 200 Hz: {csv_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
