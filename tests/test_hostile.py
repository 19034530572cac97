"""Hostile input and interruptions, end to end through the ``emtraj`` command line (issue 14).

One test per kind of failure, each with several cases made here from the shipped SCARA: the exit
status, the one line that names the culprit, no traceback, and the output folder as it was.
"""

from __future__ import annotations

import json
import os
import re
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

import emtraj
from emtraj.cli import main
from emtraj.errors import SolutionFileError

ROOT = Path(__file__).resolve().parent.parent
SCARA = ROOT / "robots" / "scara_irccyn"
URDF = (SCARA / "robot.urdf").read_text()
MOTORS = (SCARA / "motors.toml").read_text()


def emtraj_cli(*argv, cwd=None, timeout=120):
    """Run ``python -m emtraj.cli`` in a subprocess: (exit status, stdout, stderr)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), EMTRAJ_JIT="0")
    done = subprocess.run([sys.executable, "-m", "emtraj.cli", *map(str, argv)], cwd=cwd,
                          env=env, capture_output=True, text=True, timeout=timeout)
    return done.returncode, done.stdout, done.stderr


@pytest.fixture()
def cli(capsys):
    """Run ``emtraj`` in this process (faster than a subprocess): (exit status, stdout, stderr).

    A traceback would fail the test as an error; the subprocess runner is kept for what needs a
    process of its own (a crash, a signal, a closed pipe, /dev/stdout).
    """

    def run(*argv):
        code = main([str(a) for a in argv])
        out, err = capsys.readouterr()
        return code, out, err

    return run


def snapshot(folder: Path):
    """Every file under ``folder`` with its bytes (to show a failed run changed nothing)."""
    return sorted((str(p.relative_to(folder)), p.read_bytes() if p.is_file() else None)
                  for p in folder.rglob("*"))


def refused(result, status, *names):
    """The run failed with ``status``, one error line naming every one of ``names``, no
    traceback."""
    code, out, err = result
    assert code == status, (code, out, err)
    assert "Traceback" not in err and "Traceback" not in out, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("emtraj: error: "), err
    for name in names:
        assert name in lines[0], (name, lines[0])
    return lines[0]


def robot_folder(tmp_path: Path, name="robot", urdf=URDF, motors=MOTORS) -> Path:
    folder = tmp_path / name
    folder.mkdir()
    if urdf is not None:
        (folder / "robot.urdf").write_text(urdf)
    (folder / "motors.toml").write_text(motors)
    return folder


@pytest.fixture()
def outputs(tmp_path):
    """An output folder holding an earlier run's files, which no failed run may touch."""
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "move.csv").write_text("t,earlier\n0,1\n")
    (folder / "move.json").write_text('{"earlier": true}\n')
    return folder


def plan_into(run, folder, robot, *extra):
    return run("plan", robot, "--task", "1", "--segments", "3", "--quiet",
                      "--csv", folder / "move.csv", "--json", folder / "move.json", *extra)


# -- 1. wrong physics ---------------------------------------------------------------------------


@pytest.mark.parametrize("edit, names", [
    # urdfdom would drop link1's 12 kg and emtraj would plan for a lighter arm
    (("<origin xyz=\"0.40 0 0\"/>", "<origin xyz=\"0.40 0 0\" rpy=\"0 0 nan\"/>"),
     ["robot.urdf", "link 'link1'", "rpy=\"nan\""]),
    (("ixx=\"0.004\" iyy=\"0.040\"", "ixx=\"0.004\" iyy=\"-0.040\""),
     ["link 'link2'", "principal moments", "not all >= 0"]),
    (("izz=\"1.28\"", "izz=\"2.5\""), ["link 'link1'", "triangle inequality"]),
    (("<mechanicalReduction>1</mechanicalReduction></actuator>\n  </transmission>\n  "
      "<transmission name=\"joint2_drive\">",
      "<mechanicalReduction>inf</mechanicalReduction></actuator>\n  </transmission>\n  "
      "<transmission name=\"joint2_drive\">"),
     ["transmission name='joint1_drive'", "joint 'joint1'", "mechanicalReduction"]),
    (("velocity=\"21.0\"", "velocity=\"-21.0\""), ["joint 'joint2'", "velocity"]),
    (("</robot>", "<transmission name=\"again\"><joint name=\"joint2\"/><actuator name=\"m\">"
      "<mechanicalReduction>3</mechanicalReduction></actuator></transmission></robot>"),
     ["joint 'joint2'", "two <transmission>s", "'joint2_drive'", "'again'"]),
], ids=["nan_inertial_rpy", "negative_moment", "triangle", "inf_reduction", "negative_velocity",
        "two_transmissions"])
