"""A motor-sizing study: every candidate's drives, every task planned, ranked.

>>> robot = emtraj.load_robot("scara_irccyn")                                   # doctest: +SKIP
>>> study = Study(robot, tasks, candidates, objective="cycle_time")             # doctest: +SKIP
>>> result = study.run("study.csv", workers=2)                                  # doctest: +SKIP

Candidates run on a local process pool by default (one process per core), inline for
``workers=1``, or on any executor with ``submit`` (a ``concurrent.futures.Executor`` or a Dask
``distributed.Client``). Each worker builds its own Planners (see
:mod:`emtraj.design.evaluate`). Rows stream to the output as they complete (see
:mod:`emtraj.design.output`, which also locks the output against a second run). A few
candidates per worker are kept submitted ahead (:data:`IN_FLIGHT_PER_WORKER`), and each
result is dropped once its row is written, so the study's memory does not grow with its
candidates beyond the rows it ranks at the end (``benchmarks/benchmark_design_memory.py``).

Faults. A worker process that dies (``kill -9``, the out-of-memory killer, a crash in the
solver) breaks the local pool; a Dask scheduler that is stopped, killed or unreachable cancels
every candidate it holds. Either way the rows of every candidate already finished are written
(none lost, none twice), the in-flight ones are dropped, and :class:`StudyIncompleteError`
(exit status 1) says how many rows the output keeps and to run the same command again, which
evaluates only the others. A worker whose study process was killed outright ends itself
(:func:`_worker_setup`). A Dask worker that dies is Dask's to replace: its candidates run again
on another worker (the study waits while the cluster has none), and one that keeps killing its
workers ends the study the same way (Dask's ``KilledWorker``).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import hashlib
import json
import logging
import math
import multiprocessing
import os
import sys
import threading
import time
from collections.abc import Callable, Generator, Iterator, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from ..model.robot import Robot
from ..support.threads import POINT_THREADS_ENV
from .candidates import Candidate, chosen_joints
from .errors import StudyError, StudyIncompleteError
from .evaluate import WARM_STARTS, Evaluation, StudySpec, evaluate, motor_table_to_dict
from .output import OutputLock, RowWriter, check_writable, read_done, write_ranked
from .results import Objective, StudyResult, columns, from_text, rank, row_of, to_text
from .tasks import DesignTask, check_tasks

#: Seconds to wait for a Dask scheduler to answer.
SCHEDULER_TIMEOUT = 5.0

#: Seconds to wait for a Dask client to close (its scheduler may be gone).
CLOSE_TIMEOUT = 2.0

#: The Dask loggers silenced while a client closes.
DASK_CLOSE_LOGGERS = ("distributed.client", "distributed.utils", "distributed.core",
                      "distributed.comm")

#: Candidates kept submitted per worker (one running, the next ones queued).
IN_FLIGHT_PER_WORKER = 2

#: Candidates kept submitted at least, when the executor does not tell its workers.
MIN_IN_FLIGHT = 8

#: Seconds between a worker process's checks that the study's process is still there.
PARENT_POLL = 0.5


class Study:
    """Which drives (motor, gearhead, amplifier) on which joints give the best cycle."""

    def __init__(
        self,
        robot: Robot,
        tasks: Sequence[DesignTask],
        candidates: Sequence[Candidate],
        *,
        objective: Objective = "cycle_time",
        mu: float = 1.0,
        spline: str = "quintic",
        segments: int | Sequence[int] | None = 4,
        max_duration: float = 10.0,
        reuse: bool = True,
        warm_start: str = "nearest",
    ):
        """``objective`` is ``"cycle_time"`` (Σ w·T_f), ``"cost"`` (Σ w·J), ``"drive_mass"``,
        any output column, or a function of a row (smaller is better). ``max_duration`` [s]
        bounds each task's T_f (the NLP's bound, and the screening's). ``warm_start`` is
        ``"nearest"`` (each solve starts from the nearest solved neighbour's plan in parameter
        space, the default starts when it fails), ``"add"`` (that plan and the default starts)
        or ``"off"`` (:data:`~emtraj.design.evaluate.WARM_STARTS`).
        """
        robot.require_motors()
        check_tasks(tasks, robot)
        if not candidates:
            raise StudyError("the candidate set is empty: give a catalogue with matching "
                             "entries, --vary ranges, or candidates")
        labels = [c.label for c in candidates]
        if len(set(labels)) != len(labels):
            raise StudyError("candidate labels must be unique")
        joints = tuple(m.joint for m in candidates[0].motors)
        chosen_joints(robot, joints)
        for c in candidates:
            if tuple(m.joint for m in c.motors) != joints:
                raise StudyError(f"candidate '{c.label}' sizes other joints than the first")
        if warm_start not in WARM_STARTS:
            raise StudyError(f"warm_start {warm_start!r}: expected one of "
                             f"{', '.join(WARM_STARTS)}")
        if not 0.0 <= mu <= 1.0:
            raise StudyError(f"μ = {mu}: expected a value in [0, 1] (eq. 12)")
        if not 0.01 < max_duration < math.inf:
            raise StudyError(f"max_duration {max_duration}: expected a finite bound > 0.01 s")
        if not callable(objective) and objective not in ("cycle_time", "cost", "drive_mass") \
                and objective not in columns(joints, tasks):
            raise StudyError(f"objective {objective!r}: expected cycle_time, cost, drive_mass, "
                             "an output column or a function of a row")
        source = robot.source
        if Path(source).exists():
            source = str(Path(source).resolve())
        seg: int | tuple[int, ...] | None
        if segments is None or isinstance(segments, int):
            seg = segments
        else:
            seg = tuple(int(s) for s in segments)
        self.robot = robot
        self.tasks = tuple(tasks)
        self.candidates = tuple(candidates)
        self.joints = joints
        self.objective = objective
        self.spec = StudySpec(
            robot_source=source, motor_table=motor_table_to_dict(robot.require_motors()),
            joints=joints, tasks=self.tasks, mu=float(mu), spline=spline, segments=seg,
            max_duration=float(max_duration), reuse=reuse, warm_start=warm_start,
        )
        self.columns = columns(joints, self.tasks)

    @property
    def fingerprint(self) -> str:
        """SHA-256 of the robot files, tasks, options and candidates (not of reuse, warm starts
        or workers).
        """
        spec = asdict(self.spec)
        spec.pop("reuse")
        spec.pop("warm_start")
        spec.pop("robot_source")
        payload = {
            "robot": self.robot.fingerprint(), "spec": spec,
            "candidates": [asdict(c) for c in self.candidates],
        }
        text = json.dumps(payload, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()

    def run(
        self,
        out: str | Path | None = None,
        *,
        workers: int | None = None,
        executor: Any = None,
        scheduler: str | None = None,
        scheduler_timeout: float = SCHEDULER_TIMEOUT,
        progress: bool | None = None,
        stop_after: int | None = None,
        on_row: Callable[[dict[str, Any]], None] | None = None,
    ) -> StudyResult:
        """Evaluate every candidate not already in ``out`` and return the ranked result.

        ``workers`` processes (default: every core; 1 runs inline), or ``executor`` (anything
        with ``submit``), or a Dask scheduler at ``scheduler``. ``progress`` draws a bar on
        stderr (default: when stderr is a terminal). ``stop_after`` ends the run after that
        many new rows (to test resuming). ``on_row`` is called with each new row, as a resumed
        run reads it back, once it is written.

        ``out`` is locked for the run (:class:`~emtraj.design.output.OutputLock`: a second run
        into it raises :class:`StudyError`). A worker process that dies or a scheduler lost
        mid-study raises :class:`StudyIncompleteError` once every row finished before is
        written; the same call again resumes.
        """
        path = Path(out) if out is not None else None
        fingerprint = self.fingerprint
        description = f"robot={Path(self.spec.robot_source).name} candidates={len(self.candidates)}"
        done: dict[str, dict[str, str]] = {}
        lock = None
        if path is not None:
            check_writable(path)
            lock = OutputLock(path).acquire()
        client = writer = bar = None
        labels = {c.label for c in self.candidates}
        solved = 0
        try:
            if path is not None:
                done = read_done(path, fingerprint, self.columns, labels)
            client = _connect(scheduler, scheduler_timeout) if scheduler else None
            todo = [c for c in self.candidates if c.label not in done]
            rows = [from_text(r) for r in done.values()]
            if path is not None:
                writer = RowWriter(path, fingerprint, description, self.columns, done)
            bar = _Progress(len(self.candidates), len(rows), progress)
            evaluations = self._evaluations(todo, workers, executor or client)
            try:
                for candidate, evaluation in evaluations:
                    text = to_text(row_of(evaluation, candidate, self.joints, self.tasks))
                    row = from_text(text)  # as a resumed run reads it back
                    rows.append(row)
                    if writer is not None:
                        writer.write(text)
                    solved += 1
                    bar.step(evaluation.status)
                    if on_row is not None:
                        on_row(row)
                    if stop_after is not None and solved >= stop_after:
                        break
            except Exception as exc:
                cause = _fault(exc, scheduler if client is not None else None, executor)
                if cause is None:
                    raise
                raise self._incomplete(cause, exc, path, len(rows)) from exc
            finally:
                evaluations.close()  # stop_after: the pool's workers end here, not at exit
            ranked = rank(rows, self.objective)
            complete = len(ranked) == len(self.candidates)
            if writer is not None:
                writer.close()
            if path is not None and complete:
                write_ranked(path, fingerprint, description, self.columns,
                             [to_text(r) for r in ranked])
        finally:
            if bar is not None:
                bar.close()
            if writer is not None:
                writer.close()
            if client is not None:
                _close(client)
            if lock is not None:
                lock.release()
        return StudyResult(rows=tuple(ranked), joints=self.joints, tasks=self.tasks,
                           path=path, solved=solved)

    def _incomplete(self, cause: tuple[str, str], exc: BaseException, path: Path | None,
                    written: int) -> StudyIncompleteError:
        what, advice = cause
        total = len(self.candidates)
        if path is None:
            kept = (f"the {written} of {total} candidates evaluated are not kept (no output "
                    "file): give out= to make a study resumable")
        else:
            kept = (f"{written} of {total} rows are in --out {path}: {advice} to evaluate the "
                    f"other {total - written} candidates")
        return StudyIncompleteError(f"{what} ({_detail(exc)}); {kept}",
                                    written=written if path is not None else 0, total=total)

    def _evaluations(self, todo: list[Candidate], workers: int | None,
                     executor: Any) -> Generator[tuple[Candidate, Evaluation], None, None]:
        if not todo:
            return
        if executor is not None:
            yield from _stream(executor, self.spec, todo, _window(executor))
            return
        count = workers if workers is not None else (os.cpu_count() or 1)
        if count < 1:
            raise StudyError(f"--workers {count}: expected at least 1")
        if count == 1:
            for candidate in todo:
                yield candidate, evaluate(self.spec, candidate)
            return
        context = multiprocessing.get_context("spawn")
        count = min(count, len(todo))
        with cf.ProcessPoolExecutor(max_workers=count, mp_context=context,
                                    initializer=_worker_setup,
                                    initargs=(os.getpid(),)) as pool:
            try:
                yield from _stream(pool, self.spec, todo, IN_FLIGHT_PER_WORKER * count)
            except BaseException:
                pool.shutdown(wait=False, cancel_futures=True)
                raise


def _worker_setup(parent: int | None = None) -> None:
    """A worker process's set-up: its per-point derivatives on one thread (the workers fill
    the cores already; ``$EMTRAJ_POINT_THREADS`` set by the user stands). Given the study's
    process id ``parent``, the worker ends itself within a second of its current solve once
    that process is gone (killed with ``kill -9``, which leaves no one to stop the pool).
    """
    os.environ.setdefault(POINT_THREADS_ENV, "1")
    if parent is not None:
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                         name="emtraj-parent-watch").start()


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(PARENT_POLL)
    os._exit(1)


def _window(executor: Any) -> int:
    """Candidates kept submitted ahead on ``executor``: a few per worker (a Dask client's
    threads, a pool's workers), at least :data:`MIN_IN_FLIGHT`.
    """
    count = 0
    with contextlib.suppress(Exception):
        if callable(getattr(executor, "nthreads", None)):
            count = int(sum(executor.nthreads().values()))
        else:
            count = int(getattr(executor, "_max_workers", 0) or 0)
    return max(IN_FLIGHT_PER_WORKER * count, MIN_IN_FLIGHT)


def _stream(executor: Any, spec: StudySpec, todo: Sequence[Candidate],
            window: int) -> Iterator[tuple[Candidate, Evaluation]]:
    """Keep up to ``window`` candidates submitted and yield results as they complete (the
    futures are dropped as they are yielded: memory stays flat however many candidates). When
    a candidate fails (its worker died, the scheduler was lost), nothing more is submitted,
    every other one submitted is waited for and yielded if it finished (a broken pool or a lost
    scheduler fails them all at once), then the first exception is raised.
    """
    queue = iter(todo)
    pending: dict[Any, Candidate] = {}
    failure: BaseException | None = None
    wait = _waiter(executor)

    def top_up() -> None:
        nonlocal failure
        while failure is None and len(pending) < window:
            candidate = next(queue, None)
            if candidate is None:
                return
            try:
                pending[executor.submit(evaluate, spec, candidate)] = candidate
            except Exception as exc:  # a broken pool, a lost scheduler
                failure = exc

    top_up()
    while pending:
        try:
            finished = wait(pending)
        except Exception as exc:  # Dask's wait raises when one of them was cancelled
            failure = failure or exc
            finished = [f for f in pending if _done(f)]
            if not finished:  # the executor itself failed: nothing more to wait for
                break
        for future in finished:
            candidate = pending.pop(future)
            try:
                evaluation = future.result()
            except Exception as exc:
                failure = failure or exc
                continue
            yield candidate, evaluation
        top_up()
    if failure is not None:
        for future in pending:
            with contextlib.suppress(Exception):
                future.cancel()
        raise failure


def _done(future: Any) -> bool:
    try:
        return bool(future.done())
    except Exception:
        return False


def _waiter(executor: Any) -> Callable[[dict[Any, Candidate]], list[Any]]:
    """How to wait for the first of the pending futures to finish."""
    if isinstance(executor, cf.Executor):
        def wait_futures(pending: dict[Any, Candidate]) -> list[Any]:
            return list(cf.wait(list(pending), return_when=cf.FIRST_COMPLETED).done)
        return wait_futures
    if "distributed" in sys.modules and callable(getattr(executor, "nthreads", None)):
        import distributed

        def wait_dask(pending: dict[Any, Candidate]) -> list[Any]:
            with executor.as_current():  # the client is not Dask's default one
                done = distributed.wait(list(pending), return_when="FIRST_COMPLETED").done
            return list(done)
        return wait_dask

    def wait_in_order(pending: dict[Any, Candidate]) -> list[Any]:
        # an executor-like object with its own futures: the oldest, waited for by result()
        return [next(iter(pending))]
    return wait_in_order


def _fault(exc: BaseException, scheduler: str | None,
           executor: Any) -> tuple[str, str] | None:
    """What broke the study off and what to do, for its message, when ``exc`` comes from what
    runs the candidates (a worker that died, a scheduler lost); None for any other exception.
    """
    dask = sys.modules.get("distributed.scheduler")
    if dask is not None and isinstance(exc, getattr(dask, "KilledWorker", ())):
        return ("the Dask workers running one candidate died one after another (the "
                "scheduler gave it up)", "check the workers' memory and logs, then run the same "
                "command again")
    if isinstance(exc, cf.BrokenExecutor):
        return ("a worker process died mid-study (killed by a signal, e.g. kill -9 or the "
                "out-of-memory killer, or crashed)", "run the same command again (with fewer "
                "--workers if memory ran out)")
    if isinstance(exc, (cf.CancelledError, OSError)):
        if scheduler is not None:
            return (f"--scheduler {scheduler}: the Dask scheduler was lost mid-study (stopped, "
                    "killed or unreachable)", "start the scheduler again (or leave --scheduler "
                    "out to run on this machine) and run the same command again")
        if executor is not None:
            return ("the executor lost or cancelled a candidate mid-study",
                    "run the same call again")
    return None


def _detail(exc: BaseException) -> str:
    """The exception's gist on one line: Dask's cancellation reasons, else its first line."""
    reasons = [getattr(exc, "reason", None)]
    reasons += [getattr(g, "reason", None) for g in getattr(exc, "error_groups", ())]
    known = sorted({r for r in reasons if r})
    text = ("cancelled: " + ", ".join(known)) if known else (str(exc).strip().splitlines()
                                                            or [""])[0]
    text = " ".join(text.split())
    return f"{type(exc).__name__}: {text[:160]}" if text else type(exc).__name__


def _close(client: Any) -> None:
    """Close a Dask client without waiting long for a scheduler that is gone, and without
    the traceback Dask logs when it stops trying to reconnect to one.
    """
    quiet = [logging.getLogger(name) for name in DASK_CLOSE_LOGGERS]
    before = [logger.disabled for logger in quiet]
    for logger in quiet:
        logger.disabled = True
    try:
        with contextlib.suppress(Exception):
            client.close(timeout=CLOSE_TIMEOUT)
    finally:
        for logger, disabled in zip(quiet, before, strict=True):
            logger.disabled = disabled


def _connect(address: str, timeout: float):
    """A Dask client for ``address``; a StudyError within ``timeout`` s if none answers."""
    try:
        import distributed
    except ImportError:
        raise StudyError("--scheduler needs Dask: pip install 'dask[distributed]' (or "
                         "emtraj[design])") from None
    try:
        return distributed.Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise StudyError(f"--scheduler {address}: no Dask scheduler answered within {timeout:g} "
                         f"s ({type(exc).__name__}: {exc}); check the address (e.g. "
                         "tcp://host:8786) and that the scheduler is running") from None


class _Progress:
    """A one-line progress bar on stderr, only for a terminal."""

    def __init__(self, total: int, done: int, enabled: bool | None):
        self.total, self.done = total, done
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.counts: dict[str, int] = {}
        self.started = time.perf_counter()
        self._draw()

    def step(self, status: str) -> None:
        self.done += 1
        self.counts[status] = self.counts.get(status, 0) + 1
        self._draw()

    def _draw(self) -> None:
        if not self.enabled:
            return
        width = 30
        filled = int(width * self.done / max(self.total, 1))
        tally = " ".join(f"{k} {v}" for k, v in sorted(self.counts.items()))
        elapsed = time.perf_counter() - self.started
        sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total}"
                         f" {tally} {elapsed:.0f} s ")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()

