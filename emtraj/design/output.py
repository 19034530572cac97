"""The study's output file: one CSV row per candidate, streamed as results arrive, resumable.

Line 1 is ``# emtraj design study fingerprint=<sha256> ...``; the fingerprint covers the robot
files, the tasks, the planning options and every candidate, so a rerun with the same output
skips the rows already written and a different study refuses to write into it. Rows are
appended and flushed one at a time (an interrupted run loses only the rows in flight; a row cut
short by a kill is dropped on resume), and the finished table is rewritten ranked, atomically.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Sequence
from pathlib import Path
from typing import IO

from ..support.files import atomic_write_text
from .errors import StudyError

MAGIC = "# emtraj design study"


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


def read_done(path: Path, fingerprint: str, columns: Sequence[str]) -> dict[str, dict[str, str]]:
    """The rows already in an output of this study, by candidate label; raises if the file is
    not an output of this study (it is then left untouched).
    """
    if not path.exists():
        return {}
    text = path.read_text(encoding="utf-8")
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
    return {row["candidate"]: row for row in reader}


def _field(line: str, name: str) -> str:
    for part in line.split():
        if part.startswith(name + "="):
            return part.split("=", 1)[1]
    return ""


class RowWriter:
    """Appends rows to the output, one flushed line each."""

    def __init__(self, path: Path, fingerprint: str, description: str,
                 columns: Sequence[str], done: dict[str, dict[str, str]]):
        """Open ``path`` for appending rows of ``columns`` after the rows already ``done``."""
        self.path = path
        self.columns = list(columns)
        # Rewrite what is kept (drops a row cut short), then append.
        atomic_write_text(path, header_line(fingerprint, description)
                          + _csv_text(self.columns, list(done.values())))
        self._file: IO[str] = path.open("a", encoding="utf-8", newline="")
        self._writer = csv.DictWriter(self._file, fieldnames=self.columns, lineterminator="\n")

    def write(self, row: dict[str, str]) -> None:
        """Append one row and flush it, so an interrupted study keeps it."""
        self._writer.writerow(row)
        self._file.flush()

    def close(self) -> None:
        """Close the output file."""
        self._file.close()


def _csv_text(columns: Sequence[str], rows: Sequence[dict[str, str]]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(columns), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow(row)
    return buffer.getvalue()


def write_ranked(path: Path, fingerprint: str, description: str, columns: Sequence[str],
                 rows: Sequence[dict[str, str]]) -> None:
    """The finished table, ranked, written atomically."""
    atomic_write_text(path, header_line(fingerprint, description) + _csv_text(columns, rows))
