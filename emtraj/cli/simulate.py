"""``emtraj simulate ROBOT PLAN.json|TRAJ.csv``: play a plan or a sampled trajectory on the
simulated robot and report the tracking (conventions of ``emtraj plan``: one error line, exit
status 2 on bad input, outputs written atomically and only after a successful run).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from ..io import load_solution
from ..model.robot import load_robot
from ..planning.solution import Solution
from ..simulation.desired import DesiredTrajectory, read_trajectory_csv
from ..simulation.errors import SimulationInputError
from ..simulation.files import write_simulation_csv
from ..simulation.simulate import (
    DEFAULT_BANDWIDTH_HZ,
    DEFAULT_CONTROLLER_RATE_HZ,
    DEFAULT_CURRENT_LOOP_BANDWIDTH_HZ,
    DEFAULT_DURATION_AFTER_S,
    simulate,
)
from ..support.parsing import decimal_option

EXAMPLE = (
    "examples:\n"
    "  emtraj plan robots/scara_irccyn --task 3 --json task3.json\n"
    "  emtraj simulate robots/scara_irccyn task3.json --plot task3_tracking.png\n"
    "  emtraj simulate robots/scara_irccyn task3.json --inertia-scale 1.1 --summary-json\n"
    "  emtraj simulate robots/ur5 toppra.csv --rate 1000 --csv signals.csv\n"
    "a trajectory CSV has a t column [s] and <joint>.q columns (optionally .qd and .qdd)"
)


def register(commands) -> None:
    """Add the ``simulate`` subcommand to the ``emtraj`` parser's subcommands."""
    sub = commands.add_parser(
        "simulate", help="play a plan or trajectory on the simulated robot (sec. V)",
        description="Play a plan (JSON from emtraj plan --json) or a sampled trajectory (CSV) "
        "on the simulated robot: Pinocchio dynamics with friction, DC motors, amplifiers with "
        "their limits and the paper's computed-torque controller; report the tracking.",
        epilog=EXAMPLE, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub.add_argument("--quiet", action="store_true", help="no progress on stderr")
    sub.add_argument("robot", help="robot folder, URDF path or example-robot-data:NAME")
    sub.add_argument("trajectory", help="plan JSON (emtraj plan --json) or trajectory CSV")
    sub.add_argument("--motors", help="motor table (TOML) to use instead of the folder's")
    sub.add_argument("--rate", type=decimal_option, default=DEFAULT_CONTROLLER_RATE_HZ,
                     help=f"controller rate [Hz] (default {DEFAULT_CONTROLLER_RATE_HZ:g})")
    sub.add_argument("--bandwidth", type=decimal_option, default=DEFAULT_BANDWIDTH_HZ,
                     help="position-loop bandwidth [Hz]: poles at -2π·f, critical damping "
                     f"(default {DEFAULT_BANDWIDTH_HZ:g})")
    sub.add_argument("--current-bandwidth", type=decimal_option,
                     default=DEFAULT_CURRENT_LOOP_BANDWIDTH_HZ,
                     help="amplifier current-loop bandwidth [Hz] "
                     f"(default {DEFAULT_CURRENT_LOOP_BANDWIDTH_HZ:g})")
    sub.add_argument("--inertia-scale", type=decimal_option, default=1.0,
                     help="the controller's inertial parameters x this factor (default 1)")
    sub.add_argument("--payload", type=decimal_option, default=0.0,
                     help="payload [kg] at the tool frame, unknown to the controller")
    sub.add_argument("--payload-frame", help="frame carrying the payload (default: the last)")
    sub.add_argument("--after", type=decimal_option, default=DEFAULT_DURATION_AFTER_S,
                     help=f"time simulated after T_f [s] (default {DEFAULT_DURATION_AFTER_S:g})")
    sub.add_argument("--no-integral", action="store_true", help="PD instead of PID")
    sub.add_argument("--step", type=decimal_option,
                     help="RK4 step [s] (default: min(L/R)/20, at most 0.5/ω_i, a whole fraction "
                     "of the controller period)")
    sub.add_argument("--csv", help="write the simulated signals (1 kHz) to this CSV file")
    sub.add_argument("--plot", help="write the tracking plot (Figs. 9-12) here (.png or .svg)")
    sub.add_argument("--summary-json", action="store_true",
                     help="print the report as one JSON object instead of the table")


def _check_output(path: str | None, flag: str, suffixes: tuple[str, ...] | None = None) -> None:
    if path is None:
        return
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise SimulationInputError(f"{flag} {path}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise SimulationInputError(f"{flag} {path}: the folder {folder} is not writable")
    if os.path.isdir(path):
        raise SimulationInputError(f"{flag} {path}: is a folder, expected a file name")
    if suffixes and not path.lower().endswith(suffixes):
        raise SimulationInputError(f"{flag} {path}: expected a {' or '.join(suffixes)} file name")


def run(args) -> int:
    """Run ``emtraj simulate``; errors propagate as EmtrajError to the CLI's one-line handler."""
    _check_output(args.csv, "--csv")
    _check_output(args.plot, "--plot", (".png", ".svg"))
    path = Path(args.trajectory)
    if not path.is_file():
        raise SimulationInputError(f"{path}: no such file; expected a plan JSON or a CSV")
    robot = load_robot(args.robot, motors=args.motors)
    kind = path.suffix.lower()
    trajectory: Solution | DesiredTrajectory
    if kind == ".json":
        trajectory = load_solution(path, robot=robot)
    elif kind == ".csv":
        trajectory = read_trajectory_csv(path, robot)
    else:
        raise SimulationInputError(
            f"{path}: expected a plan .json (emtraj plan --json) or a trajectory .csv"
        )
    if not args.quiet and sys.stderr.isatty():
        print("  … simulating", file=sys.stderr, flush=True)
    result = simulate(
        trajectory, robot, controller_rate_hz=args.rate, bandwidth_hz=args.bandwidth,
        current_loop_bandwidth_hz=args.current_bandwidth, integral=not args.no_integral,
        inertia_scale=args.inertia_scale, payload=args.payload or None,
        payload_frame=args.payload_frame, duration_after_s=args.after, step_s=args.step,
    )
    written = []
    if args.csv:
        write_simulation_csv(result, args.csv)
        written.append(args.csv)
    if args.plot:
        result.plot(args.plot)
        written.append(args.plot)
    if args.summary_json:
        summary = result.report.to_dict()
        summary["robot"] = robot.source
        summary["files"] = written
        print(json.dumps(summary))
        return 0
    print(result.report.text())
    print(f"  wall time {result.wall_time_s:.2f} s for "
          f"{result.t[-1]:.3f} s simulated")
    for name in written:
        print(f"  wrote {name}")
    return 0
