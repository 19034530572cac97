"""How much memory a request needs, estimated before it is made, and refused when too much.

Two requests grow without bound with one number a user types: the NLP with ``--segments`` (its
constraint Jacobian is dense in the control points, so its size grows as the square of the number
of segments) and the samples of the CSV with ``--rate`` and the transfer time (which a solution
file states). Unchecked, the one ends in an allocation failure after a long build, the other asks
for far more memory than the machine has (``docs/guarantees.md``). Each is estimated here from its
sizes, and refused with a message that says how much memory the request needs, how much is allowed,
and what to ask for instead.

The allowance is ``$EMTRAJ_MEMORY_LIMIT`` [bytes] when set, else :data:`MEMORY_FRACTION` of the
machine's physical memory.
"""

from __future__ import annotations

import math
import os

from ..errors import TaskError

#: The share of the physical memory one request may use.
MEMORY_FRACTION = 0.5

#: The bytes per entry of the NLP's constraint Jacobian (rows x variables) while it is built and
#: solved with IPOPT (CasADi graphs of the Jacobian and the Hessian, IPOPT's copies, MUMPS's
#: factors), with a margin over what a 6-joint arm's NLP measured (``docs/guarantees.md``).
NLP_BYTES_PER_JACOBIAN_ENTRY = 120

#: The memory of the libraries and of the robot's model before any NLP is built [bytes].
NLP_BASE_BYTES = 200 * 1024**2

#: The bytes per sample and per joint of :meth:`~emtraj.Solution.sample` and the CSV export:
#: nine float arrays of the signals, the spline's four derivatives, the CasADi map's outputs, the
#: CSV table and its text (about 20 characters a value).
SAMPLE_BYTES_PER_JOINT = 8 * (9 + 4 + 4 + 6) + 20 * 6

#: The bytes per sample, whatever the number of joints (the time column, twice).
SAMPLE_BYTES_FIXED = 8 * 2 + 20


def memory_limit() -> int:
    """The bytes one request may use: ``$EMTRAJ_MEMORY_LIMIT``, else a share of the RAM."""
    given = os.environ.get("EMTRAJ_MEMORY_LIMIT", "").strip()
    if given:
        if given.isdigit() and int(given) > 0:
            return int(given)
        raise TaskError(f"EMTRAJ_MEMORY_LIMIT={given!r}: expected a number of bytes > 0")
    try:
        physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError):
        physical = 8 * 1024**3
    return int(MEMORY_FRACTION * physical)


def gib(n_bytes: float) -> str:
    """A byte count for people: '1.46 TiB', '3.2 GiB', '250 MiB'."""
    for unit, size in (("TiB", 1024**4), ("GiB", 1024**3), ("MiB", 1024**2)):
        if n_bytes >= size:
            return f"{n_bytes / size:.3g} {unit}"
    return f"{n_bytes / 1024:.3g} KiB"


def nlp_bytes(constraint_rows: int, variables: int) -> int:
    """The estimated peak memory [bytes] of building and solving an NLP with this many
    constraint rows and variables (its Jacobian is dense in the variables).
    """
    return int(NLP_BASE_BYTES + NLP_BYTES_PER_JACOBIAN_ENTRY * constraint_rows * variables)


def check_nlp(constraint_rows: int, variables: int, what: str, smaller: str) -> None:
    """Refuse an NLP whose estimate exceeds :func:`memory_limit`; ``what`` names the request
    (``"--segments 1000"``), ``smaller`` says what to ask for instead.
    """
    need, limit = nlp_bytes(constraint_rows, variables), memory_limit()
    if need > limit:
        raise TaskError(
            f"{what}: the NLP would have {constraint_rows} constraint rows and {variables} "
            f"variables and needs about {gib(need)} of memory, more than the {gib(limit)} "
            f"allowed (EMTRAJ_MEMORY_LIMIT, default half the RAM); {smaller}"
        )


def sample_count(duration: float, rate_hz: float) -> int:
    """The number of samples :meth:`~emtraj.Solution.sample` makes over ``duration`` [s] at
    ``rate_hz`` [Hz] (one at every period, and one at T_f).
    """
    product = duration * rate_hz
    return int(math.floor(product + 1e-9)) + 2 if math.isfinite(product) else -1


def sample_bytes(n_samples: int, n_joints: int) -> int:
    """The estimated memory [bytes] of sampling a trajectory and writing it as CSV."""
    return n_samples * (SAMPLE_BYTES_FIXED + SAMPLE_BYTES_PER_JOINT * n_joints)


def check_samples(duration: float, rate_hz: float, n_joints: int, what: str) -> None:
    """Refuse sampling ``duration`` [s] at ``rate_hz`` [Hz] when its estimate exceeds
    :func:`memory_limit`; ``what`` names the request (``"--rate 1e5"``).
    """
    count = sample_count(duration, rate_hz)
    limit = memory_limit()
    need = sample_bytes(count, n_joints) if count >= 0 else math.inf
    if need > limit:
        most = max(int(limit / sample_bytes(1, n_joints)), 1)
        raise TaskError(
            f"{what}: {duration:g} s sampled at {rate_hz:g} Hz is {count} samples of "
            f"{n_joints} joints and needs about {gib(need)} of memory, more than the "
            f"{gib(limit)} allowed (EMTRAJ_MEMORY_LIMIT, default half the RAM); ask for at most "
            f"{most} samples (a lower rate)"
        )
