"""The first plan on a new robot, from a clean compile cache, for several code versions and
compile flags side by side in one run (same machine, same load).

    python benchmarks/first_plan_side_by_side.py --table xarm7=FOLDER --table z1=FOLDER \\
        --table panda=FOLDER [--code before=/path/to/an/older/checkout] [--search]

Each ``--table NAME=FOLDER`` is a robot folder whose ``motors.toml`` names its URDF (draft one
with ``emtraj motors init example-robot-data:NAME --out FOLDER``); NAME picks the move and the
locks below (the z1's gripper and the Panda's fingers locked). Every variant runs
``emtraj plan FOLDER --segments 3 --summary-json`` in a fresh process with ``EMTRAJ_CACHE_DIR``
an empty temporary folder, and prints the process wall time, its CPU time (Python and the
compiler, less sensitive to the load), the planner's build (NLP + C compile) and solve times,
and T_f, with the load average before and after. Variants:

- every ``--code LABEL=DIR`` (``PYTHONPATH=DIR``), as it is;
- this checkout as it is (``-O0`` for the large per-point functions, see emtraj.support.codegen);
- this checkout with the large functions compiled at ``-O1`` (the previous flags);
- with ``--search``, this checkout searching the default segment counts instead of 3.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent

#: name -> (start, goal, --lock or None, the gripper's start and goal where it cannot be
#: locked): moves of every arm joint, grippers locked (code without --lock plans them too,
#: from and to the locked value; a version without mimic support plans both Panda fingers).
MOVES = {
    "xarm7": ("0,0,0,0.5,0,0.5,0", "1,0.5,0.5,1.5,0.5,1,0.5", None, ""),
    "z1": ("0,0.5,-0.5,0,0,0", "1,1.5,-1.5,0.5,0.5,1", "jointGripper=0", ",0"),
    "panda": ("0,-0.785,0,-2.356,0,1.571,0.785", "0.5,-0.3,0.3,-1.8,0.3,2.0,1.2",
              "panda_finger_joint1=0.02", ",0.02,0.02"),
}

_RUN = (
    "import sys\n"
    "import emtraj.support.codegen as codegen\n"
    "if sys.argv[1] != '-':\n"
    "    codegen.LARGE_FUNCTION_FLAGS = (sys.argv[1], *codegen.LARGE_FUNCTION_FLAGS[1:])\n"
    "from emtraj.cli.main import main\n"
    "sys.exit(main(sys.argv[2:]))\n"
)


def run(code: Path, large_flags: str | None, argv: list[str]) -> dict:
    """One ``emtraj plan`` in a fresh process and cache: its summary and timings."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "EMTRAJ_CACHE_DIR": cache, "PYTHONPATH": str(code)}
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        started = time.perf_counter()
        if large_flags is None and code != HERE:  # another checkout: its own command line
            command = [sys.executable, "-m", "emtraj.cli", *argv]
        else:
            command = [sys.executable, "-c", _RUN, large_flags or "-", *argv]
        done = subprocess.run(command, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - started
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        return {"error": done.stderr.strip().splitlines()[-1:], "wall": wall}
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return {"wall": wall, "cpu": cpu, "build": summary["build_s"], "solve": summary["solve_s"],
            "duration": summary["duration_s"], "feasible": summary["feasible"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--table", action="append", default=[], metavar="NAME=FOLDER")
    parser.add_argument("--code", action="append", default=[], metavar="LABEL=DIR")
    parser.add_argument("--search", action="store_true",
                        help="also plan with the default segment search")
    args = parser.parse_args()
    variants: list[tuple[str, Path, str | None, bool]] = [
        (label, Path(folder), None, False)
        for label, folder in (item.split("=", 1) for item in args.code)
    ]
    variants += [("this, -O0 large", HERE, None, False), ("this, -O1 large", HERE, "-O1", False)]
    if args.search:
        variants.append(("this, segment search", HERE, None, True))
    print(f"{os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f} at the start")
    for item in args.table:
        name, folder = item.split("=", 1)
        start, goal, lock, gripper = MOVES[name]
        for label, code, flags, search in variants:
            locks = lock is not None and code == HERE
            argv = ["plan", folder, f"--start={start}{'' if locks else gripper}",
                    f"--goal={goal}{'' if locks else gripper}", "--summary-json", "--quiet"]
            argv += [] if search else ["--segments", "3"]
            argv += ["--lock", lock] if locks and lock else []
            load = os.getloadavg()[0]
            r = run(code, flags, argv)
            if "error" in r:
                print(f"{name:<6} {label:<22} failed after {r['wall']:.1f} s: {r['error']}")
                continue
            print(f"{name:<6} {label:<22} wall {r['wall']:6.1f} s  CPU {r['cpu']:6.1f} s  "
                  f"build {r['build']:6.1f} s  solve {r['solve']:5.1f} s  "
                  f"T_f {r['duration']:.6f} s  {'feasible' if r['feasible'] else 'INFEASIBLE'}"
                  f"  (load {load:.2f})")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
