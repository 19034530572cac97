"""Stopping on SIGINT (Ctrl-C) and SIGTERM, within about a second, leaving nothing behind.

CasADi catches a Python exception raised by a signal handler while IPOPT runs: it logs a warning,
ends that solve with a status such as ``NonIpopt_Exception_Thrown`` and returns normally, so the
planner would go on with its next starting guess and Ctrl-C would be lost. Here a signal handler
records the signal and raises :class:`Interrupted`; wherever a solver returns, :func:`check`
raises it again if a signal came meanwhile. Pure-Python work (writing files, waiting for the C
compiler) stops at once, and every ``finally`` block and ``except BaseException`` clean-up
(temporary files, build folders) runs on the way out.

:func:`stop_on_signals` installs the handlers (the command line does, for SIGINT and SIGTERM);
it does nothing outside the main thread, where Python cannot install signal handlers.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType

#: The exit status of a command stopped by a signal: 128 + the signal number (130 for SIGINT,
#: 143 for SIGTERM), as a shell reports a process killed by it.
SIGNAL_EXIT_BASE = 128


class Interrupted(KeyboardInterrupt):
    """The run was stopped by SIGINT or SIGTERM.

    It derives from :class:`KeyboardInterrupt`, not from :class:`~emtraj.errors.EmtrajError`, so
    that no ``except Exception`` on the way out can swallow it; it is not an error in the input.
    """

    def __init__(self, signum: int):
        """The interruption by signal number ``signum``."""
        self.signum = signum
        super().__init__(f"interrupted by {signal.Signals(signum).name}")

    @property
    def exit_code(self) -> int:
        """128 + the signal number."""
        return SIGNAL_EXIT_BASE + self.signum


_received: list[int] = []


def _handler(signum: int, frame: FrameType | None) -> None:
    """Raise :class:`Interrupted` on the first signal; a second one (a user pressing Ctrl-C
    again) is only recorded, so that it cannot break off the clean-up the first one started.
    """
    _received.append(signum)
    if len(_received) == 1:
        raise Interrupted(signum)


def requested() -> int | None:
    """The first signal received while the handlers were installed, or None."""
    return _received[0] if _received else None


def check() -> None:
    """Raise :class:`Interrupted` if a signal came since the handlers were installed (call it
    after every solver run: CasADi swallows the exception the handler raised).
    """
    if _received:
        raise Interrupted(_received[0])


@contextlib.contextmanager
def stop_on_signals(
    signals: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM),
) -> Iterator[None]:
    """Within the block, the given signals raise :class:`Interrupted` (see the module docstring);
    the previous handlers come back afterwards. Nested use is allowed.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _handler) for s in signals}
    outermost = not any(p is _handler for p in previous.values())
    if outermost:
        _received.clear()
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if outermost:
            _received.clear()
