"""Writing the files of one run as one transaction: all of them, or none.

A run that writes a CSV, a JSON and two plots either leaves all four new files or leaves every
target as it was. :func:`check_targets` runs before any work (distinct paths, no empty name, no
trailing slash, the folders exist and are writable, no folder in the way); :func:`write_outputs`
then writes every output into a temporary file beside its target, and only when all of them are
written renames them over their targets. When anything fails, or SIGINT/SIGTERM arrives
(:mod:`emtraj.support.interrupt`), the temporaries are removed and any target already renamed over
is put back as it was (kept meanwhile as a hard link), so an existing file is never clobbered by a
failed run.

Targets that are not regular files are never replaced by a rename: a character device or a FIFO
(``/dev/stdout``, ``/dev/null``, a named pipe) is written in place, opened for appending, before
the renames; a block device, a socket or a folder is refused. A symbolic link is followed: the
file it points to is replaced and the link stays.
"""

from __future__ import annotations

import contextlib
import io
import os
import stat
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import IO

from ..errors import SolutionFileError

#: Paths under these folders are device or process files: always written in place.
IN_PLACE_PREFIXES = ("/dev/", "/proc/")


@dataclass(frozen=True)
class Target:
    """Where one output goes, resolved and checked."""

    flag: str
    """The option or role that names the file in messages (``"--csv"``)."""
    path: str
    """The path as given."""
    resolved: str
    """The file the bytes end up in: ``path`` with symbolic links followed."""
    in_place: bool
    """True for a character device or FIFO, written in place instead of renamed over."""


@dataclass(frozen=True)
class Output:
    """One file of a run: its target and the function that writes its bytes."""

    target: Target
    write: Callable[[IO[bytes]], None]


def text_writer(write_text: Callable[[IO[str]], object]) -> Callable[[IO[bytes]], None]:
    """A bytes writer from a text writer: UTF-8, newlines written as given."""

    def write(file: IO[bytes]) -> None:
        text = io.TextIOWrapper(file, encoding="utf-8", newline="", write_through=True)
        try:
            write_text(text)
            text.flush()
        finally:
            text.detach()

    return write


def check_targets(named: Sequence[tuple[str, str]]) -> list[Target]:
    """Check every ``(flag, path)`` of a run before doing any work; raise
    :class:`~emtraj.errors.SolutionFileError` naming the flag and path at fault.
    """
    targets = [_target(flag, path) for flag, path in named]
    seen: dict[tuple, Target] = {}
    for target in targets:
        for key in _identities(target):
            if key in seen:
                first = seen[key]
                raise SolutionFileError(
                    f"{_named(first.flag, first.path)} and {_named(target.flag, target.path)} "
                    "are the same file; give each output its own file name"
                )
        for key in _identities(target):
            seen[key] = target
    return targets


def _named(flag: str, path: str) -> str:
    """``--csv out.csv`` (or only the path when no flag names it) for messages."""
    shown = path if path else "''"
    return f"{flag} {shown}" if flag else shown


