"""The simulator (emtraj.simulate, sec. V): against closed forms, SciPy and Pinocchio's energies.

Robots: a 1-joint rotor (no gravity) and a 2-joint pendulum in a vertical plane (gravity, Coulomb
and viscous friction, gear efficiency), both written here, small enough to keep the file fast.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy import signal
from scipy.linalg import expm

import emtraj
from emtraj.cli import main
from emtraj.simulation import (
    DesiredTrajectory,
    RobotPlant,
    SimulationInputError,
    read_trajectory_csv,
    run_open_loop,
    simulate,
)
from emtraj.simulation.models import ConfigurationMap, with_payload

ROOT = Path(__file__).resolve().parent.parent

ROTOR_URDF = """<?xml version="1.0"?>
<robot name="rotor">
  <link name="base"/>
  <link name="disc">
    <inertial><origin xyz="0 0 0"/><mass value="1.0"/>
      <inertia ixx="{izz}" iyy="{izz}" izz="{izz}" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="axis" type="revolute">
    <parent link="base"/><child link="disc"/><axis xyz="0 0 1"/>
    <limit lower="-100" upper="100" velocity="1000" effort="1000"/>
  </joint>
</robot>
"""

PENDULUM_URDF = """<?xml version="1.0"?>
<robot name="pendulum">
  <link name="base"/>
  <link name="upper">
    <inertial><origin xyz="0.25 0 0"/><mass value="2.0"/>
      <inertia ixx="0.01" iyy="0.05" izz="0.05" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="lower">
    <inertial><origin xyz="0.2 0 0"/><mass value="1.0"/>
      <inertia ixx="0.005" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="tool"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" velocity="10" effort="100"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="lower"/><origin xyz="0.5 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" velocity="10" effort="100"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="lower"/><child link="tool"/><origin xyz="0.4 0 0"/>
  </joint>
