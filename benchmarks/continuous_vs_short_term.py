"""The paper's claim measured (issue 11, item 8a): cycle time with the motors in their
continuous range only (|I| <= I_c, eq. 9c as the instantaneous bound; the RMS bound 14f is then
implied) against the short-term range (|I| <= I_bar = min(I_p, I_A)) with the RMS bound (14f),
on the UR5 and Panda tables (I_p / I_c = 17/8 A and 7.25/5.5 A). On the SCARA the comparison
is void: Table 1's I_c exceeds I_bar, so both cases are the same problem.

    PYTHONPATH=. python benchmarks/continuous_vs_short_term.py [--segments 3] [--robots ur5,panda]
        [--workers 2]

Each move is its own two-candidate study, so the limits printed are that move's.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path
from typing import Any

from emtraj.design import Candidate, DesignTask, Study
from emtraj.model.robot import load_robot

#: The robot folders of this checkout (not those of another installed copy of emtraj).
ROBOTS = Path(__file__).resolve().parent.parent / "robots"

#: A move: its name, start and goal joint positions [rad, m].
Move = tuple[str, tuple[float, ...], tuple[float, ...]]

#: Moves against gravity where the current bound binds, not the motor speed alone (short lifts
#: of a loaded arm). The long moves this script measured first ran at the motor-speed bound in both
#: ranges (0 % gain): the current range cannot matter where the speed binds.
MOVES: dict[str, list[Move]] = {
    "ur5": [
        ("fold", (0.0, -1.4, 2.4, -1.57, -1.57, 0.0), (0.5, -0.9, 1.9, -1.57, -1.57, 0.0)),
        ("lift", (0.0, -0.3, 0.3, -1.57, -1.57, 0.0), (0.0, -0.9, 0.9, -1.57, -1.57, 0.0)),
        ("raise", (0.0, -1.2, 1.0, -1.57, -1.57, 0.0), (0.0, -0.6, 0.6, -1.57, -1.57, 0.0)),
    ],
    "panda": [
        ("lift", (0.0, 0.6, 0.0, -1.2, 0.0, 1.8, 0.8, 0.02),
         (0.0, -0.2, 0.0, -1.2, 0.0, 1.8, 0.8, 0.02)),
        ("raise", (0.0, 1.0, 0.0, -0.8, 0.0, 1.8, 0.8, 0.02),
         (0.0, 0.4, 0.0, -1.6, 0.0, 2.0, 0.8, 0.02)),
    ],
}


#: The limit families whose worst ratio is reported; a ratio within 1e-3 of 1 (the audit's
#: feasibility tolerance) counts as binding.
FAMILIES = ("position", "motor_speed", "current", "voltage", "current_rate", "rms_current")
BINDING = 0.999


def binding(row: dict[str, Any]) -> str:
    """The limits a study row reaches (ratio >= BINDING), with their joints."""
    hits = [f"{c} ({row[f'worst.{c}.joint']})" for c in FAMILIES
            if float(row[f"worst.{c}"]) >= BINDING]
    return ", ".join(hits) or "none"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", type=int, default=3)
    parser.add_argument("--robots", default="ur5,panda", help="comma-separated (default both)")
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args()
    print(f"{os.cpu_count()} cores, load average {_load()}; quintic, {args.segments} segments, "
          f"mu = 1; one study per move (two candidates), so the limits are per move")
    started = time.perf_counter()
    for name in args.robots.split(","):
        robot = load_robot(ROBOTS / name)
        table = robot.require_motors().motors
        continuous = tuple(dataclasses.replace(m, peak_current=m.continuous_current)
                           for m in table)
        candidates = [Candidate("short-term + RMS", table),
                      Candidate("continuous only", continuous)]
        print(f"\n{name}")
        print(f"  {'move':<6}{'short-term+RMS T_f [s]':>24}{'continuous T_f [s]':>20}"
              f"{'gain [%]':>10}")
        details = []
        for label, start, goal in MOVES[name]:
            study = Study(robot, (DesignTask(label, start, goal),), candidates,
                          segments=args.segments, max_duration=20.0, warm_start="off")
            rows = {r["candidate"]: r for r in
                    study.run(None, workers=args.workers, progress=False).rows}
            short, cont = rows["short-term + RMS"], rows["continuous only"]
            if short["status"] == cont["status"] == "feasible":
                t_s, t_c = short[f"{label}.T_f_s"], cont[f"{label}.T_f_s"]
                print(f"  {label:<6}{t_s:>24.4f}{t_c:>20.4f}{100 * (t_c - t_s) / t_c:>10.1f}")
            else:
                print(f"  {label:<6} short-term+RMS {short['status']}, continuous "
                      f"{cont['status']}: no gain")
            for cand, row in rows.items():
                if row["status"] != "feasible":
                    details.append(f"  {label} {cand}: {row['status']}: {row['reason']}")
                    continue
                ratios = ", ".join(f"{c} {float(row[f'worst.{c}']):.3f} "
                                   f"({row[f'worst.{c}.joint']})" for c in FAMILIES)
                details.append(f"  {label} {cand}: binding {binding(row)}; worst ratios: "
                               f"{ratios}")
        print("\n".join(details))
    print(f"\nwall time {time.perf_counter() - started:.0f} s, load average {_load()}")


def _load() -> str:
    """The 1, 5 and 15 minute load averages."""
    return " / ".join(f"{x:.2f}" for x in os.getloadavg())


if __name__ == "__main__":
    main()
