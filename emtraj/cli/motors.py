"""``emtraj motors init SOURCE --out FOLDER``: draft a motor table (motors.toml) for a URDF from
its limits and a drive family (:mod:`emtraj.drives.drafting`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..drives.drafting import DraftError, draft_motor_table, parse_joint_values, urdf_reference
from ..model.robot import load_robot
from ..support.files import atomic_write_text
from ..support.parsing import decimal_option
from .common import Parser, add_command

EXAMPLE = (
    "example:\n  emtraj motors init example-robot-data:xarm7 --out xarm7\n"
    "  emtraj check xarm7\n"
    "  emtraj plan xarm7 --start 0,0,0,1,0,1,0 --goal 1,0.5,0,1.5,0,1,0 --plot xarm7.png\n"
    "--effort/--velocity take JOINT=VALUE pairs, comma separated ('*=VALUE': every joint),\n"
    "in N·m or N and rad/s or m/s"
)


def register(commands) -> None:
    """Add the ``motors`` subcommand (and its ``init``) to the ``emtraj`` parser's subcommands."""
    motors = add_command(commands, "motors", "draft a motor table (motors.toml) for a URDF",
                         EXAMPLE)
    motors_commands = motors.add_subparsers(dest="motors_command", required=True,
                                            parser_class=Parser)
    init = motors_commands.add_parser(
        "init", help="draft FOLDER/motors.toml from the URDF's limits and a drive family",
        description="draft FOLDER/motors.toml from the URDF's effort and velocity limits, the "
                    "worst gravity torque over the joint ranges and a drive family; every value "
                    "is a first figure to replace with datasheet values",
        epilog=EXAMPLE, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    init.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    init.add_argument("source", help="URDF path, robot folder or example-robot-data:NAME")
    init.add_argument("--out", required=True, help="folder to write motors.toml into")
    init.add_argument("--family", default="harmonic",
                      help="drive family: harmonic (default), direct or servo")
    init.add_argument("--gear-ratio", type=decimal_option,
                      help="gear ratio N of the revolute joints (default: the family's)")
    init.add_argument("--voltage", type=decimal_option,
                      help="supply voltage [V] (default: the family's)")
    init.add_argument("--effort", help="effort limits JOINT=N·m,... (overrides the URDF)")
    init.add_argument("--velocity", help="velocity limits JOINT=rad/s,... (overrides the URDF)")
    init.add_argument("--force", action="store_true", help="replace an existing motors.toml")


def run(args: argparse.Namespace) -> int:
    """Run ``emtraj motors init``: write FOLDER/motors.toml atomically, or refuse to replace one
    without --force.
    """
    folder = Path(args.out)
    target = folder / "motors.toml"
    if folder.exists() and not folder.is_dir():
        raise DraftError(f"--out {folder}: is a file, expected a folder")
    if target.exists() and not args.force:
        raise DraftError(f"{target} exists; pass --force to replace it")
    robot = load_robot(args.source)
    effort = parse_joint_values(args.effort, "--effort", robot.joint_names)
    velocity = parse_joint_values(args.velocity, "--velocity", robot.joint_names)
    draft = draft_motor_table(
        robot, urdf_reference(robot, folder), family=args.family, gear_ratio=args.gear_ratio,
        voltage=args.voltage, effort=effort, velocity=velocity,
    )
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DraftError(f"--out {folder}: cannot create the folder ({exc.strerror})") from None
    atomic_write_text(target, draft.text)
    print(f"wrote {target}: DRAFT {draft.family.name} drives for {robot.dof} joints of "
          f"{robot.name}; replace the values with datasheet values")
    for note in draft.notes:
        print(f"  note: {note}")
    print(f"next: emtraj check {folder}")
    return 0