</robot>
"""

MOTOR = """
[joints.{joint}]
gear_ratio = {N}
gear_efficiency = {eta}
rotor_inertia = {Jm}
coulomb_friction = {Fc}
viscous_friction = {Fv}
resistance = {R}
inductance = {L}
torque_constant = {K}
peak_current = {I}
continuous_current = {I}
max_motor_speed = 1e4
[joints.{joint}.amplifier]
max_current = {I}
max_voltage = {U}
nominal_voltage = {U}
max_current_rate = {dI}
"""

#: An ideal motor: no friction, large limits.
IDEAL = dict(N=1.0, eta=1.0, Jm=0.0, Fc=0.0, Fv=0.0, R=1.0, L=1e-3, K=1.0, I=1e3, U=1e4,
             dI=1e9)
PENDULUM_MOTOR = dict(N=50.0, eta=0.8, Jm=1e-5, Fc=0.5, Fv=0.2, R=0.5, L=2e-3, K=0.05, I=15.0,
                      U=48.0, dI=1e5)


def robot_folder(folder: Path, urdf: str, motors: dict[str, dict]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "robot.urdf").write_text(urdf)
    (folder / "motors.toml").write_text(
        "".join(MOTOR.format(joint=name, **values) for name, values in motors.items())
    )
    return folder


def rotor(tmp_path: Path, izz: float = 1.0, **motor) -> emtraj.Robot:
    return emtraj.load_robot(robot_folder(
        tmp_path / f"rotor_{len(list(tmp_path.iterdir()))}", ROTOR_URDF.format(izz=izz),
        {"axis": {**IDEAL, **motor}},
    ))


def quintic(t, start, goal, duration):
    """Rest-to-rest quintic q, q̇, q̈ (rows: times), a closed form."""
    s = np.clip(np.asarray(t, float) / duration, 0, 1)[:, None]
    d = np.asarray(goal, float) - np.asarray(start, float)
    q = start + d * (10 * s**3 - 15 * s**4 + 6 * s**5)
    qd = d * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    qdd = d * (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    return q, qd, qdd


@pytest.fixture(scope="module")
def pendulum(tmp_path_factory) -> emtraj.Robot:
    folder = tmp_path_factory.mktemp("pendulum")
    return emtraj.load_robot(robot_folder(
        folder, PENDULUM_URDF,
        {"shoulder": PENDULUM_MOTOR, "elbow": {**PENDULUM_MOTOR, "eta": 0.7, "Fc": 0.3}},
    ))


def pendulum_move(robot, duration=0.4):
    t = np.linspace(0.0, duration, 81)
    q, qd, qdd = quintic(t, [0.0, 0.0], [0.6, -0.5], duration)
    return DesiredTrajectory.from_arrays(t, q, qd, qdd, joint_names=robot.joint_names,
                                         source="pendulum quintic")


@pytest.fixture(scope="module")
def pendulum_run(pendulum):
    return simulate(pendulum_move(pendulum), pendulum, duration_after_s=0.1)


# -- closed forms -------------------------------------------------------------------------------


@pytest.mark.parametrize("integral", [True, False])
def test_step_response_is_the_designed_critically_damped_system(tmp_path, integral):
    """A 10 mrad position step on a rotor with an exact model and an ideal-ish amplifier (5 kHz
    controller, 1 kHz current loop, 4 Hz position loop): the error follows
    e⃛ + Kd ë + Kp ė + Ki e = 0 with the triple pole (s + ω)³ (double without the integral),
    as scipy.signal computes it."""
    robot = rotor(tmp_path, L=5e-3)
    e0, bandwidth = 0.01, 4.0
    t = np.array([0.0, 0.4])
    held = np.full((2, 1), e0)
    trajectory = DesiredTrajectory.from_arrays(t, held, 0 * held, 0 * held,
                                               joint_names=robot.joint_names)
    result = simulate(trajectory, robot, controller_rate_hz=5000.0, bandwidth_hz=bandwidth,
                      current_loop_bandwidth_hz=1000.0, integral=integral,
                      initial_position=[0.0], duration_after_s=0.0)
    w = 2 * math.pi * bandwidth
    if integral:  # state (∫e, e, ė)
        a = [[0, 1, 0], [0, 0, 1], [-w**3, -3 * w**2, -3 * w]]
        x0 = [0.0, e0, 0.0]
        c = [[0, 1, 0]]
    else:  # state (e, ė)
        a = [[0, 1], [-w**2, -2 * w]]
        x0 = [e0, 0.0]
        c = [[1, 0]]
    system = signal.StateSpace(a, np.zeros((len(x0), 1)), c, [[0.0]])
    # Closed-loop poles are where they were designed.
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(np.array(a, float)).real),
                               -w * np.ones(len(x0)), rtol=1e-4)
    _, expected, _ = signal.lsim(system, np.zeros_like(result.t), result.t, X0=x0)
    error = result.error[:, 0]
    # ZOH at 5 kHz and the 1 kHz current loop: deviations of order ω·T_c and ω/ω_i (< 2 %).
    assert np.max(np.abs(error - expected)) < 0.02 * e0, (integral, np.max(np.abs(error -
                                                                                 expected)))
    assert abs(error[-1]) < 0.01 * e0


def test_free_motor_at_constant_voltage_reaches_no_load_speed(tmp_path):
    """No friction, constant U: the speed tends to U / (K·N) and the whole transient matches the
    linear system J ω̇ = η K N I, L İ = U − R I − K N ω solved by the matrix exponential."""
    motor = dict(N=10.0, eta=0.8, Jm=5e-5, K=0.05, R=1.0, L=1e-3, U=48.0, I=1e3)
    robot = rotor(tmp_path, izz=0.001, **motor)
    inertia = 0.001 + motor["Jm"] * motor["N"] ** 2  # disc + reflected rotor (eq. 5)
    plant = RobotPlant(robot.model, robot.motor_parameters, robot.coulomb_friction,
                       robot.viscous_friction)
    u = 12.0
    run = run_open_loop(plant, np.array([u]), duration_s=0.3, step_s=5e-5,
                        initial=(np.zeros(1), np.zeros(1), np.zeros(1)))
    kn = motor["K"] * motor["N"]
    no_load = u / kn
    a = np.array([[0.0, motor["eta"] * kn / inertia], [-kn / motor["L"], -motor["R"] / motor["L"]]])
    b = np.array([0.0, u / motor["L"]])
    # Exact propagation of ẋ = A x + b over each step h: x ← Φ x + A⁻¹(Φ − I) b, Φ = e^{Ah}.
    h = run.t[1] - run.t[0]
    phi = expm(a * h)
    forced = np.linalg.solve(a, (phi - np.eye(2)) @ b)
    expected = np.zeros((len(run.t), 2))
    for k in range(1, len(run.t)):
        expected[k] = phi @ expected[k - 1] + forced
    np.testing.assert_allclose(run.qd[:, 0], expected[:, 0], atol=1e-6 * no_load)
    np.testing.assert_allclose(run.current[:, 0], expected[:, 1], atol=1e-6 * u / motor["R"])
    assert run.qd[-1, 0] == pytest.approx(no_load, rel=1e-4)  # 10 mechanical time constants


# -- saturation -----------------------------------------------------------------------------------


def test_voltage_saturation_is_counted_when_the_reference_needs_more_than_u_bar(tmp_path):
    """A move whose back-EMF alone K·N·q̇_d exceeds Ū for a known time: the amplifier saturates for
    about that long (none with a high Ū), |U| never exceeds Ū, and the tracking gets worse."""
    duration, distance = 0.5, 10.0  # peak speed 1.875·d/T = 37.5 rad/s
    t = np.linspace(0.0, duration, 101)
    q, qd, qdd = quintic(t, [0.0], [distance], duration)
    results = {}
    for u_bar in (1e4, 30.0):
        robot = rotor(tmp_path, izz=0.05, U=u_bar, R=0.2, L=1e-3)
        trajectory = DesiredTrajectory.from_arrays(t, q, qd, qdd, joint_names=robot.joint_names)
        results[u_bar] = simulate(trajectory, robot, duration_after_s=0.1)
    free, limited = results[1e4].report.joints[0], results[30.0].report.joints[0]
    assert free.voltage_saturated_s == 0.0 and free.current_saturated_s == 0.0
    fine = np.linspace(0.0, duration, 100001)
    needed = np.abs(quintic(fine, [0.0], [distance], duration)[1][:, 0]) * 1.0 > 30.0
    back_emf_time = needed.mean() * duration
    assert back_emf_time > 0.1
    assert back_emf_time <= limited.voltage_saturated_s <= back_emf_time + 0.15, (
        limited.voltage_saturated_s, back_emf_time)
    assert np.max(np.abs(results[30.0].voltage)) <= 30.0 * (1 + 1e-12)
    assert limited.peak_voltage == pytest.approx(30.0)
    assert limited.max_error > 10 * free.max_error


# -- energy, step, exactness ----------------------------------------------------------------------


def mechanical_energy(model: pin.Model, q, v) -> float:
    data = model.createData()
    return float(pin.computeKineticEnergy(model, data, q, v)
                 + pin.computePotentialEnergy(model, data, q))


@pytest.mark.parametrize("gear_model", ["emtraj", "physical"])
def test_energy_balance_of_the_drives(pendulum, pendulum_run, gear_model):
    """Electrical energy in = copper losses + magnetic energy + gear losses + friction + the change
    of kinetic and potential energy computed by Pinocchio (gravity, armature, stiction at the
    start, Coulomb and viscous friction, gear efficiency 0.8 and 0.7)."""
    result = (pendulum_run if gear_model == "emtraj"
              else simulate(pendulum_move(pendulum), pendulum, duration_after_s=0.1,
                            gear_model=gear_model))
    model = pendulum.model
    inductance = np.asarray(pendulum.motor_parameters.inductance)
    magnetic = 0.5 * inductance * (result.current[-1] ** 2 - result.current[0] ** 2)
    mechanical = (mechanical_energy(model, result.q[-1], result.qd[-1])
                  - mechanical_energy(model, result.q[0], result.qd[0]))
    electrical = result.electrical_energy[-1].sum()
    terms = np.concatenate([result.copper_loss[-1], magnetic, result.gear_loss[-1],
                            result.friction_loss[-1], [mechanical]])
    turnover = np.abs(terms).sum()
    assert electrical > 1.0 and turnover > 10.0
    # RK4 truncation: the residual falls as h⁴ (2e-5 J at 80 µs, 1e-6 J at 40 µs).
    assert abs(electrical - terms.sum()) < 5e-6 * turnover, (
        gear_model, electrical, terms, electrical - terms.sum())
    if gear_model == "physical":
        assert np.all(np.diff(result.gear_loss, axis=0) >= -1e-12)  # a loss in both directions


def test_halving_the_step_changes_the_result_by_less_than_the_tolerance(pendulum, pendulum_run):
    """Halving the RK4 step (about 80 µs -> 40 µs) changes the positions by less than
    1e-7 rad, the currents by less than 1e-3 A and the report's errors by less than 1e-7 rad."""
    half = simulate(pendulum_move(pendulum), pendulum, duration_after_s=0.1,
                    step_s=pendulum_run.step_s / 2)
    assert half.step_s == pytest.approx(pendulum_run.step_s / 2)
    coarse, fine = pendulum_run, half
    np.testing.assert_allclose(fine.t[::2], coarse.t, atol=1e-12)
    assert np.max(np.abs(fine.q[::2] - coarse.q)) < 1e-7
    assert np.max(np.abs(fine.current[::2] - coarse.current)) < 1e-3
    for a, b in zip(coarse.report.joints, fine.report.joints, strict=True):
        assert abs(a.max_error - b.max_error) < 1e-7
        assert abs(a.error_after - b.error_after) < 1e-7


