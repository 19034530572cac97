"""The speed hull (emtraj.transcription.hull) against grid tightening, on a speed-bound move.

A motor speed exceeded between grid points of a B-spline plan is repaired either by tightening
the grid rows next to the excess (``hull_repair=False``, as for every other limit) or by the
limit of eq. (14b) on the control points of p'(τ) over the spans that hold the excess (the
default). This script solves one B-spline family at a time (:meth:`emtraj.Planner.solve_family`,
the adaptive levels' settings: local tightening, warm re-solves, the RMS current lazily) for
the SCARA's task 2 with its motors' speed limits at 30 % (so that both joints cruise at their
limit), on uniform families of several sizes, four ways:

* ``grid``: grid tightening (``hull_after=None``);
* ``first/1``: the hull at the first excess, on the spans' own derivative control points
  (``hull_after=0``, ``SUBDIVISION = 1``);
* ``first``: the hull at the first excess, on four sub-spans per span (the shipped
  ``SUBDIVISION``);
* ``default``: the shipped policy, the hull at an excess after one tightening of that joint's
  motor speed (``hull_after=1``).

Printed per family and way: T_f [s], repairs, the largest audited motor-speed ratio, and wall
time [s]. Run from the repository root::

    python benchmarks/benchmark_speed_hull.py
    python benchmarks/benchmark_speed_hull.py --segments 4 8
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time
from pathlib import Path

import numpy as np

import emtraj
from emtraj.planning.planner import StartingGuess, planner_for
from emtraj.splines.bspline import BSplineFamily
from emtraj.transcription import hull

ROBOTS = Path(__file__).resolve().parent.parent / "robots"

#: The share of the SCARA's motor-speed limits this benchmark plans with [-].
SPEED_SHARE = 0.3


def run(segments: int, way: str) -> tuple[float, int, float, float]:
    """(T_f [s], repairs, largest motor-speed ratio, wall [s]) of one family solved one way."""
    robot = emtraj.load_robot(ROBOTS / "scara_irccyn")
    nominal = robot.motor_parameters
    motors = dataclasses.replace(
        nominal, max_motor_speed=np.asarray(nominal.max_motor_speed) * SPEED_SHARE)
    planner = planner_for(robot)
    task = planner.check_task((0.0, 0.0), (math.pi, 0.0), 1.0, motors)
    family = BSplineFamily.uniform(segments)
    guess = planner.starting_guess(family, task, motors, StartingGuess("minimum_jerk", 1.0), 0)
    shipped = hull.SUBDIVISION
    hull.SUBDIVISION = 1 if way == "first/1" else shipped
    after = {"grid": None, "first/1": 0, "first": 0, "default": 1}[way]
    try:
        started = time.perf_counter()
        result = planner.solve_family(task, family, 6, [guess], motors=motors,
                                      tightening="local", lazy_means=True, warm=True,
                                      hull_after=after)
        wall = time.perf_counter() - started
    finally:
        hull.SUBDIVISION = shipped
    plan = result.solution
    speed = plan.audit.worst_by_constraint()["motor_speed"].ratio
    return plan.duration, plan.stats.refinements, speed, wall


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--segments", type=int, nargs="+", default=[4, 6, 8, 12])
    args = parser.parse_args(argv)
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start")
    print("SCARA task 2, motor speed limits at "
          f"{100 * SPEED_SHARE:g} %, mu = 1, uniform quintic B-spline (C2)")
    print(f"{'spans':>5} {'way':>7} {'T_f [s]':>9} {'repairs':>7} {'speed ratio':>11} "
          f"{'wall [s]':>8}")
    for segments in args.segments:
        for way in ("grid", "first/1", "first", "default"):
            duration, repairs, speed, wall = run(segments, way)
            print(f"{segments:>5} {way:>7} {duration:9.4f} {repairs:>7} {speed:11.5f} "
                  f"{wall:8.2f}")
    print(f"load average at end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