def test_wrong_physics_is_refused_naming_the_link_or_joint(cli, tmp_path, outputs, edit, names):
    old, new = edit
    assert old in URDF
    folder = robot_folder(tmp_path, urdf=URDF.replace(old, new, 1))
    before = snapshot(outputs)
    refused(cli("check", folder), 2, *names)
    refused(plan_into(cli, outputs, folder), 2, *names)
    assert snapshot(outputs) == before


def test_the_lost_mass_case_plans_the_real_arm(tmp_path):
    # The same URDF with a harmless rpy="0 0 0" plans the real 12 kg link: its T_f is the
    # shipped robot's, not the 0.77 s of an arm without link 1's mass.
    folder = robot_folder(tmp_path, urdf=URDF.replace(
        "<origin xyz=\"0.40 0 0\"/>", "<origin xyz=\"0.40 0 0\" rpy=\"0 0 0\"/>"))
    ours = emtraj.load_robot(folder)
    shipped = emtraj.load_robot(SCARA)
    assert ours.model.inertias[1].mass == shipped.model.inertias[1].mass == 12.0


@pytest.mark.parametrize("motors, names", [
    (MOTORS.replace("[robot]", "[robot]\nurdff = \"x.urdf\"") if "[robot]" in MOTORS
     else "[robot]\nurdff = \"x.urdf\"\n" + MOTORS,
     ["motors.toml", "field 'robot.urdff'", "did you mean 'urdf'?"]),
    (MOTORS.replace("peak_current = 11.84", "peek_current = 11.84", 1),
     ["joint 'joint1'", "field 'peek_current'", "did you mean 'peak_current'?"]),
    (MOTORS.replace("max_voltage = 40.0", "max_volt = 40.0", 1),
     ["field 'amplifier.max_volt'", "did you mean 'max_voltage'?"]),
    (MOTORS.replace("torque_constant = 1.447", "torque_constant = 1e308", 1),
     ["joint 'joint1'", "field 'torque_constant'", "1e+308", "[1e-09, 1e+12]"]),
    (MOTORS.replace("gear_ratio = 1.0", "gear_ratio = 1.0\ngear_efficiency = 1e-320", 1),
     ["field 'gear_efficiency'", "1e-320"]),
], ids=["robot_key", "joint_key", "amplifier_key", "huge_K", "subnormal_eta"])
def test_motor_table_keys_and_values_are_checked_everywhere(cli, tmp_path, motors, names):
    folder = robot_folder(tmp_path, motors=motors)
    refused(cli("check", folder), 2, *names)


def test_two_urdfs_for_one_robot_are_refused_naming_both(cli, tmp_path):
    folder = robot_folder(tmp_path, motors="[robot]\nurdf = \"other.urdf\"\n\n" + MOTORS)
    (folder / "other.urdf").write_text(URDF)
    refused(cli("check", folder), 2, "robot.urdf", "[robot] urdf = \"other.urdf\"")
    (folder / "robot.urdf").unlink()
    assert cli("check", folder)[0] == 0


# -- 2. load_solution trusts nothing ------------------------------------------------------------


@pytest.fixture(scope="module")
def saved_plan(tmp_path_factory):
    folder = tmp_path_factory.mktemp("saved")
    robot = emtraj.load_robot(SCARA)
    solution = emtraj.plan(robot, [0.0, 0.5], [0.8, -0.2], segments=3)
    path = solution.to_json(folder / "plan.json")
    return robot, json.loads(path.read_text())


