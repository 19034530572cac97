"""The study's output file: one CSV row per candidate, streamed as results arrive, resumable, and
written by one run at a time.

Line 1 is ``# emtraj design study fingerprint=<sha256> ...``; the fingerprint covers the robot
files, the tasks, the planning options and every candidate, so a rerun with the same output
skips the rows already written and a different study refuses to write into it. Rows are
appended one at a time, each as one physical line (newlines inside a field become spaces) in one
``write`` to a file opened for appending, so a run killed at any instant (``kill -9``, a power
cut aside: rows are not fsynced) leaves every finished row whole and at most one row cut short at
the end, which the next run drops. A rerun keeps each candidate's first row, evaluates only the
candidates without one, and rewrites the finished table ranked, atomically.

A run holds an exclusive lock on ``<out>.lock`` beside the output (the resolved file: two
spellings of one path share the lock) from before it reads the output until after its last
write, and removes the lock file on its way out (an exception, Ctrl-C and SIGTERM included). A
second run into the same output refuses at once (:class:`StudyError`, exit status 2), naming the
lock and the process holding it; it never waits and never writes a row. The lock is the
kernel's (``flock``): a run killed outright (``kill -9``, the out-of-memory killer, a crash)
leaves the lock file behind but holds no lock, so the next run takes the stale file over, and a
lock file is never deleted by hand. A file system without locks (some network file systems) is
refused with a message naming the lock file. Where ``fcntl`` does not exist (Windows) the lock
file is created exclusively instead; a stale one is taken over when its process, on this host,
is gone, else the message says to delete it.
"""

from __future__ import annotations

import contextlib
import csv
import io
import os
import socket
import sys
import time
from collections.abc import Collection, Sequence
from pathlib import Path

from ..support.files import atomic_write_text
from .errors import StudyError
from .results import STATUS_ORDER, one_line

if sys.platform != "win32":
    import fcntl

MAGIC = "# emtraj design study"

#: The lock file is the output's resolved path with this suffix.
LOCK_SUFFIX = ".lock"


def header_line(fingerprint: str, description: str) -> str:
    """The comment line that ties an output file to its study."""
    return f"{MAGIC} fingerprint={fingerprint} {description}".rstrip() + "\n"


