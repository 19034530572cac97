"""Faults in a design study, really caused: a pool worker and the study's own process killed with
SIGKILL mid-study, a Dask scheduler (a subprocess on 127.0.0.1) killed mid-study, two runs into
one output file, a stale lock, and output files that are not what a run leaves. After each, the
output holds every finished row once and whole, and the same command run again completes it.

The studies are small and cheap but real: the SCARA's task 3 of Table 2 with a two-segment
quintic (a few tenths of a second a plan), 16 gear-ratio candidates; the in-process checks use
candidates the screening rejects (no solve at all).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from emtraj.cli import main
from emtraj.design import Candidate, DesignTask, Study, StudyError
from emtraj.design.errors import StudyIncompleteError
from emtraj.design.output import MAGIC, OutputLock, lock_path
from emtraj.model.robot import load_robot
from emtraj.planning.paper import TASKS

ROOT = Path(__file__).resolve().parent.parent
SCARA_DIR = ROOT / "robots" / "scara_irccyn"
#: 4 x 4 gear ratios: 16 candidates, one NLP per worker.
VARY = "gear_ratio=1:1.5:4"
CANDIDATES = 16
#: The longest a subprocess may take before the test gives up on it [s].
PATIENCE = 90.0

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="finds and kills processes through /proc")


@pytest.fixture
def tasks(tmp_path):
    path = tmp_path / "task3.toml"
    path.write_text('[tasks.task3]\nstart = [0.0, "30deg"]\ngoal = ["45deg", 0.0]\n')
    return path


def design_args(tasks: Path, out: Path, *extra: str) -> list[str]:
    return ["design", str(SCARA_DIR), "--tasks", str(tasks), "--segments", "2", "--vary", VARY,
            "--out", str(out), "--quiet", *extra]


def start(args: list[str]) -> subprocess.Popen:
    """``emtraj ARGS`` in its own process."""
    return subprocess.Popen([sys.executable, "-m", "emtraj.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def rows_of(out: Path) -> list[dict[str, str]]:
    """The output's rows, checked whole: the fingerprint line, the columns, complete rows with
    a status, each candidate once, and nothing cut short at the end."""
    text = out.read_text(encoding="utf-8")
    assert text.startswith(MAGIC) and text.endswith("\n"), text[-200:]
    reader = csv.DictReader(io.StringIO(text.partition("\n")[2]))
    rows = list(reader)
    for row in rows:
        assert None not in row and None not in row.values(), row
        assert row["status"] in ("feasible", "infeasible", "rejected", "error"), row
    labels = [r["candidate"] for r in rows]
    assert len(set(labels)) == len(labels), "a candidate written twice"
    return rows


def complete_rows(out: Path) -> int:
    """Rows written so far (a line cut short not counted)."""
    try:
        text = out.read_text(encoding="utf-8")
    except FileNotFoundError:
        return 0
    return max(text.count("\n") - 2, 0)


def wait_for_rows(out: Path, count: int, process: subprocess.Popen) -> int:
    deadline = time.monotonic() + PATIENCE
    while (done := complete_rows(out)) < count:
        if process.poll() is not None:
            pytest.fail(f"the run ended (status {process.returncode}) before {count} rows: "
                        f"{process.stderr.read() if process.stderr else ''}")
        if time.monotonic() > deadline:
            process.kill()
            pytest.fail(f"no {count} rows within {PATIENCE:g} s")
        time.sleep(0.02)
    return done


def children(pid: int) -> dict[int, str]:
    """The processes whose parent is ``pid``, with their command lines."""
    found = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text(errors="replace")
            command = Path(f"/proc/{entry}/cmdline").read_bytes().replace(b"\0", b" ")
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
            found[int(entry)] = command.decode(errors="replace")
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


def finish(process: subprocess.Popen) -> tuple[int, list[str]]:
    """Wait for a run; its status and its stderr lines."""
    try:
        _, err = process.communicate(timeout=PATIENCE)
    except subprocess.TimeoutExpired:
        process.kill()
        process.communicate()
        pytest.fail(f"the run did not end within {PATIENCE:g} s")
    return process.returncode, err.strip().splitlines()


def rerun_completes(capsys, tasks: Path, out: Path, before: list[dict[str, str]]) -> None:
    """The same command, run again here on one worker, evaluates only the missing candidates
    and leaves the whole study: every candidate once, ranked, the earlier rows unchanged."""
    code = main(design_args(tasks, out, "--workers", "1"))
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert f"{CANDIDATES - len(before)} evaluated now" in captured.out, captured.out
    final = rows_of(out)
    assert len(final) == CANDIDATES
    assert [r["rank"] for r in final] == [str(i) for i in range(1, CANDIDATES + 1)]
    by_label = {r["candidate"]: r for r in final}
    for row in before:  # resumed, not recomputed
        kept = by_label[row["candidate"]]
        assert {k: v for k, v in kept.items() if k not in ("rank", "objective")} == \
            {k: v for k, v in row.items() if k not in ("rank", "objective")}
    assert not lock_path(out).exists()


# -- processes killed mid-study ------------------------------------------------------------------


def test_a_pool_worker_killed_mid_study_keeps_every_finished_row(tmp_path, tasks, capsys):
    out = tmp_path / "study.csv"
    run = start(design_args(tasks, out, "--workers", "2"))
    try:
        wait_for_rows(out, 2, run)
        workers = [pid for pid, command in children(run.pid).items() if "spawn_main" in command]
        assert len(workers) == 2, children(run.pid)
        seen = rows_of_prefix(out)
        os.kill(workers[0], signal.SIGKILL)
        code, err = finish(run)
    finally:
        if run.poll() is None:
            run.kill()
    assert code == 1 and len(err) == 1, err
    assert err[0].startswith("emtraj: error: a worker process died mid-study"), err
    assert f"--out {out}" in err[0] and "run the same command again" in err[0], err
    after = rows_of(out)
    assert len(seen) <= len(after) < CANDIDATES, (len(seen), len(after))
    assert after[: len(seen)] == seen  # finished rows: kept as written
    assert f"{len(after)} of {CANDIDATES} rows" in err[0]
    assert not lock_path(out).exists()
    deadline = time.monotonic() + 10
    while any(alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(alive(pid) for pid in workers)
    rerun_completes(capsys, tasks, out, after)


def rows_of_prefix(out: Path) -> list[dict[str, str]]:
    """The complete rows of an output still being written."""
    text = out.read_text(encoding="utf-8")
    return list(csv.DictReader(io.StringIO(text[: text.rfind("\n") + 1].partition("\n")[2])))


def test_the_study_process_killed_leaves_whole_rows_and_a_lock_the_rerun_takes_over(
        tmp_path, tasks, capsys):
    out = tmp_path / "study.csv"
    run = start(design_args(tasks, out, "--workers", "2"))
    try:
        wait_for_rows(out, 2, run)
        workers = [pid for pid, command in children(run.pid).items() if "spawn_main" in command]
        run.send_signal(signal.SIGKILL)
        run.communicate(timeout=PATIENCE)
    finally:
        if run.poll() is None:
            run.kill()
    after = rows_of(out)  # every row whole: each is one write of one line
    assert 2 <= len(after) < CANDIDATES
    lock = lock_path(out)
    assert lock.exists() and f"pid {run.pid} " in lock.read_text()  # stale: nobody holds it
    # the workers notice their study is gone and end themselves (none is left solving)
    deadline = time.monotonic() + 15
    while any(alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert workers and not any(alive(pid) for pid in workers)
    with out.open("a") as f:  # as if the kill had cut a row short
        f.write(after[0]["rank"] + ',"' + after[0]["candidate"] + '",feas')
    rerun_completes(capsys, tasks, out, after)


# -- a Dask scheduler lost mid-study -------------------------------------------------------------


def test_a_dask_scheduler_killed_mid_study_ends_with_one_line_and_a_resumable_file(
        tmp_path, tasks, capsys):
    pytest.importorskip("distributed")
    scheduler_file = tmp_path / "scheduler.json"
    local = ["--dashboard-address", "127.0.0.1:0"]
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    scheduler = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
         "--port", "0", "--scheduler-file", str(scheduler_file), *local], **quiet)
    worker = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_worker", "--scheduler-file",
         str(scheduler_file), "--host", "127.0.0.1", "--nthreads", "1", "--no-nanny",
         "--death-timeout", "10", *local], **quiet)
    run = None
    try:
        deadline = time.monotonic() + PATIENCE
        while not scheduler_file.exists() or not scheduler_file.read_text().strip():
            assert scheduler.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        out = tmp_path / "study.csv"
        run = start(design_args(tasks, out, "--scheduler", address))
        wait_for_rows(out, 2, run)
        scheduler.send_signal(signal.SIGKILL)
        started = time.monotonic()
        code, err = finish(run)
        assert time.monotonic() - started < 15
    finally:
        for process in (run, worker, scheduler):
            if process is not None and process.poll() is None:
                process.kill()
                process.wait()
    assert code == 1 and len(err) == 1, err
    assert err[0].startswith(f"emtraj: error: --scheduler {address}: the Dask scheduler was "
                             "lost mid-study"), err
    assert f"--out {out}" in err[0] and "run the same command again" in err[0], err
    after = rows_of(out)
    assert 2 <= len(after) < CANDIDATES
    assert f"{len(after)} of {CANDIDATES} rows" in err[0]
    assert not lock_path(out).exists()
    rerun_completes(capsys, tasks, out, after)


# -- two runs, one output ------------------------------------------------------------------------


def test_a_second_run_into_the_same_output_refuses_and_the_first_completes(
        tmp_path, tasks, capsys):
    out = tmp_path / "study.csv"
    first = start(design_args(tasks, out, "--workers", "1"))
    try:
        wait_for_rows(out, 1, first)
        written = complete_rows(out)
        for extra in ((), ("--workers", "2"), ("--mu", "0.5")):  # the same study, or another
            code = main(design_args(tasks, out, *extra))
            err = capsys.readouterr().err.strip().splitlines()
            assert code == 2 and len(err) == 1, err
            assert "another emtraj design run is writing it" in err[0], err
            assert f"pid {first.pid} " in err[0] and str(lock_path(out)) in err[0], err
            assert complete_rows(out) >= written  # nothing rewritten underneath the first run
        code, err = finish(first)
    finally:
        if first.poll() is None:
            first.kill()
    assert code == 0, err
    rows = rows_of(out)  # never interleaved: every candidate once, ranked
    assert len(rows) == CANDIDATES
    assert [r["rank"] for r in rows] == [str(i) for i in range(1, CANDIDATES + 1)]
    assert not lock_path(out).exists()


# -- in-process: the lock and hostile output files ----------------------------------------------


@pytest.fixture(scope="module")
def rejected():
    """A study the screening rejects whole (joint 1 too slow): no solve, instant."""
    robot = load_robot(SCARA_DIR)
    table = robot.motors
    candidates = [Candidate(f"slow {i}", (dataclasses.replace(table["joint1"],
                                                              max_motor_speed=0.01 * (i + 1)),
                                          table["joint2"]))
                  for i in range(4)]
    return Study(robot, (DesignTask("task3", *TASKS[3]),), candidates, segments=2)


def test_a_stale_lock_is_taken_over_and_a_held_one_refuses(rejected, tmp_path):
    out = tmp_path / "study.csv"
    lock = lock_path(out)
    lock.write_text("pid 999999999 on host elsewhere since 2000-01-01 00:00:00\n")
    result = rejected.run(out, workers=1)
    assert len(result.rows) == 4 and all(r["status"] == "rejected" for r in result.rows)
    assert not lock.exists()
    before = out.read_bytes()
    with OutputLock(out) as held:
        assert held.held and f"pid {os.getpid()} " in lock.read_text()
        with pytest.raises(StudyError, match="another emtraj design run is writing it"):
            rejected.run(out, workers=1)
        link = tmp_path / "link.csv"  # another spelling of the same file: the same lock
        link.symlink_to(out)
        with pytest.raises(StudyError, match="another emtraj design run is writing it"):
            rejected.run(link, workers=1)
    assert out.read_bytes() == before and not lock.exists()


def test_an_interrupted_run_releases_the_lock(rejected, tmp_path):
    out = tmp_path / "study.csv"

    def interrupt(row):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        rejected.run(out, workers=1, on_row=interrupt)
    assert len(rows_of(out)) == 1 and not lock_path(out).exists()
    assert rejected.run(out, workers=1).solved == 3


def test_hostile_output_files_are_refused_untouched(rejected, tmp_path):
    out = tmp_path / "study.csv"
    rejected.run(out, workers=1, stop_after=2)
    good = out.read_text()
    header, columns, first, second = good.splitlines()
    cases = {
        "short row": "\n".join([header, columns, first, "1,slow 9,rejected", second]) + "\n",
        "long row": "\n".join([header, columns, first + ",extra", second]) + "\n",
        "bad status": "\n".join([header, columns, first.replace("rejected", "great"),
                                 second]) + "\n",
        "stranger": "\n".join([header, columns, first.replace("slow 0", "fast 0"),
                               second]) + "\n",
        "huge field": "\n".join([header, columns, first + "x" * 200_000, second]) + "\n",
    }
    for name, text in cases.items():
        out.write_text(text)
        with pytest.raises(StudyError, match=r"line [34] is not a row of this study.*delete "
                           "that line"):
            rejected.run(out, workers=1)
        assert out.read_text() == text, name
        assert not lock_path(out).exists()
    out.write_bytes(b"\xff\xfe not text")
    with pytest.raises(StudyError, match="not an emtraj design study output"):
        rejected.run(out, workers=1)
    # a candidate written twice (by hand) is kept once; a resumed run never repeats one
    out.write_text("\n".join([header, columns, first, first, second]) + "\n")
    result = rejected.run(out, workers=1)
    assert result.solved == 2 and len(rows_of(out)) == 4


def test_a_reason_with_newlines_stays_one_line(rejected, tmp_path):
    from emtraj.design.output import RowWriter, read_done

    out = tmp_path / "study.csv"
    row = {c: "" for c in rejected.columns}
    row.update(candidate="slow 0", status="error", reason="first line\nsecond line\r\nthird")
    writer = RowWriter(out, rejected.fingerprint, "test", rejected.columns, {})
    writer.write(row)
    writer.close()
    text = out.read_text()
    assert text.count("\n") == 3 and "first line second line third" in text
    text = text[:-10]  # cut short mid-row: dropped
    out.write_text(text)
    assert read_done(out, rejected.fingerprint, rejected.columns) == {}


def test_an_executor_that_cancels_ends_with_the_incomplete_error(rejected, tmp_path):
    import concurrent.futures as cf

    class Cancelling(cf.ThreadPoolExecutor):
        """Runs two candidates, then cancels the rest as a lost cluster would."""

        submitted = 0

        def submit(self, fn, /, *args, **kwargs):
            type(self).submitted += 1
            if type(self).submitted <= 2:
                return super().submit(fn, *args, **kwargs)
            future: cf.Future = cf.Future()
            future.cancel()
            future.set_running_or_notify_cancel()  # as an executor cancels a queued call
            return future

    out = tmp_path / "study.csv"
    with Cancelling(max_workers=1) as pool, pytest.raises(StudyIncompleteError) as caught:
        rejected.run(out, executor=pool)
    assert caught.value.exit_code == 1 and caught.value.written == 2
    assert "2 of 4 rows are in --out" in str(caught.value) and "\n" not in str(caught.value)
    assert len(rows_of(out)) == 2 and not lock_path(out).exists()
    assert rejected.run(out, workers=1).solved == 2


def test_the_exclusive_lock_file_where_there_is_no_flock(tmp_path):
    import socket

    out = tmp_path / "study.csv"
    first = OutputLock(out)
    fd = first._create()  # the Windows path: O_EXCL
    assert fd is not None and f"pid {os.getpid()} " in first.path.read_text()
    with pytest.raises(StudyError, match="if no run is using it, delete the lock file"):
        OutputLock(out)._create()  # its process (this one) is alive
    os.close(fd)
    first.path.write_text(f"pid 999999999 on host {socket.gethostname()} since 2000-01-01\n")
    assert OutputLock(out)._create() is None and not first.path.exists()  # stale: removed
    first.path.write_text("pid 999999999 on host another-host since 2000-01-01\n")
    with pytest.raises(StudyError, match="delete the lock file"):  # cannot tell: refuses
        OutputLock(out)._create()
