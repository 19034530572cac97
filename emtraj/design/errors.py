"""The design study's errors."""

from __future__ import annotations

from ..errors import EmtrajError


class StudyError(EmtrajError):
    """A design study that cannot run as asked: bad tasks, joints, candidates, --vary range,
    scheduler or output file, or an output another run is writing. The message names the file,
    flag or entry and what is expected. Exit status 2.
    """


class StudyIncompleteError(StudyError):
    """A study broken off by what runs it, not by its input: a worker process died (``kill
    -9``, the out-of-memory killer, a crash), or the Dask scheduler was lost mid-study. Every row
    finished before is in the output, whole and once, and the same command run again evaluates
    only the candidates without one (see :mod:`emtraj.design.output`).

    Exit status 1, as for a study without a feasible candidate: the input was valid (2 is for
    input to fix) and the study gave no answer; the one-line message says which of the two it
    is, how many rows the output keeps, and to run the command again.
    """

    exit_code = 1

    def __init__(self, message: str, *, written: int = 0, total: int = 0):
        """The message, the rows the output holds and the study's candidates."""
        super().__init__(message)
        self.written = written
        self.total = total
