"""``emtraj audit ROBOT TRAJECTORY.csv``: check a trajectory planned elsewhere against the robot's
motors (:func:`emtraj.io.external.audit_csv`). Exit status 0: within every limit; 1: a limit is
exceeded; 2: bad input.
"""

from __future__ import annotations

import argparse
import json

from ..io.external import audit_csv
from ..io.plots import figure_writer, plot_binding, plot_solution
from ..support.outputs import Output, check_targets, write_outputs
from .common import (
    MOTORS_HELP,
    ROBOT_HELP,
    SUMMARY_JSON_HELP,
    add_command,
    add_lock,
    add_plot_options,
    audit_summary,
    check_plot_names,
    print_audit,
    progress_of,
    robot_of,
)

EXAMPLE = (
    "examples:\n"
    "  emtraj audit robots/scara_irccyn move.csv\n"
    "  emtraj audit example-robot-data:panda log.csv --motors panda.toml \\\n"
    "      --lock panda_finger_joint1=0.02 --plot log.png --summary-json\n"
    "the CSV has a 't' column [s] and '<joint>.q' columns [rad or m], optionally '.qd' and\n"
    "'.qdd'; missing derivatives come from an interpolating spline. Exit 0: within every\n"
    "limit; 1: a limit is exceeded; 2: bad input"
)


def register(commands) -> None:
    """Add the ``audit`` subcommand to the ``emtraj`` parser's subcommands."""
    sub = add_command(commands, "audit", "check a trajectory planned elsewhere against the "
                      "robot's motors", EXAMPLE)
    sub.add_argument("robot", help=ROBOT_HELP)
    sub.add_argument("trajectory", help="CSV file: t,<joint>.q[,<joint>.qd,<joint>.qdd]...")
    sub.add_argument("--motors", help=MOTORS_HELP)
    add_lock(sub)
    add_plot_options(sub)
    sub.add_argument("--summary-json", action="store_true", help=SUMMARY_JSON_HELP)


def run(args: argparse.Namespace) -> int:
    """Run ``emtraj audit``: the plots (all or none), then the summary; 0 feasible, else 1."""
    files = {k: getattr(args, k) for k in ("plot", "binding_plot") if getattr(args, k)}
    named = [("--" + option.replace("_", "-"), path) for option, path in files.items()]
    targets = check_targets(named)  # before any work: distinct, writable, not a folder
    check_plot_names(named)
    progress = progress_of(args)
    robot = robot_of(args, progress)
    if progress is not None:
        progress.close()
    result = audit_csv(robot, args.trajectory)
    trajectory, audit = result.trajectory, result.audit
    plotters = {"--plot": plot_solution, "--binding-plot": plot_binding}
    write_outputs([Output(t, figure_writer(plotters[t.flag](result), t.path))  # type: ignore[arg-type]
                   for t in targets])
    code = 0 if audit.feasible else 1
    if args.summary_json:
        print(json.dumps({
            "robot": robot.source,
            "trajectory": trajectory.source,
            "locked": {j.joint: j.value for j in robot.locked},
            "samples": len(trajectory.times),
            "from_file": list(trajectory.given),
            "from_spline": list(trajectory.derived),
            "interpolation": trajectory.method,
            **audit_summary(audit, trajectory.duration),
            "files": files,
        }))
        return code
    print(f"{robot.name}: {trajectory.source}, {len(trajectory.times)} samples over "
          f"{trajectory.duration:.4f} s")
    print(f"  {trajectory.describe()}")
    if trajectory.shift:
        print(f"  times shifted by {-trajectory.shift:g} s to start at 0")
    print_audit(audit, files, robot)
    return code
