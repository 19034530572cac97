"""The ``emtraj`` command line: ``check``, ``plan``, ``audit``, ``reproduce``, ``simulate``,
``design`` and ``motors init``, one module per command (each with ``register(commands)``, which
adds its subcommand, and ``run(args)``); this one assembles the parser and runs a command.

Exit status: 0 on success; 2 for bad usage or bad input (the message names the file, joint and
field); 1 when no feasible trajectory was found. No traceback unless ``--debug``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import signal
import sys
import warnings
from collections.abc import Sequence

from ..errors import EmtrajError
from ..support.interrupt import Interrupted, stop_on_signals
from . import audit, check, design, motors, plan, reproduce, simulate
from .common import Parser

#: The commands, in the order of ``emtraj --help``: name -> module.
COMMANDS = {"check": check, "plan": plan, "motors": motors, "audit": audit,
            "reproduce": reproduce, "simulate": simulate, "design": design}

#: Options whose value may start with '-' (a negative joint value or number).
VALUE_OPTIONS = ("--start", "--goal", "--mu", "--rate", "--max-duration", "--segments",
                 "--tolerance", "--max-segments", "--time-budget")
NEGATIVE_VALUE = re.compile(r"-[0-9.]")


def _parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="emtraj",
        description="Optimal point-to-point robot trajectories under electro-mechanical limits.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for module in COMMANDS.values():
        module.register(commands)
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
        with stop_on_signals():
            status = COMMANDS[args.command].run(args)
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
