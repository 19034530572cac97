"""The output transaction (emtraj.support.outputs): all files of a run or none, devices never
replaced."""

from __future__ import annotations

import os
import signal
import stat
import threading

import pytest

from emtraj.errors import SolutionFileError
from emtraj.support.interrupt import Interrupted, stop_on_signals
from emtraj.support.outputs import Output, check_targets, text_writer, write_outputs


def output(flag, path, text="new\n"):
    return Output(check_targets([(flag, str(path))])[0], text_writer(lambda f: f.write(text)))


def listing(folder):
    return sorted((p.name, p.read_bytes()) for p in folder.iterdir())


def test_all_files_are_written_and_existing_ones_keep_their_permissions(tmp_path):
    old = tmp_path / "a.csv"
    old.write_text("old\n")
    old.chmod(0o640)
    write_outputs([output("--csv", old, "csv\n"), output("--json", tmp_path / "b.json", "{}\n")])
    assert listing(tmp_path) == [("a.csv", b"csv\n"), ("b.json", b"{}\n")]
    assert stat.S_IMODE(old.stat().st_mode) == 0o640


def test_a_failing_output_leaves_every_target_as_it_was(tmp_path):
    (tmp_path / "a.csv").write_text("old\n")

    def broken(file):
        file.write(b"half")
        raise OSError(28, "No space left on device")

    before = listing(tmp_path)
    with pytest.raises(SolutionFileError, match="--plot .*p.png: cannot write the file: No space"):
        write_outputs([output("--csv", tmp_path / "a.csv"), output("--json", tmp_path / "b.json"),
                       Output(check_targets([("--plot", str(tmp_path / "p.png"))])[0], broken)])
    assert listing(tmp_path) == before


def test_a_failing_rename_puts_back_what_was_renamed_already(tmp_path, monkeypatch):
    (tmp_path / "a.csv").write_text("old a\n")
    (tmp_path / "b.json").write_text("old b\n")
    real_replace = os.replace
    calls = []

    def replace(source, target):
        calls.append(target)
        if str(target).endswith("b.json") and len(calls) == 2:
            raise OSError(5, "Input/output error")
        real_replace(source, target)

    monkeypatch.setattr(os, "replace", replace)
    before = listing(tmp_path)
    with pytest.raises(SolutionFileError, match="--json .*b.json: cannot write"):
        write_outputs([output("--csv", tmp_path / "a.csv"), output("--json", tmp_path / "b.json")])
    monkeypatch.undo()
    assert listing(tmp_path) == before


@pytest.mark.parametrize("paths, message", [
    (["x.csv", "x.csv"], "--csv .*x.csv and --json .*x.csv are the same file"),
    (["x.csv", "sub/../x.csv"], "are the same file"),
    (["", "y.json"], "--csv '': an empty file name"),
    (["sub/", "y.json"], "--csv sub/: ends with a folder, not a file name"),
    (["sub", "y.json"], "--csv sub: is a folder"),
    (["nowhere/x.csv", "y.json"], "the folder .*nowhere does not exist"),
])
def test_checks_before_any_work(tmp_path, monkeypatch, paths, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    with pytest.raises(SolutionFileError, match=message):
        check_targets(list(zip(("--csv", "--json"), paths, strict=True)))


def test_hard_links_and_symlinks_to_one_file_are_the_same_file(tmp_path):
    (tmp_path / "a").write_text("")
    os.link(tmp_path / "a", tmp_path / "b")
    with pytest.raises(SolutionFileError, match="same file"):
        check_targets([("--csv", str(tmp_path / "a")), ("--json", str(tmp_path / "b"))])
    os.symlink(tmp_path / "a", tmp_path / "c")
    with pytest.raises(SolutionFileError, match="same file"):
        check_targets([("--csv", str(tmp_path / "c")), ("--json", str(tmp_path / "a"))])


def test_a_symlink_is_followed_and_stays_a_symlink(tmp_path):
    (tmp_path / "real.csv").write_text("old\n")
    (tmp_path / "link.csv").symlink_to("real.csv")
    write_outputs([output("--csv", tmp_path / "link.csv", "new\n")])
    assert (tmp_path / "link.csv").is_symlink()
    assert (tmp_path / "real.csv").read_text() == "new\n"


def test_devices_are_written_in_place_never_replaced(tmp_path):
    null = check_targets([("--csv", "/dev/null")])[0]
    assert null.in_place
    write_outputs([output("--csv", "/dev/null")])
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    with pytest.raises(SolutionFileError, match="--csv /dev/full: cannot write the file: No "
                       "space left on device"):
        write_outputs([output("--csv", "/dev/full"), output("--json", tmp_path / "b.json")])
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)
    assert listing(tmp_path) == []


def test_a_fifo_is_written_in_place(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    received = []
    reader = threading.Thread(target=lambda: received.append(fifo.read_bytes()))
    reader.start()
    write_outputs([output("--csv", fifo, "through the pipe\n")])
    reader.join(5)
    assert received == [b"through the pipe\n"]
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_writing_removes_the_temporaries(tmp_path, signum):
    (tmp_path / "a.csv").write_text("old\n")

    def slow(file):
        file.write(b"partial")
        os.kill(os.getpid(), signum)
        file.write(b"never")

    before = listing(tmp_path)
    with stop_on_signals(), pytest.raises(Interrupted) as caught:
        write_outputs([output("--csv", tmp_path / "a.csv"),
                       Output(check_targets([("--json", str(tmp_path / "b.json"))])[0], slow)])
    assert caught.value.exit_code == 128 + signum
    assert listing(tmp_path) == before