def edited(tmp_path, document, edit):
    doc = json.loads(json.dumps(document))
    edit(doc)
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["trajectory"]["waypoints"][1].__setitem__(0, d["trajectory"]["waypoints"][1][0]
                                                           + 2.0),
     "the stored audit says the .* ratio of joint 'joint\\d' is .* but the trajectory in the "
     "file gives"),
    (lambda d: d["trajectory"]["waypoints"][2].__setitem__(1, "nan"),
     "key 'trajectory.waypoints': waypoint 2 of joint 'joint2' is nan"),
    (lambda d: d["trajectory"].__setitem__("duration_s", -1.0),
     "key 'trajectory.duration_s': got -1.0, expected a transfer time in \\(0, 3600\\] s"),
    (lambda d: d["trajectory"].__setitem__("duration_s", 1e9), "got 1000000000.0"),
    (lambda d: d["trajectory"].__setitem__("mu", "nan"), "key 'trajectory.mu': got nan"),
    (lambda d: d["motors"]["current_limit"].__setitem__(0, -5.0),
     "key 'motors.current_limit': joint 'joint1' has -5.0"),
    (lambda d: d["audit"].__setitem__("checks", [c for c in d["audit"]["checks"]
                                                 if c["constraint"] != "voltage"]),
     "does not check the voltage limit of joint"),
    (lambda d: d["robot"].__setitem__("friction_smoothing", "inf"),
     "key 'robot.friction_smoothing': got inf"),
], ids=["moved_point", "nan_waypoint", "negative_duration", "huge_duration", "nan_mu",
        "negative_current", "dropped_check", "infinite_epsilon"])
def test_a_loaded_solution_is_checked_and_re_audited(tmp_path, saved_plan, edit, message):
    robot, document = saved_plan
    path = edited(tmp_path, document, edit)
    with pytest.raises(SolutionFileError, match=f"^{re.escape(str(path))}: .*{message}"):
        emtraj.load_solution(path, robot=robot)


def test_an_intact_file_loads_and_a_huge_sample_request_is_refused_before_allocating(
        tmp_path, saved_plan, monkeypatch):
    robot, document = saved_plan
    loaded = emtraj.load_solution(edited(tmp_path, document, lambda d: None), robot=robot)
    assert loaded.feasible
    monkeypatch.setenv("EMTRAJ_MEMORY_LIMIT", str(256 * 1024**2))
    started = time.perf_counter()
    with pytest.raises(emtraj.TaskError, match=r"sample\(rate_hz=1e\+07\): .* needs about .* "
                       r"of memory, more than the 256 MiB allowed"):
        loaded.sample(1e7)
    assert time.perf_counter() - started < 1.0


def test_a_solution_for_another_robot_is_refused(tmp_path, saved_plan):
    robot, document = saved_plan
    other = robot_folder(tmp_path, motors=MOTORS.replace("peak_current = 11.84",
                                                         "peak_current = 11.0", 1))
    with pytest.raises(SolutionFileError, match="fingerprint"):
        emtraj.load_solution(edited(tmp_path, document, lambda d: None),
                             robot=emtraj.load_robot(other))


# -- 3. crashes and tracebacks ------------------------------------------------------------------


def fixed_chain(n):
    """A chain of ``n`` tiny fixed links hung below the SCARA's tool."""
    links = []
    for i in range(n):
        parent = "tool" if i == 0 else f"c{i - 1}"
        links.append(f'<link name="c{i}"><inertial><mass value="0.0001"/><inertia ixx="1e-8" '
                     f'iyy="1e-8" izz="1e-8" ixy="0" ixz="0" iyz="0"/></inertial></link>'
                     f'<joint name="cj{i}" type="fixed"><parent link="{parent}"/>'
                     f'<child link="c{i}"/><origin xyz="0 0 -0.0001"/></joint>')
    return URDF.replace("</robot>", "\n".join(links) + "</robot>")


