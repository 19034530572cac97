"""``emtraj design``: the command-line front of :class:`~emtraj.design.study.Study`."""

from __future__ import annotations

import argparse
import sys

from ..design.candidates import (
    MAX_CANDIDATES,
    base_candidate,
    catalog_candidates,
    chosen_joints,
    parse_vary,
    vary_candidates,
)
from ..design.errors import StudyError
from ..design.evaluate import WARM_STARTS, solve_candidate
from ..design.results import plot_operating_points
from ..design.study import SCHEDULER_TIMEOUT, Study
from ..design.tasks import load_tasks
from ..drives.catalog import load_catalog
from ..model.robot import load_robot
from ..support.parsing import decimal_option, integer_option
from .common import add_command

EXAMPLE = (
    "examples:\n"
    "  emtraj design scara_irccyn --tasks examples/tasks_scara_table2.toml \\\n"
    "      --catalog emtraj/drives/catalogs --motors 'maxon*' --gearheads 'direct,*TP010*' \\\n"
    "      --amplifiers 'IRCCyN*' --out study.csv --pareto pareto.png\n"
    "  emtraj design scara_irccyn --tasks examples/tasks_scara_table2.toml \\\n"
    "      --vary gear_ratio=1:4:4 --out sweep.csv --workers 2\n"
    "  emtraj design ur5 --tasks ur5_tasks.toml --catalog emtraj/drives/catalogs \\\n"
    "      --joints shoulder_lift_joint,elbow_joint --scheduler tcp://10.0.0.5:8786\n"
    "a rerun with the same --out skips the rows already written (after a worker or the Dask\n"
    "scheduler was lost too: exit status 1); a second run into an --out in use refuses (exit 2)"
)


def register(commands) -> None:
    """Add the ``design`` subcommand to the ``emtraj`` parser's subcommands."""
    add_arguments(add_command(commands, "design", "motor-sizing study: plan every task for "
                              "every candidate drive", EXAMPLE))


def add_arguments(sub: argparse.ArgumentParser) -> None:
    """The design subcommand's options."""
    sub.add_argument("robot", help="robot folder, URDF path or example-robot-data:NAME")
    sub.add_argument("--motors-table", dest="motors_table",
                     help="motor table (TOML) to use instead of the folder's")
    sub.add_argument("--tasks", required=True, help="tasks file (TOML): named start/goal pairs")
    sub.add_argument("--catalog", help="catalogue folder (motors/gearheads/amplifiers.toml); "
                     "without it the robot's own table is the one base candidate")
    sub.add_argument("--motors", default="*", help="catalogue motors to try: comma-separated "
                     "name patterns (default all)")
    sub.add_argument("--gearheads", default="*", help="catalogue gearheads to try ('direct' "
                     "is no gearhead; default all)")
    sub.add_argument("--amplifiers", default="*", help="catalogue amplifiers to try")
    sub.add_argument("--joints", help="comma-separated joints to size (default all)")
    sub.add_argument("--vary", action="append", default=[], metavar="FIELD=LOW:HIGH:COUNT",
                     help="also vary a motor-table field (grid; repeatable), e.g. "
                     "gear_ratio=1:50:10 or gear_ratio=5,10 or rotor_inertia=1e-5:1e-3:5:log")
    sub.add_argument("--random", type=integer_option,
                     help="draw this many random samples of the --vary "
                     "ranges instead of the grid")
    sub.add_argument("--seed", type=integer_option, default=0, help="seed of --random (default 0)")
    sub.add_argument("--mu", type=decimal_option, default=1.0, help="μ of eq. (12), in [0, 1]")
    sub.add_argument("--spline", default="quintic", choices=("quintic", "cubic"))
    sub.add_argument("--segments", type=integer_option, default=4,
                     help="spline segments (default 4)")
    sub.add_argument("--max-duration", type=decimal_option, default=10.0,
                     help="longest transfer time per task [s] (default 10)")
    sub.add_argument("--objective", default="cycle_time",
                     help="cycle_time (default), cost, drive_mass or an output column")
    sub.add_argument("--out", default="study.csv", help="output CSV (default study.csv), "
                     "resumable; locked by OUT.lock while a run writes it")
    sub.add_argument("--workers", type=integer_option,
                     help="local worker processes (default: all cores)")
    sub.add_argument("--warm-start", dest="warm_start", default="nearest", choices=WARM_STARTS,
                     help="start each solve from the nearest solved candidate's plan alone "
                     "(nearest, the default starts if it fails; default), with the default "
                     "starts (add), or not (off)")
    sub.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786")
    sub.add_argument("--scheduler-timeout", type=decimal_option, default=SCHEDULER_TIMEOUT,
                     help=f"seconds to wait for the scheduler (default {SCHEDULER_TIMEOUT:g})")
    sub.add_argument("--max-candidates", type=integer_option, default=MAX_CANDIDATES,
                     help=f"refuse larger studies (default {MAX_CANDIDATES})")
    sub.add_argument("--pareto", help="write the Pareto front plot here (.png or .svg)")
    sub.add_argument("--pareto-fields", default="drive_mass_kg,cycle_time_s",
                     help="x,y columns of the Pareto plot (default drive_mass_kg,cycle_time_s)")
    sub.add_argument("--operating-plot", help="write the best candidate's torque-speed plot "
                     "per joint here (.png or .svg)")
    sub.add_argument("--top", type=integer_option, default=5, help="candidates in the summary")