def check_writable(path: Path) -> None:
    """Refuse an output path whose folder does not exist or that is a folder."""
    folder = path.resolve().parent
    if not folder.is_dir():
        raise StudyError(f"--out {path}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise StudyError(f"--out {path}: the folder {folder} is not writable")
    if path.is_dir():
        raise StudyError(f"--out {path}: is a folder, expected a file name")


def read_done(path: Path, fingerprint: str, columns: Sequence[str],
              labels: Collection[str] | None = None) -> dict[str, dict[str, str]]:
    """The rows already in an output of this study, by candidate label (the first row of a
    candidate written twice); raises if the file is not an output of this study or holds a line
    that is not one of its rows (of a candidate among ``labels``, when given; the file is then
    left untouched). A last line without its newline (a row cut short by a kill) is dropped.
    """
    if not path.exists():
        return {}
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise StudyError(f"--out {path}: cannot read it ({exc.strerror or exc}); check its "
                         "permissions or choose another --out") from None
    except UnicodeDecodeError:
        raise StudyError(f"--out {path}: exists and is not an emtraj design study output (not "
                         "UTF-8 text); choose another file name (it was left untouched)") from None
    first, _, rest = text.partition("\n")
    if not first.startswith(MAGIC):
        raise StudyError(f"--out {path}: exists and is not an emtraj design study output; "
                         "choose another file name (it was left untouched)")
    found = _field(first, "fingerprint")
    if found != fingerprint:
        raise StudyError(f"--out {path}: was written by a different study (robot, tasks, options "
                         f"or candidates differ: fingerprint {found[:12]}... vs {fingerprint[:12]}"
                         "...); refusing to resume into it: choose another --out")
    if not rest.endswith("\n"):
        rest = rest[: rest.rfind("\n") + 1]  # a row cut short by a kill
    reader = csv.DictReader(io.StringIO(rest))
    if reader.fieldnames is not None and list(reader.fieldnames) != list(columns):
        raise StudyError(f"--out {path}: its columns differ from this study's; choose another "
                         "--out")
    done: dict[str, dict[str, str]] = {}
    rows = iter(reader)
    while True:
        try:
            row = next(rows)
        except StopIteration:
            break
        except csv.Error as exc:  # a NUL byte, a field beyond the csv module's size limit
            # the reader has not counted the line it failed on
            raise _bad_line(path, reader.line_num + 2, str(exc)) from None
        line = reader.line_num + 1  # the file's line: the fingerprint comes first
        if None in row or None in row.values():
            count = (sum(v is not None for k, v in row.items() if k is not None)
                     + len(row.get(None) or ()))
            raise _bad_line(path, line, f"it has {count} fields, the study's rows "
                            f"{len(columns)}")
        if row["status"] not in STATUS_ORDER:
            raise _bad_line(path, line, f"its status {row['status']!r} is none of "
                            f"{', '.join(STATUS_ORDER)}")
        if not row["candidate"] or (labels is not None and row["candidate"] not in labels):
            raise _bad_line(path, line, f"candidate {row['candidate'][:80]!r} is none of "
                            "the study's")
        done.setdefault(row["candidate"], row)
    return done


def _bad_line(path: Path, line: int, problem: str) -> StudyError:
    return StudyError(f"--out {path}: line {line} is not a row of this study ({problem}); delete "
                      "that line (its candidate is evaluated again) or choose another --out "
                      "(the file was left untouched)")


def _field(line: str, name: str) -> str:
    for part in line.split():
        if part.startswith(name + "="):
            return part.split("=", 1)[1]
    return ""


class RowWriter:
    """Appends rows to the output, one ``write`` of one line each."""

    def __init__(self, path: Path, fingerprint: str, description: str,
                 columns: Sequence[str], done: dict[str, dict[str, str]]):
        """Open ``path`` for appending rows of ``columns`` after the rows already ``done``."""
        self.path = path
        self.columns = list(columns)
        # Rewrite what is kept (drops a row cut short and a candidate's later rows), then append.
        atomic_write_text(path, header_line(fingerprint, description)
                          + _csv_text(self.columns, list(done.values())))
        try:
            self._fd: int | None = os.open(path, os.O_WRONLY | os.O_APPEND | _CLOEXEC)
        except OSError as exc:
            raise StudyError(f"--out {path}: cannot open it for appending rows "
                             f"({exc.strerror or exc})") from None

    def write(self, row: dict[str, str]) -> None:
        """Append one row in one ``write``, so that a run killed at any moment keeps every row
        written before and leaves at most this one cut short.
        """
        if self._fd is None:
            raise StudyError(f"--out {self.path}: the output is closed")
        buffer = io.StringIO()
        csv.DictWriter(buffer, fieldnames=self.columns, lineterminator="\n").writerow(
            {k: one_line(v) for k, v in row.items()})
        data = buffer.getvalue().encode("utf-8")
        try:
            while data:
                data = data[os.write(self._fd, data):]
        except OSError as exc:
            raise StudyError(f"--out {self.path}: cannot append a row ({exc.strerror or exc}); "
                             "the rows written before it are kept: fix that and run the same "
                             "command again to resume") from None

    def close(self) -> None:
        """Close the output file."""
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)


_CLOEXEC = getattr(os, "O_CLOEXEC", 0)


def _csv_text(columns: Sequence[str], rows: Sequence[dict[str, str]]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(columns), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: one_line(v) for k, v in row.items()})
    return buffer.getvalue()


def write_ranked(path: Path, fingerprint: str, description: str, columns: Sequence[str],
                 rows: Sequence[dict[str, str]]) -> None:
    """The finished table, ranked, written atomically."""
    atomic_write_text(path, header_line(fingerprint, description) + _csv_text(columns, rows))


