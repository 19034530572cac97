"""04 — How far is a spline plan from the optimum? The fine-mesh reference on SCARA task 3.

:func:`emtraj.reference.refinement.reference_solution` solves the same problem (eqs. 12–14) by a
direct
method over all smooth motions: piecewise-constant jerk on a mesh, every constraint at every
node, free final time, the mesh doubled until T settles. Here Table 2's task 3 is planned at
μ = 1 (minimum time) with a quintic spline of 5 segments, and the reference is started from that
plan. The mesh is capped at MAX_INTERVALS = 320 (the default cap, written out here to show
the knob): each doubling of the mesh costs about twice the previous one, and the whole example
takes about 15 s; a cap of 80 takes about 5 s and leaves T about 1 % higher. On the finest mesh
T still falls by a few tenths of a per cent per doubling, so the gap to the finest mesh is a
little smaller than the gap to the true optimum; the extrapolation 2 T_N − T_(N/2) estimates the
mesh limit, and the gap to it is printed too.

    python examples/04_reference_gap.py
"""

from __future__ import annotations

import math
import sys

import emtraj
from emtraj.reference.refinement import reference_solution

#: Table 2, task 3: start and goal joint angles [rad].
START = (0.0, math.pi / 6)
GOAL = (math.pi / 4, 0.0)
SEGMENTS = 5
MAX_INTERVALS = 320


def main() -> int:
    robot = emtraj.load_robot("scara_irccyn")
    plan = emtraj.plan(robot, START, GOAL, mu=1.0, spline="quintic", segments=SEGMENTS)
    print(f"{robot.name}, task 3, μ = 1")
    print(f"  quintic spline, {SEGMENTS} segments: T_f = {plan.duration:.4f} s "
          f"(solve {plan.stats.solve_time:.2f} s)")

    ref = reference_solution(robot, START, GOAL, mu=1.0, initial=plan,
                             max_intervals=MAX_INTERVALS)
    print(f"  fine-mesh reference, {ref.solve_time:.1f} s"
          f"{'' if ref.converged else ' (stopped at the cap before T settled)'}:")
    for intervals, duration, _ in ref.history:
        print(f"    N = {intervals:3d} intervals: T = {duration:.4f} s")
    print(f"    extrapolated to the mesh limit: T = {ref.extrapolated_duration:.4f} s")
    gap = 100.0 * (plan.duration / ref.duration - 1.0)
    gap_limit = 100.0 * (plan.duration / ref.extrapolated_duration - 1.0)
    print(f"  the spline plan is {gap:.1f} % slower than the reference on {ref.intervals} "
          f"intervals,\n  {gap_limit:.1f} % slower than the extrapolated mesh limit")
    return 0


if __name__ == "__main__":
    sys.exit(main())
