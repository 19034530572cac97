"""Files written atomically: into a temporary file beside the target, then renamed over it.

An interrupted run leaves either the old file or the new one, never half of one, and an existing
file is never clobbered by a failed write. A device or FIFO (``/dev/stdout``) is written in place,
never replaced. OS errors raise :class:`~emtraj.errors.SolutionFileError` naming the file and the
reason. This is the one-file case of :mod:`emtraj.support.outputs`, which writes the files of a run
as one transaction.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from .outputs import Output, check_targets, text_writer, write_outputs


def atomic_write(
    path: str | os.PathLike, write: Callable[[IO], Any], *, binary: bool = False
) -> Path:
    """Write ``path`` through ``write(file)`` (a text file, UTF-8, or a binary one) into a
    temporary file beside it, then rename it over ``path``; on any exception the temporary file is
    removed and ``path`` is left as it was. OS errors raise :class:`SolutionFileError` naming the
    path and the reason.

    The new file gets the permissions an ordinary ``open(path, "w")`` would give it (or those of
    the file it replaces).
    """
    target = check_targets([("", os.fspath(path))])[0]
    write_outputs([Output(target, write if binary else text_writer(write))])
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically, as :func:`atomic_write`."""
    return atomic_write(path, lambda file: file.write(text))
