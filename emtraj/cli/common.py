"""What the ``emtraj`` commands share: the parser class and a subcommand's common flags, the
robot of a command's arguments, joint values typed on the command line, and the audit's report
(the human lines and the ``--summary-json`` fields of a plan and an audit).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping, Sequence

from ..audit.dense import Audit
from ..errors import TaskError
from ..io.keys import COST, DURATION, ENERGY, FEASIBLE, JOINT, RATIO, TIME
from ..model.locking import parse_locks
from ..model.robot import Robot, load_robot
from ..support.parsing import DECIMAL, parse_float
from ..support.progress import StderrReporter

#: The help of a robot argument (every command but ``reproduce`` takes one).
ROBOT_HELP = "robot folder, URDF path or example-robot-data:NAME"

#: The help of ``--motors``.
MOTORS_HELP = "motor table (TOML) to use instead of the folder's"

#: The help of ``--summary-json``.
SUMMARY_JSON_HELP = "print one JSON object on stdout instead of the human summary"


class Parser(argparse.ArgumentParser):
    """argparse, but bad usage is one line on stderr and exit status 2."""

    def error(self, message: str):  # noqa: D401 - argparse's signature
        """Print ``message`` as one line on stderr and exit with status 2."""
        self.exit(2, f"{self.prog}: error: {message}\n")


def add_command(commands, name: str, help_text: str, example: str) -> argparse.ArgumentParser:
    """A subcommand with its example as the epilog, ``--debug`` and ``--quiet``."""
    sub = commands.add_parser(
        name, help=help_text, description=help_text, epilog=example,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return sub


def add_lock(sub: argparse.ArgumentParser) -> None:
    """The ``--lock JOINT=VALUE[,...]`` flag."""
    sub.add_argument(
        "--lock", metavar="JOINT=VALUE[,...]",
        help="hold joints still at these values (rad or m, or with a 'deg' suffix); a locked "
        "joint needs no motor (a mimic joint is locked with its leader)",
    )


def add_plot_options(sub: argparse.ArgumentParser) -> None:
    """``--plot`` and ``--binding-plot``."""
    sub.add_argument("--plot", help="write the trajectory plot here (.png or .svg)")
    sub.add_argument("--binding-plot", help="write the plot of ratios to every limit here")


def progress_of(args: argparse.Namespace) -> StderrReporter | None:
    """Progress on stderr (a live line on a terminal, one line per stage otherwise), unless
    --quiet.
    """
    return None if args.quiet else StderrReporter()


def robot_of(args: argparse.Namespace, progress: StderrReporter | None = None) -> Robot:
    """The robot of the command's arguments: source, --motors and --lock."""
    if args.motors is not None and not args.motors.strip():
        raise TaskError("--motors '': an empty file name; expected the path of a motor table "
                        "(TOML)")
    lock = parse_locks(args.lock) if args.lock else None
    return load_robot(args.robot, motors=args.motors, lock=lock, lock_source="--lock",
                      progress=progress)


def check_plot_names(named: Sequence[tuple[str, str]]) -> None:
    """Every ``(flag, path)`` of a plot names a .png or .svg file."""
    for flag, path in named:
        if not path.lower().endswith((".png", ".svg")):
            raise TaskError(f"{flag} {path}: expected a .png or .svg file name")


def parse_joint_values(text: str, what: str, dof: int, names: Sequence[str]) -> list[float]:
    """'0,-45deg' -> [0.0, -0.785…]: radians or metres, or degrees with a 'deg' suffix."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != dof:
        raise TaskError(
            f"--{what} has {len(parts)} values but the robot has {dof} joints "
            f"({', '.join(names)}); give them comma separated, e.g. --{what} "
            + ",".join(["0"] * dof)
        )
    values = []
    for name, part in zip(names, parts, strict=True):
        degrees = part.lower().endswith("deg")
        number = part[:-3] if degrees else part
        if not DECIMAL.fullmatch(number.strip()):
            raise TaskError(
                f"--{what}: '{part}' for joint '{name}' is not a number (radians or metres, or "
                "degrees with a 'deg' suffix, in plain decimals such as -0.5 or 30deg)"
            )
        value = parse_float(number, f"--{what}: '{part}' for joint '{name}'", TaskError,
                            low=-1e6, high=1e6)
        values.append(math.radians(value) if degrees else value)
    return values


def finite_or_none(value: float) -> float | None:
    """JSON has no infinity: None for an infinite value."""
    return value if math.isfinite(value) else None


def audit_summary(audit: Audit, duration: float) -> dict:
    """The summary JSON fields a plan and an audit share (keys of :mod:`emtraj.io.keys`)."""
    return {
        DURATION: duration,
        COST: audit.cost,
        ENERGY: audit.energy,
        FEASIBLE: audit.feasible,
        "worst_ratio": {name: {RATIO: c.ratio, JOINT: c.joint, TIME: c.time}
                        for name, c in audit.worst_by_constraint().items()},
    }


def print_audit(audit: Audit, files: Mapping[str, str], robot: Robot) -> None:
    """The dense audit's verdict, the worst ratio to every limit and the friction flips (excluded
    from eqs. 14d/14e, :mod:`emtraj.model.friction`), for a plan or an audit; then the files
    written.
    """
    print(f"  audit on {audit.n_points} points: "
          + ("feasible" if audit.feasible else "INFEASIBLE"))
    print("  worst ratio to each limit:")
    for name, c in audit.worst_by_constraint().items():
        when = "over the move" if c.over_the_move else f"at t = {c.time:.3f} s"
        flag = "  EXCEEDED" if c.violated else ""
        print(f"    {name:<13} (eq. {c.equation}) {c.ratio:7.4f}  joint {c.joint}, {when}{flag}")
    model = robot.friction
    detail = (f"rest band δ = {model.rest_band:g} rad/s" if model.exact
              else f"tanh(q̇/ε), ε = {model.smoothing:g} rad/s")
    print(f"  friction: {model.kind} model ({detail}), audited under the exact model")
    print(f"  friction flips (excluded from 14d/14e): {len(audit.flips) or 'none'}")
    for f in audit.flips:
        print(f"    joint {f.joint}, at t = {f.time:.3f} s: ΔI = {f.delta_current:.3f} A, "
              f"t_flip = {1e3 * f.flip_time:.3f} ms")
    for path in files.values():
        print(f"  wrote {path}")