def _patterns(text: str) -> tuple[str, ...]:
    return tuple(p.strip() for p in text.split(",") if p.strip()) or ("*",)


def run(args: argparse.Namespace) -> int:
    """Run the study the options describe; 0 when a feasible candidate was found, 1 when none
    was or the study was broken off (a worker died, the scheduler was lost: the rerun resumes),
    2 for bad input or an --out another run is writing (see :mod:`emtraj.design.output`).
    """
    for option in ("pareto", "operating_plot"):
        value = getattr(args, option)
        if value and not value.lower().endswith((".png", ".svg")):
            raise StudyError(f"--{option.replace('_', '-')} {value}: expected a .png or .svg")
    if args.segments < 1:
        raise StudyError(f"--segments {args.segments}: expected at least 1")
    x_field, _, y_field = args.pareto_fields.partition(",")
    robot = load_robot(args.robot, motors=args.motors_table)
    joints = chosen_joints(robot, _patterns(args.joints) if args.joints else None)
    tasks = load_tasks(args.tasks, robot)
    specs = [parse_vary(v) for v in args.vary]
    if args.random is not None and not specs:
        raise StudyError("--random draws samples of --vary ranges; give at least one --vary")
    if args.catalog:
        catalog = load_catalog(args.catalog)
        bases = catalog_candidates(catalog, robot, joints, motors=_patterns(args.motors),
                                   gearheads=_patterns(args.gearheads),
                                   amplifiers=_patterns(args.amplifiers),
                                   limit=args.max_candidates)
    else:
        bases = (base_candidate(robot, joints),)
    candidates = vary_candidates(bases, specs, sample=args.random, seed=args.seed,
                                 limit=args.max_candidates)
    study = Study(robot, tasks, candidates, objective=args.objective, mu=args.mu,
                  spline=args.spline, segments=args.segments, max_duration=args.max_duration,
                  warm_start=args.warm_start)
    columns = set(study.columns)
    if x_field not in columns or y_field not in columns:
        raise StudyError(f"--pareto-fields {args.pareto_fields}: expected two output columns, "
                         "e.g. drive_mass_kg,cycle_time_s")
    result = study.run(args.out, workers=args.workers, scheduler=args.scheduler,
                       scheduler_timeout=args.scheduler_timeout,
                       progress=None if not args.quiet else False)
    print(f"{robot.name}: {len(candidates)} candidates on {', '.join(joints)}, "
          f"{len(tasks)} tasks; {result.solved} evaluated now; wrote {args.out}")
    print(result.summary(args.top))
    if args.pareto:
        result.plot_pareto(args.pareto, x_field, y_field)
        print(f"wrote {args.pareto}")
    best = result.best
    if args.operating_plot and best is not None:
        candidate = next(c for c in candidates if c.label == best["candidate"])
        _, solutions = solve_candidate(study.spec, candidate, keep=True)
        plot_operating_points(solutions, candidate.motors, joints, args.operating_plot)
        print(f"wrote {args.operating_plot}")
    if best is None:
        print("no feasible candidate", file=sys.stderr)
        return 1
    return 0