def test_exact_reference_exact_model_tracks_with_vanishing_error(pendulum):
    """An exact reference (a quintic with its exact derivatives), the controller's model exact
    and no limit reached, Coulomb friction compensated by its sign (the true friction of the
    plant on a move whose velocities keep their sign): the only error left comes from the delay
    of the torque, T_c/2 for the zero-order hold plus 1/ω_i for the 1 kHz current loop, and it
    shrinks with it (200 Hz -> 1 kHz: 2.66 ms -> 0.66 ms, at least 3x smaller) to 1e-5 rad."""
    errors = {}
    for rate in (200.0, 1000.0):
        result = simulate(pendulum_move(pendulum, 0.45), pendulum, controller_rate_hz=rate,
                          friction_compensation="sign", duration_after_s=0.0)
        assert not result.report.saturated, rate
        errors[rate] = max(j.max_error for j in result.report.joints)
    assert errors[1000.0] < errors[200.0] / 3, errors
    assert errors[1000.0] < 2e-5, errors


@pytest.fixture(scope="module")
def rotor_plan(tmp_path_factory):
    folder = robot_folder(tmp_path_factory.mktemp("planned"), ROTOR_URDF.format(izz=0.05),
                          {"axis": {**IDEAL, "U": 48.0, "I": 5.0, "L": 5e-3}})
    return emtraj.plan(emtraj.load_robot(folder), [0.0], [1.0], segments=2)


