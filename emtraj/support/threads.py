"""How many threads the BLAS under IPOPT's linear solver runs (CasADi's bundled OpenBLAS).

IPOPT factorises its KKT systems with MUMPS, which calls the OpenBLAS that the CasADi wheel
bundles (``libcasadi-tp-openblas``); by default that BLAS starts one thread per core. The KKT
blocks of emtraj's NLPs are small, so the threads mostly wait on each other: a second thread
barely shortens a run on an idle machine, costs nearly twice the CPU, and makes the run about
three times slower beside a busy process (a test run, a second plan, a design study's other
worker; ``benchmarks/benchmark_pointwise.py``, measured in ``docs/benchmarks.md``). emtraj
therefore sets that BLAS to :data:`DEFAULT_THREADS` thread before it builds its first solver;
``$EMTRAJ_BLAS_THREADS`` sets another count. The setting holds for the whole process (every
CasADi solver in it shares that library); NumPy's own BLAS is not touched.

The per-point derivatives (:mod:`emtraj.transcription.pointwise` and
:mod:`~emtraj.transcription.structured`: one compiled function evaluated at every grid point)
are another matter: the points are independent, IPOPT waits for them, and MUMPS does not run
meanwhile, so :func:`point_map` spreads them over :func:`point_threads` threads (CasADi's
``"thread"`` map: each thread a contiguous share of the points, joined before IPOPT goes on;
the same arithmetic per point, so the same iterates as one thread), unless they are too little
work (:data:`MIN_THREADED_NONZEROS`). On two cores that nearly halves a large Hessian's time,
and costs little beside a busy process (the same benchmark). A design study's worker processes
take one each (:mod:`emtraj.design.study`), as they fill the cores already.
"""

from __future__ import annotations

import ctypes
import logging
import os
from pathlib import Path

import casadi as ca

_log = logging.getLogger(__name__)

#: The environment variable that sets the thread count (a positive integer).
THREADS_ENV = "EMTRAJ_BLAS_THREADS"

#: The thread count without ``$EMTRAJ_BLAS_THREADS``.
DEFAULT_THREADS = 1

#: The BLAS the CasADi wheel bundles for MUMPS.
BUNDLED_BLAS = "libcasadi-tp-openblas.so.0"

#: The environment variable that sets how many threads evaluate the per-point derivatives.
POINT_THREADS_ENV = "EMTRAJ_POINT_THREADS"

#: Without ``$EMTRAJ_POINT_THREADS``: one per usable core, at most this many (measured on 2).
MAX_POINT_THREADS = 4

#: A map whose outputs hold fewer non-zeros than this over all its points runs serially: the
#: threads' start-up outweighs the work (a 2-joint arm's Hessian is slower on two threads than
#: on one: ``docs/benchmarks.md``).
MIN_THREADED_NONZEROS = 50_000

_done = False


def limit_solver_threads() -> None:
    """Set CasADi's bundled OpenBLAS to ``$EMTRAJ_BLAS_THREADS`` (default
    :data:`DEFAULT_THREADS`) threads, once per process; nothing when that library is not there
    (another CasADi build) or the variable is not a positive integer (a warning says so).
    """
    global _done
    if _done:
        return
    _done = True
    text = os.environ.get(THREADS_ENV, "").strip()
    try:
        threads = int(text) if text else DEFAULT_THREADS
        if threads < 1:
            raise ValueError
    except ValueError:
        _log.warning("%s=%r is not a positive integer: the BLAS keeps its own thread count",
                     THREADS_ENV, text)
        return
    library = Path(ca.__file__).parent / BUNDLED_BLAS
    if not library.is_file():
        return
    try:
        ctypes.CDLL(str(library)).openblas_set_num_threads(threads)
    except (OSError, AttributeError) as exc:
        _log.info("could not set the BLAS thread count (%s)", exc)


def blas_threads() -> int | None:
    """The thread count of CasADi's bundled OpenBLAS (None when it is not there)."""
    library = Path(ca.__file__).parent / BUNDLED_BLAS
    if not library.is_file():
        return None
    return int(ctypes.CDLL(str(library)).openblas_get_num_threads())


def point_threads() -> int:
    """How many threads :func:`point_map` uses: ``$EMTRAJ_POINT_THREADS`` (a positive integer),
    else one per core this process may run on, at most :data:`MAX_POINT_THREADS`.
    """
    text = os.environ.get(POINT_THREADS_ENV, "").strip()
    if text:
        try:
            threads = int(text)
            if threads >= 1:
                return threads
        except ValueError:
            pass
        _log.warning("%s=%r is not a positive integer: using one thread per core",
                     POINT_THREADS_ENV, text)
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    return max(1, min(cores, MAX_POINT_THREADS))


def point_map(function: ca.Function, points: int) -> ca.Function:
    """``function`` mapped over ``points`` grid points (its inputs and outputs side by side),
    evaluated by :func:`point_threads` threads (serially when that is 1, or when the map
    writes fewer than :data:`MIN_THREADED_NONZEROS` non-zeros).
    """
    threads = min(point_threads(), points)
    work = points * sum(function.nnz_out(i) for i in range(function.n_out()))
    if threads > 1 and work >= MIN_THREADED_NONZEROS:
        return function.map(points, "thread", threads)
    return function.map(points, "serial")
