"""A motor-sizing study: every candidate's drives, every task planned, ranked.

>>> robot = emtraj.load_robot("scara_irccyn")                                   # doctest: +SKIP
>>> study = Study(robot, tasks, candidates, objective="cycle_time")             # doctest: +SKIP
>>> result = study.run("study.csv", workers=2)                                  # doctest: +SKIP

Candidates run on a local process pool by default (one process per core), inline for
``workers=1``, or on any executor with ``submit`` (a ``concurrent.futures.Executor`` or a Dask
``distributed.Client``). Each worker builds its own Planners (see
:mod:`emtraj.design.evaluate`). Rows stream to the output as they complete (see
:mod:`emtraj.design.output`).
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import json
import math
import multiprocessing
import os
import sys
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from ..model.robot import Robot
from ..support.threads import POINT_THREADS_ENV
from .candidates import Candidate, chosen_joints
from .errors import StudyError
from .evaluate import WARM_STARTS, Evaluation, StudySpec, evaluate, motor_table_to_dict
from .output import RowWriter, check_writable, read_done, write_ranked
from .results import Objective, StudyResult, columns, from_text, rank, row_of, to_text
from .tasks import DesignTask, check_tasks

#: Seconds to wait for a Dask scheduler to answer.
SCHEDULER_TIMEOUT = 5.0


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
    ) -> StudyResult:
        """Evaluate every candidate not already in ``out`` and return the ranked result.

        ``workers`` processes (default: every core; 1 runs inline), or ``executor`` (anything
        with ``submit``), or a Dask scheduler at ``scheduler``. ``progress`` draws a bar on
        stderr (default: when stderr is a terminal). ``stop_after`` ends the run after that
        many new rows (to test resuming).
        """
        path = Path(out) if out is not None else None
        fingerprint = self.fingerprint
        description = f"robot={Path(self.spec.robot_source).name} candidates={len(self.candidates)}"
        done: dict[str, dict[str, str]] = {}
        if path is not None:
            check_writable(path)
            done = read_done(path, fingerprint, self.columns)
        client = _connect(scheduler, scheduler_timeout) if scheduler else None
        todo = [c for c in self.candidates if c.label not in done]
        rows = [from_text(r) for r in done.values() if r["candidate"] in
                {c.label for c in self.candidates}]
        writer = (RowWriter(path, fingerprint, description, self.columns, done)
                  if path is not None else None)
        bar = _Progress(len(self.candidates), len(done), progress)
        solved = 0
        try:
            for candidate, evaluation in self._evaluations(todo, workers, executor or client):
                text = to_text(row_of(evaluation, candidate, self.joints, self.tasks))
                rows.append(from_text(text))  # as a resumed run reads it back
                if writer is not None:
                    writer.write(text)
                solved += 1
                bar.step(evaluation.status)
                if stop_after is not None and solved >= stop_after:
                    break
        finally:
            bar.close()
            if writer is not None:
                writer.close()
            if client is not None:
                client.close()
        ranked = rank(rows, self.objective)
        complete = len(ranked) == len(self.candidates)
        if path is not None and complete:
            write_ranked(path, fingerprint, description, self.columns,
                         [to_text(r) for r in ranked])
        return StudyResult(rows=tuple(ranked), joints=self.joints, tasks=self.tasks,
                           path=path, solved=solved)

    def _evaluations(self, todo: list[Candidate], workers: int | None,
                     executor: Any) -> Iterator[tuple[Candidate, Evaluation]]:
        if not todo:
            return
        if executor is not None:
            yield from _stream(executor, self.spec, todo)
            return
        count = workers if workers is not None else (os.cpu_count() or 1)
        if count < 1:
            raise StudyError(f"--workers {count}: expected at least 1")
        if count == 1:
            for candidate in todo:
                yield candidate, evaluate(self.spec, candidate)
            return
        context = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=min(count, len(todo)), mp_context=context,
                                    initializer=_worker_setup) as pool:
            try:
                yield from _stream(pool, self.spec, todo)
            except BaseException:
                pool.shutdown(wait=False, cancel_futures=True)
                raise


def _worker_setup() -> None:
    """A worker process's set-up: its per-point derivatives on one thread (the workers fill
    the cores already; ``$EMTRAJ_POINT_THREADS`` set by the user stands).
    """
    os.environ.setdefault(POINT_THREADS_ENV, "1")


def _stream(executor: Any, spec: StudySpec,
            todo: Sequence[Candidate]) -> Iterator[tuple[Candidate, Evaluation]]:
    """Submit every candidate and yield results as they complete."""
    futures = {executor.submit(evaluate, spec, c): c for c in todo}
    for future in _as_completed(futures):
        yield futures[future], future.result()


def _as_completed(futures: Iterable[Any]) -> Iterator[Any]:
    items = list(futures)
    if all(isinstance(f, cf.Future) for f in items):
        yield from cf.as_completed(items)
        return
    try:
        import distributed
    except ImportError:  # an executor-like object with its own futures: wait in order
        yield from items
        return
    client = getattr(items[0], "client", None)
    yield from distributed.as_completed(items, loop=getattr(client, "loop", None))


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

