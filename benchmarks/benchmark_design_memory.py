"""Memory of a long design study: does the study's process grow with its candidates?

    PYTHONPATH=. python benchmarks/benchmark_design_memory.py [--candidates 2000] [--segments 1]
        [--workers 1] [--every 100]

The study: the IRCCyN SCARA (robots/scara_irccyn), task 3 of Table 2, ``--candidates`` random
drives (both joints' gear ratio in [1, 2], torque constant in [1.2, 1.6] N·m/A log-uniform and
rotor inertia in [0, 1e-4] kg·m²), warm-started from the nearest solved candidate (the default),
every row streamed to a CSV in a temporary folder and the table rewritten ranked at the end.
Every candidate is a real plan (screening, IPOPT solve, dense audit, the warm-start guard); the
cheap part is the NLP: ``--segments 1`` (one quintic segment) makes each plan a few hundredths
of a second, so 2,000 candidates take about two minutes on one core. More segments cost time,
not a different memory path.

What it measures: the resident set size (``VmRSS`` of ``/proc/<pid>/status``) of the study's
process after its first row, every ``--every`` rows, and after the ranked rewrite. With
``--workers 1`` (the default) that one process runs everything that could grow: the rows kept
for the ranking, the submitted work, the Planner cache, the warm-start stores, CasADi's and
IPOPT's allocations. With ``--workers N`` the workers' RSS (summed) is printed beside it. The
Python blocks allocated (``sys.getallocatedblocks``) tell Python objects from native memory.
The verdict is the RSS growth from row 100 to the last row against 10 %. Linux only (``/proc``).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

from emtraj.design import DesignTask, Study, base_candidate, parse_vary, vary_candidates
from emtraj.model.robot import load_robot
from emtraj.planning.paper import TASKS

#: The growth from row 100 to the last row the issue allows.
ALLOWED_GROWTH = 0.10


def rss(pid: int | str = "self") -> int:
    """The resident set size of a process [bytes] (0 when it is gone)."""
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def worker_pids() -> list[int]:
    """This process's pool workers (spawned children)."""
    me, found = os.getpid(), []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", encoding="ascii", errors="replace") as stat:
                parent = int(stat.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{entry}/cmdline", "rb") as cmdline:
                command = cmdline.read()
        except (OSError, ValueError, IndexError):
            continue
        if parent == me and b"spawn_main" in command:
            found.append(int(entry))
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", type=int, default=2000, help="default 2000")
    parser.add_argument("--segments", type=int, default=1, help="spline segments (default 1)")
    parser.add_argument("--workers", type=int, default=1, help="worker processes (default 1: "
                        "inline, one process holds everything)")
    parser.add_argument("--every", type=int, default=100, help="rows between samples")
    args = parser.parse_args()
    if not Path("/proc/self/status").exists():
        sys.exit("this benchmark reads /proc: Linux only")
    robot = load_robot("scara_irccyn")
    base = base_candidate(robot, robot.joint_names)
    specs = [parse_vary("gear_ratio=1:2:2"), parse_vary("torque_constant=1.2:1.6:2:log"),
             parse_vary("rotor_inertia=0:1e-4:2")]
    candidates = vary_candidates([base], specs, sample=args.candidates, seed=7)
    candidates = tuple(dataclasses.replace(c, label=f"#{i:05d} {c.label}")
                       for i, c in enumerate(candidates))
    study = Study(robot, (DesignTask("task3", *TASKS[3]),), candidates,
                  segments=args.segments)
    print(f"SCARA, task 3, {len(candidates)} random candidates (gear ratio, torque constant, "
          f"rotor inertia of both joints), quintic, {args.segments} segment(s), warm starts "
          f"nearest, {args.workers} worker(s); {os.cpu_count()} cores, load average "
          f"{os.getloadavg()[0]:.2f} at start")
    samples: list[tuple[int, float, int, int, int]] = []
    started = time.perf_counter()
    count = 0

    def sample(row_count: int, where: str = "") -> None:
        workers = sum(rss(pid) for pid in worker_pids()) if args.workers > 1 else 0
        samples.append((row_count, time.perf_counter() - started, rss(),
                        sys.getallocatedblocks(), workers))
        n, wall, mine, blocks, theirs = samples[-1]
        extra = f"  workers {theirs / 2**20:8.1f} MB" if args.workers > 1 else ""
        print(f"  {where or 'row'} {n:5d}  {wall:7.1f} s  RSS {mine / 2**20:8.1f} MB  "
              f"Python blocks {blocks:9d}{extra}", flush=True)

    def on_row(row: dict) -> None:
        nonlocal count
        count += 1
        if count == 1 or count % args.every == 0 or count == len(candidates):
            sample(count)

    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "memory.csv"
        result = study.run(out, workers=args.workers, progress=False, on_row=on_row)
        sample(count, "end")  # after the ranked rewrite
        size = out.stat().st_size
    feasible = sum(r["status"] == "feasible" for r in result.rows)
    print(f"{len(result.rows)} rows ({feasible} feasible), CSV {size / 1024:.0f} KiB, "
          f"{samples[-1][1]:.0f} s, load average {os.getloadavg()[0]:.2f} at end")
    first = next((n for n, *_ in samples if n >= args.every), None)
    if first is None:
        print(f"fewer than {args.every} rows: no growth figure")
        return
    low = next(s for s in samples if s[0] == first)
    streamed = samples[-2]  # the last row's, before the ranking
    for name, high in ((f"row {count}", streamed), ("the end (ranked and rewritten)",
                                                     samples[-1])):
        growth = (high[2] - low[2]) / low[2]
        print(f"RSS growth from row {first} to {name}: {(high[2] - low[2]) / 2**20:+.1f} MB "
              f"({100 * growth:+.1f} %; allowed {100 * ALLOWED_GROWTH:.0f} %): "
              f"{'PASS' if growth < ALLOWED_GROWTH else 'FAIL'}")
        print(f"  Python blocks {high[3] - low[3]:+d} ({100 * (high[3] - low[3]) / low[3]:+.1f} "
              "%: the rows kept for the ranking)")
        if args.workers > 1 and low[4] and high[4]:  # at the end the pool is gone
            print(f"  workers' RSS {(high[4] - low[4]) / 2**20:+.1f} MB "
                  f"({100 * (high[4] - low[4]) / low[4]:+.1f} %)")

if __name__ == "__main__":
    main()