def test_a_plan_is_played_on_its_robot_and_refused_on_another(rotor_plan, tmp_path):
    """The plan's own robot by default; its planned currents are recorded beside the simulated
    ones; a controller with 30 % more inertia tracks worse; another robot is refused."""
    exact = simulate(rotor_plan)
    assert exact.robot is rotor_plan.robot
    assert exact.report.duration == rotor_plan.duration
    assert exact.planned_current is not None and exact.planned_current.shape[1] == 1
    assert np.max(np.abs(exact.planned_current)) == pytest.approx(5.0, rel=1e-3)
    wrong = simulate(rotor_plan, inertia_scale=1.3)
    assert wrong.report.joints[0].rms_error > exact.report.joints[0].rms_error
    other = emtraj.load_robot(robot_folder(tmp_path / "other", ROTOR_URDF.format(izz=0.05),
                                           {"axis": {**IDEAL, "U": 48.0, "I": 5.0, "R": 2.0}}))
    with pytest.raises(SimulationInputError, match="fingerprint"):
        simulate(rotor_plan, other)


# -- inputs ----------------------------------------------------------------------------------------


def test_positions_only_csv_gets_exact_derivatives_of_a_quintic(pendulum, tmp_path):
    """The degree-5 interpolating spline reproduces a quintic polynomial exactly, so q̇ and q̈
    from a positions-only CSV are the polynomial's."""
    t = np.linspace(0.0, 0.4, 41)
    q, qd, qdd = quintic(t, [0.0, 0.0], [0.6, -0.5], 0.4)
    path = tmp_path / "move.csv"
    path.write_text("t,shoulder.q,elbow.q\n" + "".join(
        f"{float(a)!r},{float(b)!r},{float(c)!r}\n"
        for a, b, c in zip(t, q[:, 0], q[:, 1], strict=True)))
    trajectory = read_trajectory_csv(path, pendulum)
    assert "quintic" in trajectory.derivatives
    x = np.linspace(0.0, 0.4, 333)
    got = trajectory.evaluate(x)
    for g, e in zip(got, quintic(x, [0.0, 0.0], [0.6, -0.5], 0.4), strict=True):
        np.testing.assert_allclose(g, e, atol=1e-9)
    after = trajectory.evaluate([0.5])
    np.testing.assert_allclose(after[0], [[0.6, -0.5]], atol=1e-12)
    assert np.all(after[1] == 0) and np.all(after[2] == 0)


