"""``emtraj reproduce``: plan the cases of the paper's Tables 3 and 4 on the shipped SCARA and
print them beside the paper's (:mod:`emtraj.planning.paper`).
"""

from __future__ import annotations

import argparse

from ..planning.paper import RESULTS, markdown_table, reproduce
from ..support.outputs import Output, check_targets, text_writer, write_outputs
from .common import add_command, progress_of

EXAMPLE = (
    "example:\n  emtraj reproduce --markdown reproduction.md\n"
    "plans the 18 cases of the paper's Tables 3 and 4 on the shipped SCARA"
)


def register(commands) -> None:
    """Add the ``reproduce`` subcommand to the ``emtraj`` parser's subcommands."""
    sub = add_command(commands, "reproduce", "reproduce the paper's Tables 3 and 4", EXAMPLE)
    sub.add_argument("--markdown", help="also write the table as Markdown to this file")
    sub.add_argument("--no-reference", action="store_true",
                     help="skip the fine-mesh reference solutions (faster)")
    sub.add_argument("--spline", choices=("cubic", "quintic"), help="only this spline")
    sub.add_argument("--task", type=int, choices=(1, 2, 3), help="only this task")


def run(args: argparse.Namespace) -> int:
    """Run ``emtraj reproduce``: the table on stdout, and in --markdown when given."""
    targets = check_targets([("--markdown", args.markdown)] if args.markdown is not None else [])
    cases = [k for k in RESULTS
             if (args.spline is None or k[0] == args.spline)
             and (args.task is None or k[1] == args.task)]
    rows = reproduce(cases, reference=not args.no_reference, progress=progress_of(args))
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