def lock_path(out: Path) -> Path:
    """The lock file of the output ``out``: beside the file it resolves to."""
    real = Path(os.path.realpath(out))
    return real.with_name(real.name + LOCK_SUFFIX)


class OutputLock:
    """The exclusive right to write one output file (see the module docstring).

    >>> with OutputLock(Path("study.csv")):                                    # doctest: +SKIP
    ...     ...  # read, append, rewrite study.csv
    """

    def __init__(self, out: Path):
        """The lock of the output ``out`` (not taken yet)."""
        self.out = out
        self.path = lock_path(out)
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        """Whether this object holds the lock."""
        return self._fd is not None

    def acquire(self) -> OutputLock:
        """Take the lock, or raise :class:`StudyError` naming the run that holds it."""
        if self._fd is not None:
            return self
        for _ in range(20):  # another run may remove the file between our open and our lock
            fd = self._open() if sys.platform != "win32" else self._create()
            if fd is not None:
                self._fd = fd
                return self
        raise StudyError(f"--out {self.out}: the lock file {self.path} keeps changing; another "
                         "run is starting or ending on this output: wait, or choose another "
                         "--out")

    def _open(self) -> int | None:
        """The locked descriptor of the lock file, or None if the file was replaced meanwhile."""
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | _CLOEXEC, 0o644)
        except OSError as exc:
            raise self._cannot(exc) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = _read_owner(fd)
            os.close(fd)
            raise self._busy(owner) from None
        except OSError as exc:
            os.close(fd)
            raise StudyError(f"--out {self.out}: cannot lock {self.path} ({exc.strerror or exc}): "
                             "its file system does not support locks; write --out to a local "
                             "disk") from None
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(self.path))
        except OSError:
            same = False
        if not same:  # the run that held it removed it: lock the file now at the path
            os.close(fd)
            return None
        _write_owner(fd)
        return fd

    def _create(self) -> int | None:
        """Without ``flock``: create the lock file exclusively, taking over a stale one."""
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            try:
                owner = self.path.read_text(encoding="utf-8", errors="replace").strip()
            except OSError:
                return None
            if _gone(owner):
                with contextlib.suppress(OSError):
                    os.unlink(self.path)
                return None
            raise self._busy(owner + "; if no run is using it, delete the lock file") from None
        except OSError as exc:
            raise self._cannot(exc) from None
        _write_owner(fd)
        return fd

    def _busy(self, owner: str) -> StudyError:
        return StudyError(f"--out {self.out}: another emtraj design run is writing it "
                          f"({owner or 'owner unknown'}; lock {self.path}); wait for that run to "
                          "end, or choose another --out")

    def _cannot(self, exc: OSError) -> StudyError:
        return StudyError(f"--out {self.out}: cannot create the lock file {self.path} "
                          f"({exc.strerror or exc}); make its folder writable or choose another "
                          "--out")

    def release(self) -> None:
        """Remove the lock file and give the lock up (nothing when not held)."""
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        with contextlib.suppress(OSError):
            os.unlink(self.path)  # while still locked: no other run holds this file
        os.close(fd)

    def __enter__(self) -> OutputLock:
        """Take the lock (:meth:`acquire`)."""
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        """Give the lock up (:meth:`release`)."""
        self.release()


def _write_owner(fd: int) -> None:
    text = (f"pid {os.getpid()} on host {socket.gethostname()} since "
            f"{time.strftime('%Y-%m-%d %H:%M:%S')}\n")
    with contextlib.suppress(OSError):
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, text.encode("utf-8"))


def _read_owner(fd: int) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        return os.read(fd, 200).decode("utf-8", "replace").strip()
    except OSError:
        return ""


def _gone(owner: str) -> bool:
    """Whether the process a lock file names ran on this host and has ended."""
    words = owner.split()
    if len(words) < 5 or words[0] != "pid" or words[3] != "host" \
            or words[4] != socket.gethostname() or not words[1].isdigit():
        return False
    try:
        os.kill(int(words[1]), 0)
    except ProcessLookupError:
        return True
    except OSError:
        return False
    return False