def test_payload_and_configuration_map(pendulum):
    """A payload of m at the tool adds m·g·r to the shoulder's gravity torque (arm horizontal,
    r = 0.9 m); the fast configuration map equals
    emtraj.model.dynamics.configuration_from_angles."""
    q = np.zeros(2)
    base = pin.computeGeneralizedGravity(pendulum.model, pendulum.model.createData(), q)
    loaded_model = with_payload(pendulum.model, 2.0)
    loaded = pin.computeGeneralizedGravity(loaded_model, loaded_model.createData(), q)
    g = float(np.linalg.norm(pendulum.model.gravity.linear))
    assert abs(loaded[0] - base[0]) == pytest.approx(2.0 * g * 0.9, rel=1e-12)
    assert abs(loaded[1] - base[1]) == pytest.approx(2.0 * g * 0.4, rel=1e-12)
    mixed = emtraj.load_robot(ROOT / "tests" / "data" / "mixed_joints.urdf")
    theta = np.random.default_rng(7).uniform(-3, 3, mixed.dof)
    np.testing.assert_array_equal(ConfigurationMap(mixed.model)(theta),
                                  emtraj.model.dynamics.configuration_from_angles(mixed.model,
                                  theta))


# -- command line ----------------------------------------------------------------------------------


def write_csv(path: Path, header: str, rows) -> Path:
    path.write_text(header + "\n" + "".join(",".join(repr(float(x)) for x in row) + "\n"
                                            for row in rows))
    return path


@pytest.fixture
def rotor_csv(tmp_path):
    folder = robot_folder(tmp_path / "rotor", ROTOR_URDF.format(izz=0.05),
                          {"axis": {**IDEAL, "U": 48.0, "I": 20.0, "L": 5e-3}})
    t = np.linspace(0.0, 0.3, 31)
    q, qd, _ = quintic(t, [0.0], [1.0], 0.3)
    csv = write_csv(tmp_path / "move.csv", "t,axis.q,axis.qd",
                    np.column_stack([t, q[:, 0], qd[:, 0]]))
    return folder, csv