def test_a_deep_fixed_chain_loads_instead_of_crashing(tmp_path):
    folder = robot_folder(tmp_path, urdf=fixed_chain(5000))
    code, out, err = emtraj_cli("check", folder)
    assert code == 0, err
    assert "scara_irccyn: 2 joints" in out


def test_bad_bytes_devices_and_deep_nesting_are_one_line_errors(cli, tmp_path):
    latin1 = robot_folder(tmp_path, "latin1")
    (latin1 / "motors.toml").write_bytes(("# r\u00e9sistance\n" + MOTORS).encode("latin-1"))
    refused(cli("check", latin1), 2, "motors.toml", "not UTF-8", "byte 0xe9 at offset 3")
    refused(cli("check", SCARA, "--motors", "/dev/zero"), 2, "/dev/zero",
            "not a regular file")
    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "[" * 100_000 + "]" * 100_000 + "\n" + MOTORS)
    refused(cli("check", SCARA, "--motors", deep), 2, "deep.toml", "nested 65 or more")
    huge = tmp_path / "huge.toml"
    huge.write_text(MOTORS.replace("peak_current = 11.84", "peak_current = " + "9" * 5000, 1))
    refused(cli("check", SCARA, "--motors", huge), 2, "huge.toml",
            "a number that cannot be read")


