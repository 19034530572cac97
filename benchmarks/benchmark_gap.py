"""The optimality gap of the default plan (``emtraj plan ... --gap``) on the UR5 and Panda moves.

Issue 10's target: on every UR5 and Panda move the default plan's ``--gap`` is at most 2 %. Per
move, in a fresh process: :func:`emtraj.plan` with its defaults (timed), then
:meth:`emtraj.Solution.optimality_gap` with its defaults (the fine-mesh reference warm-started
from the plan, within ``emtraj.planning.gap.MAX_WALL_TIME`` = 120 s; timed). Printed: the plan's
T_f, the
reference's finest T and nodes, the gap, the reference's last change between meshes (how far it
is from converged), the gap to its extrapolated mesh limit, the meshes' iterations and why the
refinement stopped. The moves are those of ``benchmarks/benchmark_toppra.py``'s arm cases
named on the command line (all of its UR5 and Panda moves by default). Run from the repository
root::

    python benchmarks/benchmark_gap.py
    python benchmarks/benchmark_gap.py "ur5 pan swing" "ur5 six joints"
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchmark_toppra import CASES  # noqa: E402  (the moves, beside this file)

ROBOTS = Path(__file__).resolve().parent.parent / "robots"


def run_case(name: str) -> dict:
    """Plan one move with the defaults, then its gap; the figures."""
    import emtraj

    case = next(c for c in CASES if c.name == name)
    started = time.perf_counter()
    robot = emtraj.load_robot(ROBOTS / case.robot)  # as benchmark_toppra.py loads it
    solution = emtraj.plan(robot, case.start, case.goal, mu=1.0)
    planned = time.perf_counter()
    gap = solution.optimality_gap()
    return {"plan_s": solution.duration, "plan_wall": planned - started,
            "gap_wall": time.perf_counter() - planned, **gap.to_dict()}


def main() -> None:
    """Run the moves, one process each, and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("moves", nargs="*", help="moves of benchmark_toppra.py (default: arms)")
    parser.add_argument("--case", help=argparse.SUPPRESS)  # internal: one move, JSON out
    args = parser.parse_args()
    if args.case:
        print(json.dumps(run_case(args.case)))
        return
    moves = args.moves or [c.name for c in CASES if c.robot != "scara_irccyn"]
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start")
    print(f"{'move':<18} {'T_f [s]':>8} {'ref [s]':>8} {'nodes':>5} {'gap %':>6} {'change %':>8} "
          f"{'extrap %':>8} {'plan [s]':>8} {'gap [s]':>7}  meshes (N: T), stop", flush=True)
    for name in moves:
        out = subprocess.run([sys.executable, __file__, "--case", name], capture_output=True,
                             text=True, check=False)
        if out.returncode != 0:
            print(f"{name:<18} failed: {(out.stderr.strip().splitlines() or ['?'])[-1]}",
                  flush=True)
            continue
        r = json.loads(out.stdout.strip().splitlines()[-1])
        change = r["mesh_change_percent"]
        extrapolated = r["extrapolated_gap_percent"]
        meshes = ", ".join(f"{h['intervals']}: {h['value_s']:.4f}" for h in r["history"])
        print(f"{name:<18} {r['plan_s']:>8.4f} {r['reference_s']:>8.4f} {r['nodes']:>5} "
              f"{r['gap_percent']:>6.2f} {'-' if change is None else f'{change:.2f}':>8} "
              f"{'-' if extrapolated is None else f'{extrapolated:.2f}':>8} "
              f"{r['plan_wall']:>8.1f} {r['gap_wall']:>7.1f}  {meshes}, "
              f"{r['note'] or 'converged'}", flush=True)
    print(f"load average at end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
