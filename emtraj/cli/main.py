"""The ``emtraj`` command line: ``check``, ``plan``, ``audit``, ``reproduce``, ``simulate``,
``design`` and ``motors init``.

Exit status: 0 on success; 2 for bad usage or bad input (the message names the file, joint and
field); 1 when no feasible trajectory was found. No traceback unless ``--debug``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import re
import signal
import sys
import time
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..audit.binding import describe_binding
from ..audit.dense import Audit
from ..drives.drafting import DraftError, draft_motor_table, urdf_reference
from ..drives.drafting import parse_joint_values as parse_drive_values
from ..drives.sizing import sizing_report
from ..errors import EmtrajError, TaskError
from ..io.csv_samples import csv_writer
from ..io.external import audit_csv
from ..io.json_solution import json_writer
from ..io.plots import figure_writer, plot_binding, plot_solution
from ..io.solution_checks import MAX_TRANSFER_TIME
from ..model.locking import parse_locks
from ..model.robot import Robot, load_robot
from ..planning.adaptive import (
    DEFAULT_MAX_SEGMENTS,
    DEFAULT_TIME_BUDGET,
    DEFAULT_TOLERANCE,
    SECOND_STAGE_SHARE,
    AdaptiveOptions,
)
from ..planning.gap import MAX_WALL_TIME as GAP_BUDGET
from ..planning.gap import OptimalityGap
from ..planning.paper import RESULTS, TASKS, markdown_table, reproduce
from ..planning.planner import Planner, default_spline
from ..support.files import atomic_write_text
from ..support.interrupt import Interrupted, stop_on_signals
from ..support.memory import check_samples
from ..support.outputs import Output, check_targets, text_writer, write_outputs
from ..support.parsing import DECIMAL, decimal_option, parse_float, parse_int
from ..support.progress import StderrReporter
from .design import EXAMPLE as DESIGN_EXAMPLE
from .design import add_arguments as add_design_arguments
from .design import run as run_design
from .simulate import register as register_simulate
from .simulate import run as run_simulate

EXAMPLES = {
    "check": "example:\n  emtraj check robots/scara_irccyn\n  emtraj check example-robot-data:ur5",
    "motors": (
        "example:\n  emtraj motors init example-robot-data:xarm7 --out xarm7\n"
        "  emtraj check xarm7\n"
        "  emtraj plan xarm7 --start 0,0,0,1,0,1,0 --goal 1,0.5,0,1.5,0,1,0 --plot xarm7.png\n"
        "--effort/--velocity take JOINT=VALUE pairs, comma separated ('*=VALUE': every joint),\n"
        "in N·m or N and rad/s or m/s"
    ),
    "plan": (
        "examples:\n"
        "  emtraj plan robots/scara_irccyn --task 1 --mu 0.6 --plot scara_task1.png\n"
        "  emtraj plan robots/scara_irccyn --start 0,-45deg --goal 120deg,45deg --mu 1 \\\n"
        "      --spline cubic --segments 6 --csv move.csv --json move.json --rate 1000\n"
        "  emtraj plan example-robot-data:panda --motors panda.toml \\\n"
        "      --lock panda_finger_joint1=0.02 --start ... --goal ...\n"
        "joint values are comma separated, in radians (or metres) or with a 'deg' suffix"
    ),
    "audit": (
        "examples:\n"
        "  emtraj audit robots/scara_irccyn move.csv\n"
        "  emtraj audit example-robot-data:panda log.csv --motors panda.toml \\\n"
        "      --lock panda_finger_joint1=0.02 --plot log.png --summary-json\n"
        "the CSV has a 't' column [s] and '<joint>.q' columns [rad or m], optionally '.qd' and\n"
        "'.qdd'; missing derivatives come from an interpolating spline. Exit 0: within every\n"
        "limit; 1: a limit is exceeded; 2: bad input"
    ),
    "reproduce": (
        "example:\n  emtraj reproduce --markdown reproduction.md\n"
        "plans the 18 cases of the paper's Tables 3 and 4 on the shipped SCARA"
    ),
    "design": DESIGN_EXAMPLE,
}


#: The highest controller rate [Hz] the CSV export accepts (10 µs samples).
MAX_RATE_HZ = 1e5

#: The range of --max-duration [s]: the planner's lower bound on T_f, and the longest transfer
#: time a solution file may hold (:data:`emtraj.io.solution_checks.MAX_TRANSFER_TIME`).
MAX_DURATION_RANGE = (0.01, MAX_TRANSFER_TIME)

#: The most spline segments --segments accepts before the memory estimate
#: (:meth:`emtraj.Planner.check_memory`) says how many fit.
MAX_SEGMENTS = 100_000

#: The spans of the adaptive strategy's first level (the least --max-segments).
ADAPTIVE_INITIAL_SEGMENTS = AdaptiveOptions().initial_segments

#: Options whose value may start with '-' (a negative joint value or number).
VALUE_OPTIONS = ("--start", "--goal", "--mu", "--rate", "--max-duration", "--segments",
                 "--tolerance", "--max-segments", "--time-budget")
NEGATIVE_VALUE = re.compile(r"-[0-9.]")


class _Parser(argparse.ArgumentParser):
    """argparse, but bad usage is one line on stderr and exit status 2."""

    def error(self, message: str):  # noqa: D401 - argparse's signature
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="emtraj",
        description="Optimal point-to-point robot trajectories under electro-mechanical limits.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def command(name: str, help_text: str) -> argparse.ArgumentParser:
        sub = commands.add_parser(
            name, help=help_text, description=help_text, epilog=EXAMPLES[name],
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        sub.add_argument("--debug", action="store_true", help="show tracebacks on errors")
        sub.add_argument("--quiet", action="store_true", help="no progress on stderr")
        return sub

    check = command("check", "load a robot, validate its URDF and motor table, print its limits")
    check.add_argument("robot", help="robot folder, URDF path or example-robot-data:NAME")
    check.add_argument("--motors", help="motor table (TOML) to use instead of the folder's")
    check.add_argument("--strict", action="store_true",
                       help="treat the sizing warnings as errors (exit status 2)")
    _add_lock(check)

    plan = command("plan", "plan an optimal point-to-point trajectory")
    plan.add_argument("robot", help="robot folder, URDF path or example-robot-data:NAME")
    plan.add_argument("--motors", help="motor table (TOML) to use instead of the folder's")
    _add_lock(plan)
    plan.add_argument("--task", type=int, choices=(1, 2, 3),
                      help="the start and goal of Table 2's task (the paper's 2-joint SCARA)")
    plan.add_argument("--start", help="start configuration, e.g. 0,-45deg")
    plan.add_argument("--goal", help="goal configuration, e.g. 120deg,45deg")
    plan.add_argument("--mu", default="1",
                      help="weight of the transfer time in eq. (12), in [0, 1] (default 1)")
    plan.add_argument("--spline",
                      help="adaptive (default without --segments: a B-spline refined where the "
                           "limits switch, near the optimum), or the paper's quintic (default "
                           "with --segments) or cubic (Lin, Chang & Luh) on uniform knots")
    plan.add_argument("--segments",
                      help="number of segments of the paper's --spline family (--spline "
                           "quintic or cubic without it: the best of a search over 2..6 or "
                           "3..7); not with --spline adaptive")
    plan.add_argument("--tolerance",
                      help="--spline adaptive: stop refining when J improves by less than this "
                           f"fraction (default {DEFAULT_TOLERANCE:g})")
    plan.add_argument("--max-segments",
                      help=f"--spline adaptive: segment budget (default {DEFAULT_MAX_SEGMENTS})")
    plan.add_argument("--time-budget",
                      help="--spline adaptive: the plan's wall time in seconds; no refinement "
                           "level or repair starts, and no refined solve runs, past it (at "
                           f"mu = 1 past {100 * (1 - SECOND_STAGE_SHARE):g} %% of it: the second "
                           "stage has the rest) (default "
                           f"{DEFAULT_TIME_BUDGET:g})")
    plan.add_argument("--solver", default="ipopt", choices=("ipopt", "sqp"),
                      help="IPOPT (default) or CasADi's sqpmethod")
    plan.add_argument("--max-duration", default="60",
                      help="upper bound on the transfer time [s] (default 60)")
    plan.add_argument("--csv", help="write samples at --rate to this CSV file")
    plan.add_argument("--json", help="write the solution (knots, control points, audit) here")
    plan.add_argument("--plot", help="write the trajectory plot here (.png or .svg)")
    plan.add_argument("--binding-plot", help="write the plot of ratios to every limit here")
    plan.add_argument("--rate", default="200",
                      help="controller rate of the CSV samples [Hz] (default 200)")
    plan.add_argument("--gap", action="store_true",
                      help="also solve the fine-mesh reference of the task and print how far "
                           "T_f (J at mu < 1) is from the estimated optimum")
    plan.add_argument("--gap-budget", default=f"{GAP_BUDGET:g}",
                      help="seconds the --gap reference may take (default %(default)s)")
    plan.add_argument("--summary-json", action="store_true",
                      help="print one JSON object on stdout instead of the human summary")

    motors = command("motors", "draft a motor table (motors.toml) for a URDF")
    motors_commands = motors.add_subparsers(dest="motors_command", required=True,
                                            parser_class=_Parser)
    init = motors_commands.add_parser(
        "init", help="draft FOLDER/motors.toml from the URDF's limits and a drive family",
        description="draft FOLDER/motors.toml from the URDF's effort and velocity limits, the "
                    "worst gravity torque over the joint ranges and a drive family; every value "
                    "is a first figure to replace with datasheet values",
        epilog=EXAMPLES["motors"], formatter_class=argparse.RawDescriptionHelpFormatter,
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

    audit = command("audit", "check a trajectory planned elsewhere against the robot's motors")
    audit.add_argument("robot", help="robot folder, URDF path or example-robot-data:NAME")
    audit.add_argument("trajectory", help="CSV file: t,<joint>.q[,<joint>.qd,<joint>.qdd]...")
    audit.add_argument("--motors", help="motor table (TOML) to use instead of the folder's")
    _add_lock(audit)
    audit.add_argument("--plot", help="write the trajectory plot here (.png or .svg)")
    audit.add_argument("--binding-plot", help="write the plot of ratios to every limit here")
    audit.add_argument("--summary-json", action="store_true",
                       help="print one JSON object on stdout instead of the human summary")

    reproduce = command("reproduce", "reproduce the paper's Tables 3 and 4")
    reproduce.add_argument("--markdown", help="also write the table as Markdown to this file")
    reproduce.add_argument("--no-reference", action="store_true",
                           help="skip the fine-mesh reference solutions (faster)")
    reproduce.add_argument("--spline", choices=("cubic", "quintic"), help="only this spline")
    reproduce.add_argument("--task", type=int, choices=(1, 2, 3), help="only this task")
    register_simulate(commands)

    design = command("design", "motor-sizing study: plan every task for every candidate drive")
    add_design_arguments(design)
    return parser


def _format_warning(message, category, filename, lineno, line=None) -> str:  # noqa: ARG001
    """A warning as one line, ``emtraj: warning: ...`` (clearing a live progress line)."""
    clear = "\r\x1b[K" if sys.stderr.isatty() else ""
    return f"{clear}emtraj: warning: {message}\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``emtraj`` console script."""
    args = _parser().parse_args(_joined_values(sys.argv[1:] if argv is None else list(argv)))
    previous, warnings.formatwarning = warnings.formatwarning, _format_warning
    try:
        commands = {"check": _check, "plan": _plan, "audit": _audit, "reproduce": _reproduce,
                    "simulate": run_simulate, "design": _design, "motors": _motors}
        with stop_on_signals():
            status = commands[args.command](args)
            sys.stdout.flush()  # here, where a closed pipe is caught, not at exit
            return status
    except EmtrajError as exc:
        if args.debug:
            raise
        if sys.stderr.isatty():  # clear a live progress line
            sys.stderr.write("\r\x1b[K")
        print(f"emtraj: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except Interrupted as exc:
        print(f"emtraj: interrupted by {signal.Signals(exc.signum).name}; no output file was "
              "written", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("emtraj: interrupted; no output file was written", file=sys.stderr)
        return 128 + signal.SIGINT
    except BrokenPipeError:
        # stdout closed early (`emtraj check ROBOT | head -n 2`): stop quietly, as `cat` does
        with contextlib.suppress(OSError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    finally:
        warnings.formatwarning = previous


def _joined_values(argv: list[str]) -> list[str]:
    """``--start -0.5,0`` as ``--start=-0.5,0``: argparse takes a value that starts with '-' and
    is not a plain negative number for an option, and says "expected one argument".
    """
    joined: list[str] = []
    i = 0
    while i < len(argv):
        if (argv[i] in VALUE_OPTIONS and i + 1 < len(argv)
                and NEGATIVE_VALUE.match(argv[i + 1])):
            joined.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            joined.append(argv[i])
            i += 1
    return joined


def _progress(args: argparse.Namespace) -> StderrReporter | None:
    """Progress on stderr (a live line on a terminal, one line per stage otherwise), unless
    --quiet.
    """
    return None if args.quiet else StderrReporter()


def _add_lock(sub: argparse.ArgumentParser) -> None:
    sub.add_argument(
        "--lock", metavar="JOINT=VALUE[,...]",
        help="hold joints still at these values (rad or m, or with a 'deg' suffix); a locked "
        "joint needs no motor (a mimic joint is locked with its leader)",
    )


def _load(args: argparse.Namespace, progress: StderrReporter | None = None) -> Robot:
    """The robot of the command's arguments: source, --motors and --lock."""
    if args.motors is not None and not args.motors.strip():
        raise TaskError("--motors '': an empty file name; expected the path of a motor table "
                        "(TOML)")
    lock = parse_locks(args.lock) if args.lock else None
    return load_robot(args.robot, motors=args.motors, lock=lock, lock_source="--lock",
                      progress=progress)


# -- check ----------------------------------------------------------------------------------------


def _check(args) -> int:
    robot = _load(args)
    print(f"{robot.name}: {robot.dof} joints, URDF {robot.urdf_path}")
    for lock in robot.locked:
        print(f"locked: {lock.joint} = {lock.value:g}"
              + (f" (with its leader {lock.mimics})" if lock.mimics else ""))
    for mimic in robot.mimics:
        print(f"mimic: {mimic.follower} = {mimic.multiplier:g} · {mimic.leader} "
              f"+ {mimic.offset:g}, planned with its leader")
    print(f"motor table: {robot.motors.source if robot.motors else 'none'}")
    print(f"friction model: {robot.friction.describe()}")
    header = (f"{'joint':<22}{'kind':<11}{'lower':>9}{'upper':>9}{'v_max':>9}{'effort':>9}"
              f"{'F_c':>7}{'F_v':>7}")
    print("\nlimits (rad, rad/s, N·m from the URDF; friction at the joint)")
    print(header)
    for j, name in enumerate(robot.joint_names):
        print(f"{name:<22}{robot.joint_kinds[j]:<11}{robot.lower[j]:>9.4g}{robot.upper[j]:>9.4g}"
              f"{_limit(robot.velocity_limit[j]):>9}{_limit(robot.effort_limit[j]):>9}"
              f"{robot.coulomb_friction[j]:>7.3g}{robot.viscous_friction[j]:>7.3g}")
    report = sizing_report(robot)
    if robot.motors is None:
        _print_sizing_warnings(report)
        print("\nno motor table: the robot can be inspected but not planned for; "
              "`emtraj motors init` drafts one")
        return _sizing_status(report, args.strict)
    print("\nmotors (N, J_m kg·m², R Ω, L H, K N·m/A, currents A, speed rad/s at the motor)")
    print(f"{'joint':<22}{'N':>7}{'J_m':>10}{'R':>8}{'L':>9}{'K':>8}{'I_p':>8}{'I_c':>8}"
          f"{'speed':>8}")
    for m in robot.motors.motors:
        print(f"{m.joint:<22}{m.gear_ratio:>7.4g}{m.rotor_inertia:>10.3g}{m.resistance:>8.4g}"
              f"{m.inductance:>9.3g}{m.torque_constant:>8.4g}{m.peak_current:>8.4g}"
              f"{m.continuous_current:>8.4g}{m.max_motor_speed:>8.4g}")
    print("\namplifiers (A, V, A/s) and what the joint gets (N·m, rad/s)")
    print(f"{'joint':<22}{'I_A':>8}{'U_A':>8}{'U_nom':>8}{'dI_A':>9}{'I_bar':>8}{'U_bar':>8}"
          f"{'cont. τ':>9}{'short τ':>9}{'speed':>8}")
    for m in robot.motors.motors:
        a = m.amplifier
        print(f"{m.joint:<22}{a.max_current:>8.4g}{a.max_voltage:>8.4g}{a.nominal_voltage:>8.4g}"
              f"{a.max_current_rate:>9.3g}{m.current_limit:>8.4g}{m.voltage_limit:>8.4g}"
              f"{m.continuous_joint_torque:>9.4g}{m.peak_joint_torque:>9.4g}"
              f"{m.joint_speed_limit:>8.4g}")
    _print_sizing(report)
    return _sizing_status(report, args.strict)


def _print_sizing(report) -> None:
    """The sizing figures beside the URDF's (emtraj.drives.sizing), then the warnings."""
    print(f"\nsizing (N·m, rad/s, kg·m²; N, m/s, kg for prismatic joints); link inertia and "
          f"gravity over {report.survey.samples} configurations")
    print(f"{'joint':<22}{'J_m·N²':>9}{'max M_jj':>10}{'short τ':>9}{'cont. τ':>9}{'effort':>9}"
          f"{'speed':>8}{'v_max':>8}{'max|G|':>10}{'hold':>8}")
    for j in report.joints:
        hold = "-" if j.hold_margin == math.inf else f"{j.hold_margin:.3g}x"
        print(f"{j.joint:<22}{j.reflected_inertia:>9.3g}{j.link_inertia:>10.3g}"
              f"{j.peak_torque:>9.4g}{j.continuous_torque:>9.4g}{j.urdf_effort:>9.4g}"
              f"{j.speed_limit:>8.4g}{j.urdf_velocity:>8.4g}{j.worst_gravity:>10.3g}{hold:>8}")
    _print_sizing_warnings(report)


def _adaptive_options(args: argparse.Namespace) -> dict[str, Any]:
    """--tolerance, --max-segments, --time-budget as keyword arguments of Planner.plan (only
    with --spline adaptive; none of them otherwise).
    """
    flags = {"--tolerance": args.tolerance, "--max-segments": args.max_segments,
             "--time-budget": args.time_budget}
    spline = default_spline(args.spline, args.segments)
    if spline != "adaptive":
        given = [flag for flag, value in flags.items() if value is not None]
        if given:
            raise TaskError(f"{', '.join(given)}: only with --spline adaptive, the default "
                            f"without --segments (the paper's {spline} family has a fixed "
                            "number of segments)")
        return {}
    if args.segments is not None:
        raise TaskError("--segments: not with --spline adaptive, which chooses its own; give "
                        "--max-segments for a budget")
    options: dict[str, Any] = {}
    if args.tolerance is not None:
        tolerance = parse_float(args.tolerance, "--tolerance", TaskError)
        if not 0.0 < tolerance < 1.0:
            raise TaskError(f"--tolerance {args.tolerance}: expected a relative improvement "
                            "in (0, 1), e.g. 0.002 for 0.2 %; 0 or less can never be reached")
        options["tolerance"] = tolerance
    if args.max_segments is not None:
        options["max_segments"] = parse_int(args.max_segments, "--max-segments", TaskError,
                                            low=ADAPTIVE_INITIAL_SEGMENTS, high=MAX_SEGMENTS)
    if args.time_budget is not None:
        budget = parse_float(args.time_budget, "--time-budget", TaskError)
        if not 0.0 < budget <= 1e6:
            raise TaskError(f"--time-budget {args.time_budget}: expected a positive number of "
                            "seconds, at most 1e6")
        options["time_budget"] = budget
    return options


def _family_text(solution: Any) -> str:
    """E.g. "quintic spline, 4 segments" or "adaptive B-spline (degree 5, C2), 38 segments
    after 4 levels".
    """
    family = solution.spline
    levels = solution.metadata.get("levels")
    peer = solution.metadata.get("baseline")
    if isinstance(peer, dict) and peer.get("used") and isinstance(levels, list):
        best = min((level["duration"] for level in levels if level.get("feasible")),
                   default=math.nan)
        return (f"the constant-limit jerk-limited profile (a B-spline of degree {family.degree}, "
                f"C2, {solution.segments} segments): faster than the adaptive refinement's "
                f"best, {best:.4f} s after {len(levels)} levels")
    if solution.spline_kind != "bspline":
        first = " (the adaptive refinement's level 0: no finer level improved it)" if (
            isinstance(levels, list)) else ""
        return f"{solution.spline_kind} spline, {solution.segments} segments{first}"
    after = f" after {len(levels)} levels" if isinstance(levels, list) else ""
    factor = solution.metadata.get("stretched")
    if isinstance(factor, float):
        after += (f" (its repairs cut short: slowed down by {100 * (factor - 1):.2f} % to pass "
                  "the audit)")
    return (f"adaptive B-spline (degree {family.degree}, C{int(min(family.continuity, default=2))}"
            f"), {solution.segments} segments{after}")


def _stopped_by(solution: Any) -> str:
    reasons = {"time_budget": "--time-budget reached", "max_segments": "--max-segments reached",
               "levels": "the most levels", "no_split": "no span left to split",
               "infeasible_level": "a refined level failed the audit",
               "no_gain": "two finer levels in a row were worse"}
    return reasons.get(str(solution.metadata.get("stopped_by")), "budget reached")


def _print_sizing_warnings(report) -> None:
    if not report.warnings:
        print("\nsizing: no warnings")
        return
    print(f"\nsizing warnings ({len(report.warnings)}; figures off by more than the factors "
          "of emtraj/sizing.py):")
    by_message: dict[str, list[str]] = {}
    for w in report.warnings:
        by_message.setdefault(w.message, []).append(w.joint or "")
    for message, joints in by_message.items():
        named = ", ".join(j for j in joints if j)
        print(f"  warning: {named + ': ' if named else ''}{message}")


def _sizing_status(report, strict: bool) -> int:
    if strict and report.warnings:
        print(f"emtraj: error: --strict: {len(report.warnings)} sizing warnings", file=sys.stderr)
        return 2
    return 0


# -- motors init ----------------------------------------------------------------------------------


def _motors(args) -> int:
    folder = Path(args.out)
    target = folder / "motors.toml"
    if folder.exists() and not folder.is_dir():
        raise DraftError(f"--out {folder}: is a file, expected a folder")
    if target.exists() and not args.force:
        raise DraftError(f"{target} exists; pass --force to replace it")
    robot = load_robot(args.source)
    effort = parse_drive_values(args.effort, "--effort", robot.joint_names)
    velocity = parse_drive_values(args.velocity, "--velocity", robot.joint_names)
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


def _limit(value: float) -> str:
    """A URDF velocity or effort limit for the table: 'none' where the URDF gives none (or 0)."""
    return f"{value:.4g}" if math.isfinite(value) else "none"


# -- plan -----------------------------------------------------------------------------------------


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


def _plan(args) -> int:
    named = [("--" + option.replace("_", "-"), getattr(args, option))
             for option in ("csv", "json", "plot", "binding_plot")
             if getattr(args, option) is not None]
    targets = check_targets(named)  # before any work: distinct, writable, not a folder
    for flag, path in named:
        if flag.endswith("plot") and not path.lower().endswith((".png", ".svg")):
            raise TaskError(f"{flag} {path}: expected a .png or .svg file name")
    mu = parse_float(args.mu, "--mu", TaskError)
    if not 0.0 <= mu <= 1.0:
        raise TaskError(f"--mu {args.mu}: μ must be in [0, 1] (eq. 12)")
    rate = parse_float(args.rate, "--rate", TaskError)
    if not 0 < rate <= MAX_RATE_HZ:
        raise TaskError(f"--rate {args.rate}: expected a rate in (0, {MAX_RATE_HZ:g}] Hz")
    max_duration = parse_float(args.max_duration, "--max-duration", TaskError)
    low, high = MAX_DURATION_RANGE
    if not low < max_duration <= high:
        raise TaskError(f"--max-duration {args.max_duration}: expected a finite bound in "
                        f"({low:g}, {high:g}] s")
    gap_budget = parse_float(args.gap_budget, "--gap-budget", TaskError)
    if not 0 < gap_budget <= 1e6:
        raise TaskError(f"--gap-budget {args.gap_budget}: expected seconds in (0, 1e6]")
    segments = (None if args.segments is None
                else parse_int(args.segments, "--segments", TaskError, low=1, high=MAX_SEGMENTS))
    adaptive = _adaptive_options(args)
    progress = _progress(args)
    robot = _load(args, progress)
    if args.task is not None:
        if args.start is not None or args.goal is not None:
            raise TaskError("give either --task or --start and --goal, not both")
        if robot.dof != 2:
            raise TaskError(f"--task is one of the paper's 2-joint SCARA tasks; {robot.name} "
                            f"has {robot.dof} joints: give --start and --goal")
        start, goal = list(TASKS[args.task][0]), list(TASKS[args.task][1])
    elif args.start is None or args.goal is None:
        raise TaskError("give --start and --goal (or --task N for the paper's SCARA)")
    else:
        start = parse_joint_values(args.start, "start", robot.dof, robot.joint_names)
        goal = parse_joint_values(args.goal, "goal", robot.dof, robot.joint_names)

    planner = Planner(robot, duration_bounds=(MAX_DURATION_RANGE[0], max_duration))
    started = time.perf_counter()
    try:
        solution = planner.plan(
            start, goal, mu=mu, spline=default_spline(args.spline, segments),
            segments=segments,
            solver=args.solver, progress=progress, **adaptive,
        )
    finally:
        if progress is not None:
            progress.close()
    wall = time.perf_counter() - started
    if solution.metadata.get("tolerance_reached") is False:
        tolerance = solution.metadata.get("tolerance", DEFAULT_TOLERANCE)
        print(f"emtraj plan: warning: the refinement stopped ({_stopped_by(solution)}) before J "
              f"improved by less than --tolerance {tolerance:g}; this is the best audited plan "
              "found", file=sys.stderr)

    # Every output made in memory first, then written all or none (emtraj.support.outputs).
    writers = {
        "--csv": lambda path: text_writer(csv_writer(solution, rate)),
        "--json": lambda path: text_writer(json_writer(solution, path)),
        "--plot": lambda path: figure_writer(plot_solution(solution), path),
        "--binding-plot": lambda path: figure_writer(plot_binding(solution), path),
    }
    if args.csv is not None:
        check_samples(solution.duration, rate, robot.dof, f"--rate {rate:g}")
    write_outputs([Output(t, writers[t.flag](t.path)) for t in targets])
    gap, gap_error = _gap(solution, gap_budget, args) if args.gap else (None, None)

    files = {k: getattr(args, k) for k in ("csv", "json", "plot", "binding_plot")
             if getattr(args, k)}
    if args.summary_json:
        print(json.dumps({
            "robot": robot.source,
            "locked": {j.joint: j.value for j in robot.locked},
            "spline": solution.spline_kind,
            "segments": solution.segments,
            "tolerance_reached": solution.metadata.get("tolerance_reached"),
            "baseline": solution.metadata.get("baseline"),
            "stretched": solution.metadata.get("stretched", 1.0),
            "mu": solution.mu,
            **_summary(solution.audit, solution.duration),
            "solve_s": solution.stats.solve_time,
            "build_s": solution.stats.build_time,
            "wall_s": wall,
            "friction_model": robot.friction.kind,
            "friction_flips": [
                {"joint": f.joint, "time_s": f.time, "delta_current_A": f.delta_current,
                 "flip_time_s": _finite_or_none(f.flip_time)}
                for f in solution.audit.flips
            ],
            "binding": [
                {"constraint": b.constraint, "joint": b.joint, "t_start_s": b.t_start,
                 "t_end_s": b.t_end, "multiplier": b.multiplier, "total": b.total}
                for b in solution.binding
            ],
            "gap": (gap.to_dict() if gap is not None
                    else {"error": gap_error} if gap_error is not None else None),
            "files": files,
        }))
        return 0
    print(f"{robot.name}: {_family_text(solution)}, μ = {solution.mu:g}")
    print(f"  transfer time T_f = {solution.duration:.4f} s, cost J = {solution.cost:.4f} s "
          f"(energy term {solution.energy:.4f} s)")
    print(f"  solve {solution.stats.solve_time:.2f} s, build {solution.stats.build_time:.2f} s, "
          f"{solution.stats.starts} start{'' if solution.stats.starts == 1 else 's'}, "
          f"{solution.stats.grid_points}-point grid")
    print(f"  set by: {describe_binding(solution.binding)}")
    if gap is not None:
        print(f"  optimality gap: {gap.describe()}")
    print_audit(solution.audit, files, robot)
    return 0


def _gap(solution, budget: float, args) -> tuple[OptimalityGap | None, str | None]:
    """The optimality gap of the plan, or (None, why not) with a warning on stderr: a failed
    reference leaves the plan (already written) as it is, and the exit status 0.
    """
    progress = _progress(args)
    if progress:
        progress(f"fine-mesh reference for the optimality gap (budget {budget:g} s)")
    try:
        return solution.optimality_gap(max_wall_time=budget), None
    except EmtrajError as exc:
        print(f"emtraj: warning: {exc}", file=sys.stderr)
        return None, str(exc)


def _finite_or_none(value: float) -> float | None:
    """JSON has no infinity: None for an infinite value."""
    return value if math.isfinite(value) else None


def _summary(audit: Audit, duration: float) -> dict:
    """The summary JSON fields a plan and an audit share."""
    return {
        "duration_s": duration,
        "cost": audit.cost,
        "energy": audit.energy,
        "feasible": audit.feasible,
        "worst_ratio": {name: {"ratio": c.ratio, "joint": c.joint, "time_s": c.time}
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


# -- audit ----------------------------------------------------------------------------------------


def _audit(args) -> int:
    files = {k: getattr(args, k) for k in ("plot", "binding_plot") if getattr(args, k)}
    named = [("--" + option.replace("_", "-"), path) for option, path in files.items()]
    targets = check_targets(named)  # before any work: distinct, writable, not a folder
    for flag, path in named:
        if not path.lower().endswith((".png", ".svg")):
            raise TaskError(f"{flag} {path}: expected a .png or .svg file name")
    progress = _progress(args)
    robot = _load(args, progress)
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
            **_summary(audit, trajectory.duration),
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


# -- reproduce ------------------------------------------------------------------------------------


def _reproduce(args) -> int:
    targets = check_targets([("--markdown", args.markdown)] if args.markdown is not None else [])
    cases = [k for k in RESULTS
             if (args.spline is None or k[0] == args.spline)
             and (args.task is None or k[1] == args.task)]
    rows = reproduce(cases, reference=not args.no_reference, progress=_progress(args))
    table = markdown_table(rows)
    print(table)
    solve_times = sorted(r.solve_time for r in rows)
    median = solve_times[len(solve_times) // 2]
    beaten = sum(r.cost <= r.paper.cost + 5e-4 for r in rows)
    print(f"\n{beaten} of {len(rows)} cases with J at most the paper's; median solve time "
          f"{median:.2f} s per case; build time {sum(r.build_time for r in rows):.2f} s in all")
    write_outputs([Output(t, text_writer(lambda file: file.write(table + "\n")))
                   for t in targets])
    for target in targets:
        print(f"wrote {target.path}")
    return 0


# -- design ---------------------------------------------------------------------------------------


def _design(args) -> int:
    return run_design(args)

