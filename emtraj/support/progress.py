"""Progress of the stages that take more than a second: URDF parse, NLP build, C compile, each
segment count, each start, each refinement.

The protocol is one callable, ``progress(stage)``, given to :func:`emtraj.load_robot` and
:meth:`emtraj.Planner.plan`; it receives :class:`Stage` events. Inside, the deep layers (the
compile in :mod:`emtraj.support.codegen`, the NLP build) do not take it as an argument: the entry
points install it for the duration of the call (:func:`reporting`) and the layers call
:func:`report`, which does nothing when no one listens.

:class:`StderrReporter` is the command line's listener: on a terminal one live line, redrawn
(with a bar when the stage says how far it is); otherwise one plain line per stage, so that logs
and CI output stay readable.
"""

from __future__ import annotations

import contextlib
import contextvars
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TextIO

__all__ = ["ProgressCallback", "Stage", "StderrReporter", "report", "reporting"]


@dataclass(frozen=True)
class Stage:
    """One progress event."""

    name: str
    """What runs: ``"urdf"``, ``"nlp"``, ``"compile"``, ``"segments"``, ``"start"``,
    ``"refine"``, ``"audit"``."""
    message: str
    """A line for a person, e.g. ``"quintic spline, 3 segments (1 of 5)"``."""
    fraction: float | None = None
    """How far the stage is, in [0, 1], when known."""
    estimate_s: float | None = None
    """The expected duration of the stage [s], when known."""

    def __str__(self) -> str:
        """The message, with the estimate when there is one."""
        if self.estimate_s is None:
            return self.message
        return f"{self.message} (about {_seconds(self.estimate_s)})"


#: A listener: called with every :class:`Stage` (a plain string from older callers).
ProgressCallback = Callable[[Stage], None]

_LISTENER: contextvars.ContextVar[ProgressCallback | None] = contextvars.ContextVar(
    "emtraj_progress", default=None
)


@contextlib.contextmanager
def reporting(progress: ProgressCallback | None) -> Iterator[None]:
    """Send :func:`report` events to ``progress`` within the block (None: keep the current
    listener, so that a nested entry point reports to its caller's).
    """
    if progress is None:
        yield
        return
    token = _LISTENER.set(progress)
    try:
        yield
    finally:
        _LISTENER.reset(token)


def report(name: str, message: str, fraction: float | None = None,
           estimate_s: float | None = None) -> None:
    """Tell the current listener, if any, of a stage."""
    listener = _LISTENER.get()
    if listener is not None:
        listener(Stage(name, message, fraction, estimate_s))


def listening() -> bool:
    """True when someone listens (the compile polls its progress only then)."""
    return _LISTENER.get() is not None


#: Stages whose plain line (off a terminal) waits for the next stage: reading the URDF is
#: followed by the checks of the task, and a bad input then gets its one-line error alone.
DEFERRED_STAGES = ("urdf",)


class StderrReporter:
    """Progress on a stream (stderr): a live line on a terminal, else one line per stage (a
    :data:`DEFERRED_STAGES` line once the next stage starts).
    """

    def __init__(self, stream: TextIO | None = None, live: bool | None = None):
        """Report to ``stream`` (default stderr); ``live`` redraws one line (default: when the
        stream is a terminal).
        """
        self.stream = stream if stream is not None else sys.stderr
        self.live = self.stream.isatty() if live is None else live
        self._last: tuple[str, str] | None = None
        self._pending: list[str] = []
        self._started = time.perf_counter()
        self._drawn = False

    def __call__(self, stage: Stage | str) -> None:
        """Show one event."""
        if isinstance(stage, str):
            stage = Stage("step", stage)
        key = (stage.name, stage.message)
        if self.live:
            elapsed = time.perf_counter() - self._started
            if key != self._last:
                self._started, elapsed = time.perf_counter(), 0.0
                if self._drawn:
                    self.stream.write("\n")
            line = f"  … {stage}"
            if stage.fraction is not None:
                filled = int(round(20 * min(max(stage.fraction, 0.0), 1.0)))
                line += f" [{'#' * filled}{'.' * (20 - filled)}] {100 * stage.fraction:3.0f} %"
            if elapsed >= 1.0:
                line += f" {elapsed:.0f} s"
            self.stream.write("\r" + line + "\x1b[K")
            self._drawn = True
        elif key != self._last:
            self.stream.writelines(self._pending)
            self._pending.clear()
            line = f"emtraj: {stage}\n"
            if stage.name in DEFERRED_STAGES:
                self._pending.append(line)
            else:
                self.stream.write(line)
        self._last = key
        self.stream.flush()

    def close(self) -> None:
        """End the live line (call once the work is done)."""
        if self.live and self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False


def _seconds(value: float) -> str:
    return f"{value:.0f} s" if value >= 10 else f"{value:.1f} s"
