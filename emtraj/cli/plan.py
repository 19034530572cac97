"""``emtraj plan ROBOT``: plan an optimal point-to-point trajectory, write its files (all or
none, :mod:`emtraj.support.outputs`) and print its summary (or ``--summary-json``, whose keys
are those of :mod:`emtraj.io.keys`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from typing import Any

from ..audit.binding import describe_binding
from ..errors import EmtrajError, TaskError
from ..io import keys
from ..io.csv_samples import csv_writer
from ..io.json_solution import json_writer
from ..io.plots import figure_writer, plot_binding, plot_solution
from ..io.solution_checks import MAX_TRANSFER_TIME
from ..model.robot import Robot
from ..planning.adaptive import (
    DEFAULT_MAX_SEGMENTS,
    DEFAULT_TIME_BUDGET,
    DEFAULT_TOLERANCE,
    SECOND_STAGE_SHARE,
    AdaptiveOptions,
    StopReason,
)
from ..planning.gap import MAX_WALL_TIME as GAP_BUDGET
from ..planning.gap import OptimalityGap
from ..planning.paper import TASKS
from ..planning.planner import Planner, default_spline
from ..support.memory import check_samples
from ..support.outputs import Output, Target, check_targets, text_writer, write_outputs
from ..support.parsing import parse_float, parse_int
from ..support.progress import StderrReporter
from .common import (
    MOTORS_HELP,
    ROBOT_HELP,
    SUMMARY_JSON_HELP,
    add_command,
    add_lock,
    add_plot_options,
    audit_summary,
    check_plot_names,
    finite_or_none,
    parse_joint_values,
    print_audit,
    progress_of,
    robot_of,
)

EXAMPLE = (
    "examples:\n"
    "  emtraj plan robots/scara_irccyn --task 1 --mu 0.6 --plot scara_task1.png\n"
    "  emtraj plan robots/scara_irccyn --start 0,-45deg --goal 120deg,45deg --mu 1 \\\n"
    "      --spline cubic --segments 6 --csv move.csv --json move.json --rate 1000\n"
    "  emtraj plan example-robot-data:panda --motors panda.toml \\\n"
    "      --lock panda_finger_joint1=0.02 --start ... --goal ...\n"
    "joint values are comma separated, in radians (or metres) or with a 'deg' suffix"
)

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

#: The output flags, as argparse names them.
OUTPUTS = ("csv", "json", "plot", "binding_plot")


# -- the subcommand -------------------------------------------------------------------------------


def register(commands) -> None:
    """Add the ``plan`` subcommand to the ``emtraj`` parser's subcommands."""
    sub = add_command(commands, "plan", "plan an optimal point-to-point trajectory", EXAMPLE)
    sub.add_argument("robot", help=ROBOT_HELP)
    sub.add_argument("--motors", help=MOTORS_HELP)
    add_lock(sub)
    sub.add_argument("--task", type=int, choices=(1, 2, 3),
                     help="the start and goal of Table 2's task (the paper's 2-joint SCARA)")
    sub.add_argument("--start", help="start configuration, e.g. 0,-45deg")
    sub.add_argument("--goal", help="goal configuration, e.g. 120deg,45deg")
    sub.add_argument("--mu", default="1",
                     help="weight of the transfer time in eq. (12), in [0, 1] (default 1)")
    _add_spline_arguments(sub)
    sub.add_argument("--solver", default="ipopt", choices=("ipopt", "sqp"),
                     help="IPOPT (default) or CasADi's sqpmethod")
    sub.add_argument("--max-duration", default="60",
                     help="upper bound on the transfer time [s] (default 60)")
    _add_output_arguments(sub)


def _add_spline_arguments(sub: argparse.ArgumentParser) -> None:
    """--spline, --segments and the adaptive strategy's --tolerance, --max-segments,
    --time-budget.
    """
    sub.add_argument("--spline",
                     help="adaptive (default without --segments: a B-spline refined where the "
                          "limits switch, near the optimum), or the paper's quintic (default "
                          "with --segments) or cubic (Lin, Chang & Luh) on uniform knots")
    sub.add_argument("--segments",
                     help="number of segments of the paper's --spline family (--spline "
                          "quintic or cubic without it: the best of a search over 2..6 or "
                          "3..7); not with --spline adaptive")
    sub.add_argument("--tolerance",
                     help="--spline adaptive: stop refining when J improves by less than this "
                          f"fraction (default {DEFAULT_TOLERANCE:g})")
    sub.add_argument("--max-segments",
                     help=f"--spline adaptive: segment budget (default {DEFAULT_MAX_SEGMENTS})")
    sub.add_argument("--time-budget",
                     help="--spline adaptive: the plan's wall time in seconds; no refinement "
                          "level or repair starts, and no refined solve runs, past it (at "
                          f"mu = 1 past {100 * (1 - SECOND_STAGE_SHARE):g} %% of it: the second "
                          "stage has the rest) (default "
                          f"{DEFAULT_TIME_BUDGET:g})")