def _target(flag: str, path: str) -> Target:
    def fail(problem: str) -> SolutionFileError:
        return SolutionFileError(f"{_named(flag, path)}: {problem}")

    if not isinstance(path, str) or path == "":
        raise fail("an empty file name; expected the path of a file to write")
    if "\0" in path:
        raise fail("the name holds a NUL character; expected a file path")
    if path.endswith(("/", os.sep)) or os.path.basename(path) in ("", ".", ".."):
        raise fail("ends with a folder, not a file name; expected a path such as out/move.csv")
    resolved = os.path.realpath(path)
    try:
        info = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        info = None
    except OSError as exc:
        raise fail(f"cannot inspect the file ({exc.strerror or exc})") from None
    if info is not None:
        mode = info.st_mode
        if stat.S_ISDIR(mode):
            raise fail("is a folder; expected a file name")
        if stat.S_ISCHR(mode) or stat.S_ISFIFO(mode):
            if not os.access(path, os.W_OK):
                raise fail("the device or FIFO is not writable")
            return Target(flag, path, resolved, in_place=True)
        if not stat.S_ISREG(mode):
            raise fail("is a block device or socket; expected a file name")
        if path.startswith(IN_PLACE_PREFIXES):  # /dev/stdout redirected to a file
            return Target(flag, path, resolved, in_place=True)
    elif path.startswith(IN_PLACE_PREFIXES):
        raise fail("is not an existing device; expected a file name")
    folder = os.path.dirname(resolved) or "."
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise fail(f"{folder} is not a folder")
    if not os.path.isdir(folder):
        raise fail(f"the folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise fail(f"the folder {folder} is not writable")
    return Target(flag, path, resolved, in_place=False)


def _identities(target: Target) -> list[tuple]:
    keys: list[tuple] = [("path", target.resolved)]
    with contextlib.suppress(OSError):
        info = os.stat(target.path)
        keys.append(("inode", info.st_dev, info.st_ino))
    return keys


def write_outputs(outputs: Sequence[Output]) -> None:
    """Write every output, all or none (see the module docstring)."""
    targets = check_targets([(o.target.flag, o.target.path) for o in outputs])
    outputs = [Output(t, o.write) for t, o in zip(targets, outputs, strict=True)]
    temporaries: dict[int, str] = {}
    backups: dict[int, str] = {}
    renamed: list[int] = []
    try:
        for i, output in enumerate(outputs):
            if not output.target.in_place:
                temporaries[i] = _write_temporary(output)
        for output in outputs:
            if output.target.in_place:
                _write_in_place(output)
        for i in temporaries:
            target = outputs[i].target
            if os.path.lexists(target.resolved):
                backups[i] = _backup(target)
            try:
                os.replace(temporaries[i], target.resolved)
            except OSError as exc:
                raise _error(target, exc) from None
            renamed.append(i)
    except BaseException:
        for i in reversed(renamed):  # put back what was there
            with contextlib.suppress(OSError):
                if i in backups:
                    os.replace(backups.pop(i), outputs[i].target.resolved)
                else:
                    os.unlink(outputs[i].target.resolved)
        for i, temporary in temporaries.items():
            if i not in renamed:
                with contextlib.suppress(OSError):
                    os.unlink(temporary)
        raise
    finally:
        for backup in backups.values():
            with contextlib.suppress(OSError):
                os.unlink(backup)


def _write_temporary(output: Output) -> str:
    target = output.target
    folder = os.path.dirname(target.resolved) or "."
    name = os.path.basename(target.resolved)
    try:
        fd, temporary = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise _error(target, exc) from None
    try:
        try:
            mode = os.stat(target.resolved).st_mode & 0o7777
        except OSError:
            mode = 0o666 & ~_umask()
        with os.fdopen(fd, "wb") as file:
            output.write(file)
            file.flush()
            os.fsync(file.fileno())
        os.chmod(temporary, mode)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        if isinstance(exc, OSError):
            raise _error(target, exc) from None
        raise
    return temporary


def _write_in_place(output: Output) -> None:
    target = output.target
    try:
        fd = os.open(target.path, os.O_WRONLY | os.O_APPEND)
        with os.fdopen(fd, "wb") as file:
            output.write(file)
            file.flush()
    except OSError as exc:
        raise _error(target, exc) from None


def _backup(target: Target) -> str:
    """A hard link to the current target, to put it back if a later rename fails."""
    folder = os.path.dirname(target.resolved) or "."
    name = os.path.basename(target.resolved)
    for attempt in range(100):
        backup = os.path.join(folder, f".{name}.{os.getpid()}.{attempt}.old")
        try:
            os.link(target.resolved, backup)
            return backup
        except FileExistsError:
            continue
        except OSError as exc:
            raise _error(target, exc) from None
    raise SolutionFileError(f"{_named(target.flag, target.path)}: cannot keep a backup of the "
                            "file")


def _error(target: Target, exc: OSError) -> SolutionFileError:
    reason = exc.strerror or str(exc)
    others = "; the other files of this run were not written either" if target.flag else ""
    return SolutionFileError(f"{_named(target.flag, target.path)}: cannot write the file: "
                             f"{reason}{others}")


def _umask() -> int:
    """The process umask, read without changing it where the OS tells (Linux), else set back."""
    with contextlib.suppress(OSError, ValueError):
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