def test_deep_json_is_refused_before_the_parser_recurses(tmp_path):
    path = tmp_path / "deep.json"
    path.write_text('{"format": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(SolutionFileError, match="deep.json: nested 65 or more levels"):
        emtraj.load_solution(path)


def test_too_many_segments_is_refused_at_once_with_the_memory_it_needs(cli, outputs):
    before = snapshot(outputs)
    started = time.perf_counter()
    line = refused(plan_into(cli, outputs, SCARA, "--segments", "5000"), 2, "5000 quintic spline "
                   "segments", "needs about", "GiB of memory", "use at most")
    assert time.perf_counter() - started < 20
    assert re.search(r"use at most \d+ segments", line)
    refused(plan_into(cli, outputs, SCARA, "--rate", "1e5", "--max-duration", "3600",
                      "--segments", "100001"), 2, "--segments", "[1, 100000]")
    assert snapshot(outputs) == before


def test_a_closed_stdout_ends_quietly():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    process = subprocess.Popen([sys.executable, "-m", "emtraj.cli", "check", SCARA],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    process.stdout.close()  # as `| head -n 0` does
    err = process.stderr.read().decode()
    assert process.wait(60) == 128 + signal.SIGPIPE
    assert err == ""


# -- 4. output files ----------------------------------------------------------------------------


def test_devices_are_written_in_place_and_a_failing_one_leaves_nothing(outputs):
    before = snapshot(outputs)
    line = refused(emtraj_cli("plan", SCARA, "--task", "1", "--segments", "3", "--quiet",
                              "--csv", "/dev/full", "--json", outputs / "move.json"),
                   2, "--csv /dev/full", "No space left on device")
    assert "not written" in line
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)
    assert snapshot(outputs) == before
    code, out, err = emtraj_cli("plan", SCARA, "--task", "1", "--segments", "3", "--quiet",
                                "--csv", "/dev/stdout", "--summary-json")
    assert code == 0, err
    assert out.startswith("t,joint1.q,joint1.qd"), out[:200]
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_a_failing_plot_removes_the_csv_and_json_of_the_run(cli, outputs, tmp_path):
    before = snapshot(outputs)
    full = tmp_path / "full.png"
    full.symlink_to("/dev/full")  # a plot that hits a full disk
    refused(plan_into(cli, outputs, SCARA, "--plot", full), 2, "--plot", "full.png",
            "No space left")
    assert snapshot(outputs) == before


@pytest.mark.parametrize("flags, names", [
    (["--csv", "{out}/same.out", "--json", "{out}/same.out"],
     ["--csv", "--json", "are the same file"]),
    (["--plot", "{out}/a.png", "--binding-plot", "{out}/../out/a.png"], ["are the same file"]),
    (["--csv", ""], ["--csv ''", "an empty file name"]),
    (["--json", "{out}/newdir/"], ["--json", "newdir/", "ends with a folder"]),
    (["--csv", "{out}/missing/x.csv"], ["the folder", "missing does not exist"]),
], ids=["csv_is_json", "plots_alias", "empty", "trailing_slash", "no_folder"])
def test_output_paths_are_checked_before_planning(cli, outputs, flags, names):
    before = snapshot(outputs)
    argv = [f.format(out=outputs) for f in flags]
    started = time.perf_counter()
    refused(cli("plan", SCARA, "--task", "1", *argv), 2, *names)
    assert time.perf_counter() - started < 15  # refused before any solve
    assert snapshot(outputs) == before


# -- 5. signals ---------------------------------------------------------------------------------


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_a_plan_within_a_second_and_leaves_nothing(outputs, signum, tmp_path):
    before = snapshot(outputs)
    cache = tmp_path / "cache"
    env = dict(os.environ, PYTHONPATH=str(ROOT), EMTRAJ_CACHE_DIR=str(cache))
    process = subprocess.Popen(
        [sys.executable, "-m", "emtraj.cli", "plan", str(SCARA), "--task", "1", "--segments",
         "16", "--quiet", "--csv", str(outputs / "move.csv"), "--json",
         str(outputs / "move.json")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    time.sleep(6.0)  # into the solves (the whole plan takes about 20 s)
    assert process.poll() is None, "the plan ended before the signal"
    process.send_signal(signum)
    sent = time.perf_counter()
    out, err = process.communicate(timeout=30)
    assert time.perf_counter() - sent < 3.0
    assert process.returncode == 128 + signum, err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1] == (
        f"emtraj: interrupted by {signum.name}; no output file was written")
    assert snapshot(outputs) == before
    assert not list(cache.glob("build_*")) if cache.exists() else True


# -- 6. scale -----------------------------------------------------------------------------------


def test_a_huge_comment_loads_and_too_many_links_are_refused_fast(cli, tmp_path):
    comment = "<!--" + "x" * 30_000_000 + "-->\n<robot "
    commented = robot_folder(tmp_path, "commented", urdf=URDF.replace("<robot ", comment))
    started = time.perf_counter()
    assert cli("check", commented)[0] == 0
    assert time.perf_counter() - started < 20
    many = "".join(f'<link name="s{i}"/><joint name="sj{i}" type="fixed"><parent link="tool"/>'
                   f'<child link="s{i}"/></joint>' for i in range(10_000))
    crowded = robot_folder(tmp_path, "crowded", urdf=URDF.replace("</robot>", many + "</robot>"))
    started = time.perf_counter()
    refused(cli("check", crowded), 2, "10004 links, more than the 10000")
    assert time.perf_counter() - started < 20
    few = many[:many.index('<link name="s100"/>')]
    dup = robot_folder(tmp_path, "dup", urdf=URDF.replace(
        "</robot>", few + few + "</robot>"))
    refused(cli("check", dup), 2, "two <link>s are named 's0'")


# -- 7. messages that name the culprit --------------------------------------------------------


def test_flags_are_read_strictly_and_messages_name_them(cli, tmp_path):
    code, out, err = cli("plan", SCARA, "--start", "-0.5,0", "--goal", "0.3,-20deg",
                                "--segments", "3", "--mu", "-0", "--summary-json")
    assert code == 0, err
    summary = json.loads(out)
    assert summary["mu"] == 0.0 and str(summary["mu"]) == "0.0"
    refused(cli("plan", SCARA, "--start", "0_1,0", "--goal", "1,1"), 2,
            "--start", "'0_1' for joint 'joint1' is not a number")
    refused(cli("plan", SCARA, "--start", "0x1,0", "--goal", "1,1"), 2, "'0x1'")
    refused(cli("plan", SCARA, "--start", "\u0663,0", "--goal", "1,1"), 2, "joint1")
    refused(cli("plan", SCARA, "--task", "1", "--start", ""), 2,
            "either --task or --start and --goal")
    refused(cli("plan", SCARA, "--task", "1", "--motors", ""), 2, "--motors ''",
            "an empty file name")
    refused(cli("plan", SCARA, "--task", "1", "--rate", "1e400"), 2, "--rate")
    refused(cli("plan", SCARA, "--task", "1", "--segments", "3.0"), 2, "--segments",
            "not a whole number")
    negative_effort = robot_folder(tmp_path, urdf=URDF.replace('effort="6.9462"',
                                                               'effort="-6.9"'))
    refused(cli("check", negative_effort), 2, "joint 'joint2'", "effort")
    nan_origin = robot_folder(tmp_path, "nan_origin", urdf=URDF.replace(
        '<origin xyz="0.5 0 0" rpy="0 0 0"/>', '<origin xyz="0.5 nan 0" rpy="0 0 0"/>'))
    refused(cli("check", nan_origin), 2, "joint 'joint2'", "<origin> xyz=\"nan\"")


def test_a_zero_urdf_velocity_is_shown_as_none(cli, tmp_path):
    folder = robot_folder(tmp_path, urdf=URDF.replace('velocity="21.0"', 'velocity="0"'))
    code, out, err = cli("check", folder)
    assert code == 0, err
    row = next(line for line in out.splitlines() if line.startswith("joint2"))
    assert "none" in row and "inf" not in row


# -- 8. hostile trajectory files and solution numbers (issue 32) ---------------------------------


HEADER = "t,joint1.q,joint2.q\n"

#: CSV text -> the fragments the one error line must hold (besides the file's name).
HOSTILE_CSVS = {
    "nan_cell": (HEADER + "0,0,0\n0.1,nan,0\n0.2,1,0\n",
                 ["column 'joint1.q'", "non-finite value nan", "row 3"]),
    "infinite_time": (HEADER + "0,0,0\n-inf,0,0\n", ["column 't'", "non-finite value -inf"]),
    "repeated_time": (HEADER + "0,0,0\n0.1,0,0\n0.1,1,0\n",
                      ["not strictly increasing", "row 4 at 0.1 s repeats the time of row 3"]),
    "decreasing_time": (HEADER + "0,0,0\n0.2,0,0\n0.1,1,0\n",
                        ["not strictly increasing", "row 4 at 0.1 s comes before row 3"]),
    "unknown_joint": ("t,joint1.q,elbow.q\n0,0,0\n0.1,1,0\n",
                      ["joint 'elbow'", "joints are joint1, joint2"]),
    "not_a_number": (HEADER + "0,0,0\n0.1,abc,0\n", ["row 3, column 'joint1.q'", "'abc'"]),
    "empty_cell": (HEADER + "0,0,0\n0.1,,0\n", ["row 3, column 'joint1.q'", "''"]),
    "underscore": (HEADER + "0,0,0\n0.1,1_0,0\n", ["row 3, column 'joint1.q'", "'1_0'"]),
    "repeated_column": ("t,joint1.q,joint2.q,joint1.q\n0,0,0,0\n", ["'joint1.q' appears twice"]),
    "short_row": (HEADER + "0,0,0\n0.1,0\n", ["row 3 has 2 fields, the header has 3"]),
    "huge_field": (HEADER + '0,0,"' + "9" * 200_000 + '"\n', ["row 2", "not a CSV row"]),
    "no_samples": (HEADER, ["0 sample(s)"]),
}


def hostile_run(cli, command, outputs, trajectory):
    """``emtraj audit|simulate SCARA trajectory`` with outputs into ``outputs``."""
    files = (["--plot", outputs / "plot.png"] if command == "audit" else
             ["--csv", outputs / "move.csv", "--plot", outputs / "plot.png"])
    return cli(command, SCARA, trajectory, "--quiet", *files)


@pytest.mark.parametrize("command", ["audit", "simulate"])
@pytest.mark.parametrize("case", sorted(HOSTILE_CSVS))
def test_a_hostile_trajectory_csv_is_one_line_naming_the_row_or_column(
        cli, tmp_path, outputs, command, case):
    text, names = HOSTILE_CSVS[case]
    path = tmp_path / "hostile.csv"
    path.write_text(text)
    before = snapshot(outputs)
    refused(hostile_run(cli, command, outputs, path), 2, str(path), *names)
    assert snapshot(outputs) == before


@pytest.mark.parametrize("command", ["audit", "simulate"])
def test_a_latin1_trajectory_csv_is_refused_with_the_offset(cli, tmp_path, outputs, command):
    path = tmp_path / "latin1.csv"
    path.write_bytes(b"t,joint1.q,joint2.q\n0,0,0\n# \xe9\n")
    refused(hostile_run(cli, command, outputs, path), 2, str(path), "not UTF-8",
            "byte 0xe9")


@pytest.mark.parametrize("command", ["audit", "simulate"])
def test_a_million_rows_are_refused_in_bounded_time(cli, tmp_path, outputs, command):
    from emtraj.io.sampled import MAX_TRAJECTORY_ROWS

    path = tmp_path / "million.csv"
    path.write_text(HEADER + "".join(f"{i * 1e-4:.4f},0,0\n" for i in range(1_000_000)))
    before = snapshot(outputs)
    started = time.perf_counter()
    refused(hostile_run(cli, command, outputs, path), 2, str(path),
            f"more than {MAX_TRAJECTORY_ROWS} samples")
    assert time.perf_counter() - started < 20
    assert snapshot(outputs) == before


HUGE = 10**400


@pytest.mark.parametrize("edit, key", [
    (lambda d: d["trajectory"]["waypoints"][1].__setitem__(0, HUGE),
     "key 'trajectory.waypoints[1][0]': got an integer of 401 digits"),
    (lambda d: d["trajectory"].__setitem__("duration_s", HUGE), "key 'trajectory.duration_s'"),
    (lambda d: d["trajectory"].__setitem__("segments", HUGE), "key 'trajectory.segments'"),
    (lambda d: d.__setitem__("format_version", HUGE), "key 'format_version'"),
    (lambda d: d["audit"].__setitem__("n_points", HUGE), "key 'audit.n_points'"),
    (lambda d: d["audit"]["checks"][0].__setitem__("ratio", HUGE),
     "key 'audit.checks[0].ratio'"),
    (lambda d: d["motors"]["gear_ratio"].__setitem__(0, HUGE), "key 'motors.gear_ratio[0]'"),
    (lambda d: d["limits"]["lower"].__setitem__(0, True), "key 'limits.lower[0]': got True"),
    (lambda d: d["stats"].__setitem__("iterations", HUGE), "key 'stats.iterations'"),
    (lambda d: d["metadata"].__setitem__("x", [HUGE]), "key 'metadata.x[0]'"),
    (lambda d: d["trajectory"].__setitem__("mu", float("nan")),
     "key 'trajectory.mu': got nan"),  # a JSON NaN, not the string "nan" emtraj writes
], ids=["waypoint", "duration", "segments", "format_version", "n_points", "ratio",
        "gear_ratio", "boolean_limit", "iterations", "metadata", "json_nan"])
def test_every_number_of_a_solution_file_is_read_strictly(tmp_path, saved_plan, edit, key):
    robot, document = saved_plan
    path = edited(tmp_path, document, edit)
    with pytest.raises(SolutionFileError, match=f"^{re.escape(str(path))}: {re.escape(key)}"):
        emtraj.load_solution(path, robot=robot)


def test_a_400_digit_waypoint_is_exit_2_naming_the_file_and_key(cli, tmp_path, saved_plan,
                                                                 outputs):
    _, document = saved_plan
    path = edited(tmp_path, document,
                  lambda d: d["trajectory"]["waypoints"][1].__setitem__(0, HUGE))
    before = snapshot(outputs)
    refused(hostile_run(cli, "simulate", outputs, path), 2, str(path),
            "key 'trajectory.waypoints[1][0]'", "an integer of 401 digits")
    assert snapshot(outputs) == before