def _add_output_arguments(sub: argparse.ArgumentParser) -> None:
    """The files, --rate, --gap and --summary-json."""
    sub.add_argument("--csv", help="write samples at --rate to this CSV file")
    sub.add_argument("--json", help="write the solution (knots, control points, audit) here")
    add_plot_options(sub)
    sub.add_argument("--rate", default="200",
                     help="controller rate of the CSV samples [Hz] (default 200)")
    sub.add_argument("--gap", action="store_true",
                     help="also solve the fine-mesh reference of the task and print how far "
                          "T_f (J at mu < 1) is from the estimated optimum")
    sub.add_argument("--gap-budget", default=f"{GAP_BUDGET:g}",
                     help="seconds the --gap reference may take (default %(default)s)")
    sub.add_argument("--summary-json", action="store_true", help=SUMMARY_JSON_HELP)


# -- the command ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Request:
    """The numbers of a plan request, read from the flags before any work."""

    mu: float
    rate: float
    max_duration: float
    gap_budget: float
    segments: int | None
    adaptive: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments of :meth:`~emtraj.Planner.plan` for --spline adaptive."""


def run(args: argparse.Namespace) -> int:
    """Run ``emtraj plan``: 0 with the plan written and summarised (the TaskError,
    InfeasibleTrajectoryError... of a failed plan reach the CLI's one-line handler).
    """
    targets = _output_targets(args)
    request = _read_request(args)
    progress = progress_of(args)
    robot = robot_of(args, progress)
    start, goal = _endpoints(args, robot)
    started = time.perf_counter()
    solution = _solve(robot, start, goal, request, args, progress)
    wall = time.perf_counter() - started
    _warn_if_unconverged(solution)
    _write_outputs(solution, targets, request.rate, args)
    gap, gap_error = _gap(solution, request.gap_budget, args) if args.gap else (None, None)
    files = {k: getattr(args, k) for k in OUTPUTS if getattr(args, k)}
    if args.summary_json:
        print(json.dumps(_summary_json(robot, solution, wall, gap, gap_error, files)))
        return 0
    _print_summary(robot, solution, gap, files)
    return 0


def _output_targets(args: argparse.Namespace) -> list[Target]:
    """The output files, checked before any work: distinct, writable, not a folder, plots named
    .png or .svg.
    """
    named = [("--" + option.replace("_", "-"), getattr(args, option)) for option in OUTPUTS
             if getattr(args, option) is not None]
    targets = check_targets(named)
    check_plot_names([(flag, path) for flag, path in named if flag.endswith("plot")])
    return targets


def _read_request(args: argparse.Namespace) -> _Request:
    """Every number flag, read strictly and checked against its range."""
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
    return _Request(mu=mu, rate=rate, max_duration=max_duration, gap_budget=gap_budget,
                    segments=segments, adaptive=_adaptive_options(args))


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


def _endpoints(args: argparse.Namespace, robot: Robot) -> tuple[list[float], list[float]]:
    """The start and goal: --task's (the paper's SCARA), or --start and --goal."""
    if args.task is not None:
        if args.start is not None or args.goal is not None:
            raise TaskError("give either --task or --start and --goal, not both")
        if robot.dof != 2:
            raise TaskError(f"--task is one of the paper's 2-joint SCARA tasks; {robot.name} "
                            f"has {robot.dof} joints: give --start and --goal")
        return list(TASKS[args.task][0]), list(TASKS[args.task][1])
    if args.start is None or args.goal is None:
        raise TaskError("give --start and --goal (or --task N for the paper's SCARA)")
    return (parse_joint_values(args.start, "start", robot.dof, robot.joint_names),
            parse_joint_values(args.goal, "goal", robot.dof, robot.joint_names))


def _solve(robot: Robot, start: list[float], goal: list[float], request: _Request,
           args: argparse.Namespace, progress: StderrReporter | None) -> Any:
    """The plan (:meth:`emtraj.Planner.plan`); the progress line is closed however it ends."""
    planner = Planner(robot, duration_bounds=(MAX_DURATION_RANGE[0], request.max_duration))
    try:
        return planner.plan(
            start, goal, mu=request.mu, spline=default_spline(args.spline, request.segments),
            segments=request.segments,
            solver=args.solver, progress=progress, **request.adaptive,
        )
    finally:
        if progress is not None:
            progress.close()


def _warn_if_unconverged(solution: Any) -> None:
    """A warning on stderr when the adaptive refinement stopped before --tolerance was met."""
    if solution.metadata.get("tolerance_reached") is False:
        tolerance = solution.metadata.get("tolerance", DEFAULT_TOLERANCE)
        print(f"emtraj plan: warning: the refinement stopped ({_stopped_by(solution)}) before J "
              f"improved by less than --tolerance {tolerance:g}; this is the best audited plan "
              "found", file=sys.stderr)


def _write_outputs(solution: Any, targets: list[Target], rate: float,
                   args: argparse.Namespace) -> None:
    """Every output made in memory first, then written all or none (emtraj.support.outputs)."""
    writers = {
        "--csv": lambda path: text_writer(csv_writer(solution, rate)),
        "--json": lambda path: text_writer(json_writer(solution, path)),
        "--plot": lambda path: figure_writer(plot_solution(solution), path),
        "--binding-plot": lambda path: figure_writer(plot_binding(solution), path),
    }
    if args.csv is not None:
        check_samples(solution.duration, rate, solution.robot.dof, f"--rate {rate:g}")
    write_outputs([Output(t, writers[t.flag](t.path)) for t in targets])


def _gap(solution, budget: float, args) -> tuple[OptimalityGap | None, str | None]:
    """The optimality gap of the plan, or (None, why not) with a warning on stderr: a failed
    reference leaves the plan (already written) as it is, and the exit status 0.
    """
    progress = progress_of(args)
    if progress:
        progress(f"fine-mesh reference for the optimality gap (budget {budget:g} s)")
    try:
        return solution.optimality_gap(max_wall_time=budget), None
    except EmtrajError as exc:
        print(f"emtraj: warning: {exc}", file=sys.stderr)
        return None, str(exc)


def _summary_json(robot: Robot, solution: Any, wall: float, gap: OptimalityGap | None,
                  gap_error: str | None, files: dict[str, str]) -> dict[str, Any]:
    """The ``--summary-json`` object (keys of :mod:`emtraj.io.keys` for the plan's facts)."""
    return {
        "robot": robot.source,
        "locked": {j.joint: j.value for j in robot.locked},
        keys.SPLINE: solution.spline_kind,
        keys.SEGMENTS: solution.segments,
        "tolerance_reached": solution.metadata.get("tolerance_reached"),
        "baseline": solution.metadata.get("baseline"),
        "stretched": solution.metadata.get("stretched", 1.0),
        keys.MU: solution.mu,
        **audit_summary(solution.audit, solution.duration),
        keys.SOLVE: solution.stats.solve_time,
        keys.BUILD: solution.stats.build_time,
        "wall_s": wall,
        "friction_model": robot.friction.kind,
        "friction_flips": [
            {keys.JOINT: f.joint, keys.TIME: f.time, keys.DELTA_CURRENT: f.delta_current,
             keys.FLIP_TIME: finite_or_none(f.flip_time)}
            for f in solution.audit.flips
        ],
        "binding": [{key: getattr(b, name) for name, key in keys.BINDING_KEYS.items()}
                    for b in solution.binding],
        "gap": (gap.to_dict() if gap is not None
                else {"error": gap_error} if gap_error is not None else None),
        "files": files,
    }


def _print_summary(robot: Robot, solution: Any, gap: OptimalityGap | None,
                   files: dict[str, str]) -> None:
    """The human summary: family, T_f and J, solver figures, binding limits, gap, audit."""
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


#: What the warning says of each reason the refinement stopped before its tolerance.
STOPPED_BY: dict[str, str] = {
    StopReason.TIME_BUDGET: "--time-budget reached",
    StopReason.MAX_SEGMENTS: "--max-segments reached",
    StopReason.LEVELS: "the most levels",
    StopReason.NO_SPLIT: "no span left to split",
    StopReason.INFEASIBLE_LEVEL: "a refined level failed the audit",
    StopReason.NO_GAIN: "two finer levels in a row were worse",
}


def _stopped_by(solution: Any) -> str:
    """Why the refinement stopped, for the warning (a StopReason equals its value: a plan read
    back from a file finds it too).
    """
    return STOPPED_BY.get(str(solution.metadata.get("stopped_by")), "budget reached")