def test_cli_simulates_a_csv_and_writes_its_files(rotor_csv, tmp_path, capsys):
    folder, csv = rotor_csv
    out_csv, plot = tmp_path / "signals.csv", tmp_path / "tracking.png"
    code = main(["simulate", str(folder), str(csv), "--csv", str(out_csv), "--plot", str(plot),
                 "--summary-json", "--rate", "500"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    joint = summary["joints"][0]
    assert summary["settings"]["controller_rate_hz"] == 500.0
    assert joint["joint"] == "axis" and joint["max_error"] < 1e-3
    assert "qd given" in summary["derivatives"]
    header = out_csv.read_text().splitlines()[0].split(",")
    assert header[:3] == ["t", "axis.q_desired", "axis.q"]
    assert plot.stat().st_size > 10_000


BAD_INPUTS = {
    "joints": ("t,wrist.q\n0,0\n1,1\n", [], "joint 'wrist'"),
    "monotonic": ("t,axis.q,axis.qd\n0,0,0\n0.2,0.5,0\n0.1,1,0\n", [], "not strictly increasing"),
    "nan": ("t,axis.q,axis.qd\n0,0,0\n0.1,nan,0\n0.2,1,0\n", [], "non-finite"),
    "rate": ("t,axis.q,axis.qd\n0,0,0\n0.2,1,0\n", ["--rate", "0"], "controller rate"),
    "bandwidth": ("t,axis.q,axis.qd\n0,0,0\n0.2,1,0\n", ["--bandwidth", "-3"], "bandwidth"),
    "nyquist": ("t,axis.q,axis.qd\n0,0,0\n0.2,1,0\n", ["--bandwidth", "150"], "Nyquist"),
    "current": ("t,axis.q,axis.qd\n0,0,0\n0.2,1,0\n", ["--current-bandwidth", "0"],
                "current-loop bandwidth"),
}


@pytest.mark.parametrize("case", sorted(BAD_INPUTS))
def test_cli_bad_input_is_one_line_exit_2_nothing_written(rotor_csv, tmp_path, case, capsys):
    folder, _ = rotor_csv
    text, flags, words = BAD_INPUTS[case]
    csv = tmp_path / "bad.csv"
    csv.write_text(text)
    out_csv, plot = tmp_path / "out.csv", tmp_path / "out.png"
    plot.write_bytes(b"old")  # an existing output is not clobbered
    code = main(["simulate", str(folder), str(csv), "--csv", str(out_csv), "--plot", str(plot),
                 *flags])
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == 2, (case, captured.err)
    assert len(lines) == 1 and words in lines[0], (case, captured.err)
    assert captured.out == ""
    assert not out_csv.exists() and plot.read_bytes() == b"old"


def test_cli_bad_input_has_no_traceback_in_a_fresh_process(rotor_csv, tmp_path):
    folder, _ = rotor_csv
    csv = tmp_path / "bad.csv"
    csv.write_text(BAD_INPUTS["monotonic"][0])
    run = subprocess.run([sys.executable, "-m", "emtraj.cli", "simulate", str(folder), str(csv)],
                         capture_output=True, text=True, cwd=tmp_path,
                         env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert run.returncode == 2
    assert run.stderr.count("\n") == 1 and "Traceback" not in run.stderr


def test_cli_refuses_a_plan_for_another_robot(rotor_plan, tmp_path, capsys):
    """A plan JSON whose stored fingerprint is not the robot's: one line, exit 2."""
    other = robot_folder(tmp_path / "b", ROTOR_URDF.format(izz=0.05),
                         {"axis": {**IDEAL, "U": 48.0, "I": 5.0, "R": 2.0}})
    plan_file = tmp_path / "plan.json"
    rotor_plan.to_json(plan_file)
    code = main(["simulate", str(other), str(plan_file), "--csv", str(tmp_path / "o.csv")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "fingerprint" in err[0], err
    assert not (tmp_path / "o.csv").exists()


def test_api_rejects_a_step_longer_than_the_controller_period(tmp_path):
    robot = rotor(tmp_path)
    trajectory = DesiredTrajectory.from_arrays([0.0, 0.1], [[0.0], [0.0]], [[0.0], [0.0]],
                                               joint_names=robot.joint_names)
    with pytest.raises(SimulationInputError, match="above the integrator's rate"):
        simulate(trajectory, robot, controller_rate_hz=200.0, step_s=1e-2)
