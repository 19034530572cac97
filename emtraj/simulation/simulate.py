"""Play a trajectory on a simulated robot: plant, amplifiers and the paper's controller (sec. V).

>>> import emtraj
>>> robot = emtraj.load_robot("scara_irccyn")                                 # doctest: +SKIP
>>> result = emtraj.simulate(emtraj.plan(robot, [0, 0.5236], [0.7854, 0]))    # doctest: +SKIP
>>> print(result.report.text())                                               # doctest: +SKIP

The loop, per controller tick (rate f_c, default 200 Hz as the paper's): the computed-torque
controller (:mod:`.controller`) reads q, q̇, updates ∫e and sets each amplifier's current
reference, held until the next tick; the amplifiers (:mod:`.amplifier`, continuous current loops)
set the voltages; the plant (:mod:`.plant`: Pinocchio's ABA with armature, friction with
stiction, motor windings) moves; RK4 (:mod:`.integrator`) integrates it all with a step well
below L/R.

Before the first tick the robot is at rest at q_d(0) (or ``initial_position``) with the current
of the first reference already established (clipped at Ī): the amplifiers have settled on the
first command, as on a robot holding its start pose.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..planning.solution import Solution
from ..support.parsing import check_number
from .amplifier import CurrentLoop
from .controller import ComputedTorqueController, ComputedTorqueGains
from .desired import DesiredTrajectory
from .errors import SimulationInputError
from .files import write_simulation_csv
from .integrator import MAX_STEPS, integration_step, rk4_step
from .models import default_payload_frame, scaled_inertia_model, with_payload
from .plant import DEFAULT_STICK_TIME_CONSTANT, DEFAULT_STICK_VELOCITY, RobotPlant
from .plots import plot_simulation
from .report import SimulationReport, joint_reports

if TYPE_CHECKING:
    from ..model.motors import MotorParameters
    from ..model.robot import Robot

#: Default controller rate [Hz]: the paper's (sec. V).
DEFAULT_CONTROLLER_RATE_HZ = 200.0
#: Default position-loop bandwidth [Hz]: triple pole at −2π·10 rad/s, ω·T_c = 0.31 rad at 200 Hz.
DEFAULT_BANDWIDTH_HZ = 10.0
#: Default current-loop bandwidth [Hz] of the amplifiers (servo drives: 1 to 3 kHz).
DEFAULT_CURRENT_LOOP_BANDWIDTH_HZ = 1000.0
#: Default time simulated after the end of the move [s] (the paper's figures show T_f + 0.2 s).
DEFAULT_DURATION_AFTER_S = 0.2


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """The simulated signals, one row per integration step (times ``t`` [s]), with the report.

    Every 2-D array is (n_samples, n_joints), in the robot's joint order.
    """

    robot: Robot
    trajectory: DesiredTrajectory
    report: SimulationReport
    t: np.ndarray
    q_desired: np.ndarray
    qd_desired: np.ndarray
    qdd_desired: np.ndarray
    q: np.ndarray
    """Simulated joint positions [rad or m]."""
    qd: np.ndarray
    """Simulated joint velocities [rad/s or m/s]."""
    current: np.ndarray
    """Motor currents I [A]."""
    current_reference: np.ndarray
    """The controller's current reference I_ref [A] before the amplifier's clipping."""
    voltage: np.ndarray
    """Applied voltages U [V] (within ±Ū)."""
    voltage_asked: np.ndarray
    """The voltage U* [V] the current loop asked for; |U*| > Ū: saturated."""
    motor_torque: np.ndarray
    """Γ_m [N·m or N] the gear delivers to the joint."""
    friction_torque: np.ndarray
    """Friction F_v·q̇ + f_c [N·m or N] opposing the joint."""
    command_torque: np.ndarray
    """Γ [N·m or N] of the computed-torque law (held over each controller period)."""
    electrical_energy: np.ndarray
    """∫U·I dt [J] since t = 0: the energy each amplifier delivered (integrated with the state)."""
    copper_loss: np.ndarray
    """∫R·I² dt [J]: the energy turned to heat in the windings."""
    gear_loss: np.ndarray
    """∫(K·N·I − Γ_m)·q̇ dt [J]: the gear loss (see :mod:`.plant` for its sign)."""
    friction_loss: np.ndarray
    """∫(F_v·q̇ + f_c)·q̇ dt [J]: the energy friction took."""
    planned_t: np.ndarray | None
    """Times [s] of the plan's own current and voltage (an emtraj plan played as planned)."""
    planned_current: np.ndarray | None
    planned_voltage: np.ndarray | None
    wall_time_s: float
    """Wall time [s] the integration took."""

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The robot's joints, in the order of every array's columns."""
        return tuple(self.robot.joint_names)

    @property
    def step_s(self) -> float:
        """The integration step h [s]."""
        return float(self.report.settings["step_s"])

    @property
    def error(self) -> np.ndarray:
        """Tracking error q_d − q [rad or m]."""
        return self.q_desired - self.q

    def to_csv(self, path: str | os.PathLike, rate_hz: float = 1000.0):
        """Write the signals at about ``rate_hz`` [Hz] (every k-th step); see :mod:`.files`."""
        return write_simulation_csv(self, path, rate_hz)

    def plot(self, path: str | os.PathLike | None = None):
        """Figure like the paper's Figs. 9–12 (see :func:`.plots.plot_simulation`)."""
        return plot_simulation(self, path)


def simulate(
    trajectory: Solution | DesiredTrajectory,
    robot: Robot | None = None,
    *,
    controller_rate_hz: float = DEFAULT_CONTROLLER_RATE_HZ,
    bandwidth_hz: float = DEFAULT_BANDWIDTH_HZ,
    current_loop_bandwidth_hz: float = DEFAULT_CURRENT_LOOP_BANDWIDTH_HZ,
    integral: bool = True,
    inertia_scale: float = 1.0,
    payload: float | None = None,
    payload_frame: str | None = None,
    duration_after_s: float = DEFAULT_DURATION_AFTER_S,
    step_s: float | None = None,
    friction_compensation: str = "model",
    gear_model: str = "emtraj",
    anti_windup: bool = True,
    initial_position=None,
    stick_velocity: float = DEFAULT_STICK_VELOCITY,
) -> SimulationResult:
    """Play ``trajectory`` (an emtraj :class:`~emtraj.Solution` or a
    :class:`DesiredTrajectory`) on the simulated ``robot`` (default: the plan's robot).

    - ``controller_rate_hz`` [Hz]: the computed-torque controller's rate (zero-order hold).
    - ``bandwidth_hz`` [Hz]: the closed-loop poles at −2π·f (critical damping; triple pole with
      ``integral``, double without); below the controller's Nyquist rate and the current loop's.
    - ``current_loop_bandwidth_hz`` [Hz]: the amplifiers' current loops.
    - ``inertia_scale``: the controller's M̂, Ĉ, Ĝ from the URDF's inertial parameters times this
      factor (1: exact model). ``payload`` [kg]: a point mass at ``payload_frame`` (default the
      last frame, the tool) that the robot carries and the controller does not know of.
    - ``duration_after_s`` [s]: simulated after T_f, holding the goal.
    - ``step_s`` [s]: the RK4 step (default: see :mod:`.integrator`).
    - ``friction_compensation``: ``"model"``, ``"sign"`` or ``"none"`` (:mod:`.controller`);
      ``gear_model``: ``"emtraj"`` or ``"physical"`` (:mod:`.plant`).
    - ``initial_position`` [rad or m]: where the robot starts at rest (default q_d(0)).
    - ``stick_velocity`` [rad/s or m/s]: half-width δ of the stick band (:mod:`.plant`).
    """
    desired, robot = _desired_and_robot(trajectory, robot)
    motors = robot.motor_parameters
    _check_rates(controller_rate_hz, bandwidth_hz, current_loop_bandwidth_hz, duration_after_s)
    options = _Options(
        controller_rate_hz=controller_rate_hz, bandwidth_hz=bandwidth_hz,
        current_loop_bandwidth_hz=current_loop_bandwidth_hz, integral=integral,
        inertia_scale=inertia_scale, payload=payload, payload_frame=payload_frame,
        duration_after_s=duration_after_s, step_s=step_s,
        friction_compensation=friction_compensation, gear_model=gear_model,
        anti_windup=anti_windup, stick_velocity=stick_velocity,
    )
    loop = _ClosedLoop.build(robot, motors, desired.duration, options)
    t = np.arange(loop.steps + 1) * loop.h
    q_des, qd_des, qdd_des = desired.evaluate(t)
    q0, v0 = _start(initial_position, robot, q_des, qd_des)
    record, wall = loop.run(q0, v0, q_des, qd_des, qdd_des)
    return _result(desired, robot, motors, loop, options, t, (q_des, qd_des, qdd_des), record,
                   wall)


def _check_rates(controller_rate_hz: float, bandwidth_hz: float,
                 current_loop_bandwidth_hz: float, duration_after_s: float) -> None:
    """A :class:`SimulationInputError` for a bad rate or time of :func:`simulate`."""
    for name, value in (("controller rate", controller_rate_hz),
                        ("position-loop bandwidth", bandwidth_hz),
                        ("current-loop bandwidth", current_loop_bandwidth_hz)):
        check_number(value, name, SimulationInputError, low=0.0, low_open=True, unit="Hz",
                     expected="a rate")
    if not bandwidth_hz < controller_rate_hz / 2:
        raise SimulationInputError(
            f"position-loop bandwidth {bandwidth_hz:g} Hz is above the Nyquist rate "
            f"{controller_rate_hz / 2:g} Hz of the {controller_rate_hz:g} Hz controller; expected "
            "a bandwidth well below half the controller rate"
        )
    if not bandwidth_hz < current_loop_bandwidth_hz:
        raise SimulationInputError(
            f"position-loop bandwidth {bandwidth_hz:g} Hz is not below the current-loop "
            f"bandwidth {current_loop_bandwidth_hz:g} Hz; the inner loop must be the faster"
        )
    check_number(duration_after_s, "time after the move", SimulationInputError, low=0.0,
                 unit="s", expected="a time")


@dataclass(frozen=True)
class _Options:
    """The settings :func:`simulate` was given (see its docstring), but the initial position."""

    controller_rate_hz: float
    bandwidth_hz: float
    current_loop_bandwidth_hz: float
    integral: bool
    inertia_scale: float
    payload: float | None
    payload_frame: str | None
    duration_after_s: float
    step_s: float | None
    friction_compensation: str
    gear_model: str
    anti_windup: bool
    stick_velocity: float


@dataclass(frozen=True, eq=False)
class _ClosedLoop:
    """The plant, amplifiers and controller of a run, and its time steps."""

    plant: RobotPlant
    controller: ComputedTorqueController
    amplifier: CurrentLoop
    gains: ComputedTorqueGains
    period: float
    """The controller period T_c [s]."""
    h: float
    """The integration step [s]."""
    per_period: int
    """Integration steps per controller period."""
    ticks: int
    """Controller periods simulated (the last tick, at ``ticks`` · T_c, is recorded too)."""
    payload_kg: float

    @property
    def steps(self) -> int:
        """Integration steps simulated."""
        return self.ticks * self.per_period

    @classmethod
    def build(cls, robot: Robot, motors: MotorParameters, duration: float,
              options: _Options) -> _ClosedLoop:
        """The loop that plays a move of ``duration`` [s] on ``robot`` with ``options``;
        SimulationInputError for a step, or a number of steps, the integrator cannot take.
        """
        payload, payload_frame = options.payload, options.payload_frame
        payload_kg = 0.0 if payload is None else float(payload)

        gains = ComputedTorqueGains.critically_damped(options.bandwidth_hz,
                                                      integral=options.integral)
        period = 1.0 / options.controller_rate_hz
        amplifier = CurrentLoop.from_motors(motors, options.current_loop_bandwidth_hz)
        h, per_period = integration_step(period, motors, amplifier.omega, options.step_s)
        ticks = max(1, math.ceil((duration + options.duration_after_s) / period - 1e-9))
        steps = ticks * per_period
        if steps > MAX_STEPS:
            raise SimulationInputError(
                f"the simulation would take {steps} integration steps of {h:g} s (more than "
                f"{MAX_STEPS}); shorten the trajectory, lower the current-loop bandwidth or pass "
                "a larger step_s"
            )

        plant_model = robot.model if not payload_kg else with_payload(robot.model, payload_kg,
                                                                       payload_frame)
        plant = RobotPlant(
            plant_model, motors, robot.coulomb_friction, robot.viscous_friction,
            gear_model=options.gear_model, stick_velocity=options.stick_velocity,
            stick_time_constant=max(DEFAULT_STICK_TIME_CONSTANT, 5 * h),
        )
        controller = ComputedTorqueController(
            scaled_inertia_model(robot.model, options.inertia_scale), gains, motors,
            robot.coulomb_friction, robot.viscous_friction, robot.friction_smoothing, period,
            friction_compensation=options.friction_compensation,
            anti_windup=options.anti_windup,
        )
        return cls(plant, controller, amplifier, gains, period, h, per_period, ticks,
                   payload_kg)

    def run(self, q0: np.ndarray, v0: np.ndarray, q_des: np.ndarray, qd_des: np.ndarray,
            qdd_des: np.ndarray) -> tuple[dict[str, np.ndarray], float]:
        """Integrate from q0, v0 (the current of the first reference established) along the
        desired signals at the integration steps: the recorded signals (the keyword arrays of
        :class:`SimulationResult`) and the wall time [s] the integration took.
        """
        plant, controller, amplifier = self.plant, self.controller, self.amplifier
        h, per_period, ticks, steps = self.h, self.per_period, self.ticks, self.steps
        n = len(q0)
        record = {name: np.empty((steps + 1, n)) for name in (
            "current_reference", "voltage", "voltage_asked", "motor_torque", "friction_torque",
            "command_torque")}

        began = time.perf_counter()
        x = np.concatenate([q0, v0, np.zeros(5 * n)]).astype(float)
        saturated = np.zeros(n, dtype=bool)
        target = np.zeros(n)
        limit = amplifier.current_limit
        stage: dict[str, np.ndarray] = {}

        resistance, back_emf = amplifier.resistance, amplifier.back_emf

        def rates(y: np.ndarray) -> np.ndarray:
            """d/dt of x = (q, q̇, I, E_el, E_cu, E_gear, E_f): the state and four energies [J]."""
            v, i = y[n:2 * n], y[2 * n:3 * n]
            voltage, asked = amplifier.voltage(target, i, v)
            d = plant.derivatives(y[:n], v, i, voltage)
            stage["voltage"], stage["asked"] = voltage, asked
            stage["drive"], stage["friction"] = d.motor_torque, d.friction_torque
            return np.concatenate((v, d.acceleration, d.current_rate, voltage * i,
                                   resistance * i * i, (back_emf * i - d.motor_torque) * v,
                                   d.friction_torque * v))

        states = np.empty((steps + 1, 7 * n))
        for k in range(ticks + 1):
            index = k * per_period
            reference, command = controller.current_reference(
                x[:n], x[n:2 * n], q_des[index], qd_des[index], qdd_des[index], saturated)
            target = amplifier.target(reference)
            if k == 0:
                x[2 * n:3 * n] = target
            for i in range(index, index + (per_period if k < ticks else 1)):
                first = rates(x)
                states[i] = x
                record["current_reference"][i] = reference
                record["command_torque"][i] = command
                record["voltage"][i] = stage["voltage"]
                record["voltage_asked"][i] = stage["asked"]
                record["motor_torque"][i] = stage["drive"]
                record["friction_torque"][i] = stage["friction"]
                if k < ticks:
                    x = rk4_step(rates, x, h, first)
            last = index + per_period - 1 if k < ticks else index
            saturated = (np.abs(record["voltage_asked"][last]) > amplifier.voltage_limit) | (
                np.abs(reference) > limit)
        for column, name in enumerate(("q", "qd", "current", "electrical_energy", "copper_loss",
                                       "gear_loss", "friction_loss")):
            record[name] = states[:, column * n:(column + 1) * n]
        return record, time.perf_counter() - began


def _start(position, robot: Robot, q_des: np.ndarray,
           qd_des: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(q, q̇) at t = 0: the desired ones, or at rest at ``position`` (``initial_position``)."""
    if position is None:
        return q_des[0], qd_des[0]
    return _initial(position, robot), np.zeros(robot.dof)


def _result(desired: DesiredTrajectory, robot: Robot, motors: MotorParameters,
            loop: _ClosedLoop, options: _Options, t: np.ndarray,
            signals: tuple[np.ndarray, np.ndarray, np.ndarray], record: dict[str, np.ndarray],
            wall: float) -> SimulationResult:
    """The result of a run: its signals (``signals``: q_d, q̇_d, q̈_d at the times ``t``),
    the report and, for an emtraj plan played as planned, the plan's own current and voltage.
    """
    q_des, qd_des, qdd_des = signals
    amplifier, gains, payload_kg = loop.amplifier, loop.gains, loop.payload_kg
    limit = amplifier.current_limit
    target_rate = amplifier.omega * (
        np.minimum(np.maximum(record["current_reference"], -limit), limit) - record["current"])
    settings = {
        "controller_rate_hz": float(options.controller_rate_hz),
        "bandwidth_hz": float(options.bandwidth_hz),
        "kp": gains.kp, "kd": gains.kd, "ki": gains.ki, "integral": bool(options.integral),
        "current_loop_bandwidth_hz": float(options.current_loop_bandwidth_hz),
        "step_s": loop.h, "steps_per_controller_period": loop.per_period,
        "inertia_scale": float(options.inertia_scale), "payload_kg": payload_kg,
        "payload_frame": (options.payload_frame or default_payload_frame(robot.model))
        if payload_kg else None,
        "friction_compensation": options.friction_compensation,
        "gear_model": options.gear_model, "anti_windup": bool(options.anti_windup),
        "stick_velocity": float(options.stick_velocity),
        "time_scale": desired.speed, "wall_time_s": wall,
    }
    after = min(options.duration_after_s, loop.ticks * loop.period - desired.duration)
    report = SimulationReport(
        source=desired.source, derivatives=desired.derivatives, duration=desired.duration,
        after=after, settings=settings,
        joints=joint_reports(
            robot.joint_names, t, q_des - record["q"], record["current"], record["voltage"],
            record["voltage_asked"], record["current_reference"], target_rate, record["qd"],
            record["q"], record["electrical_energy"], record["copper_loss"],
            duration=desired.duration, after=after, step=loop.h,
            motors=motors, lower=robot.lower, upper=robot.upper,
        ),
    )
    planned_t = planned_current = planned_voltage = None
    if desired.solution is not None and desired.speed == 1.0:
        planned_t = np.arange(loop.ticks + 1) * loop.period
        samples = desired.solution.evaluate(planned_t)
        planned_current, planned_voltage = samples.current, samples.voltage
    return SimulationResult(
        robot=robot, trajectory=desired, report=report, t=t, q_desired=q_des,
        qd_desired=qd_des, qdd_desired=qdd_des, planned_t=planned_t,
        planned_current=planned_current, planned_voltage=planned_voltage, wall_time_s=wall,
        **record,
    )


def _desired_and_robot(trajectory, robot) -> tuple[DesiredTrajectory, Robot]:
    if isinstance(trajectory, Solution):
        planned_for = trajectory.robot
        if robot is None:
            robot = planned_for
        elif robot is not planned_for:
            if tuple(robot.joint_names) != tuple(planned_for.joint_names):
                raise SimulationInputError(
                    f"the plan is for the joints ({', '.join(planned_for.joint_names)}), but "
                    f"robot '{robot.source}' has ({', '.join(robot.joint_names)})"
                )
            if robot.fingerprint() != planned_for.fingerprint():
                raise SimulationInputError(
                    f"the plan was made for robot '{planned_for.source}' (fingerprint "
                    f"{planned_for.fingerprint()[:12]}…), not for robot '{robot.source}' "
                    f"(fingerprint {robot.fingerprint()[:12]}…): their URDF or motor table "
                    "differ; re-plan for this robot, or simulate the plan's own robot"
                )
        return DesiredTrajectory.from_solution(trajectory), robot
    if not isinstance(trajectory, DesiredTrajectory):
        raise SimulationInputError(
            f"cannot simulate a {type(trajectory).__name__}; expected an emtraj Solution or a "
            "DesiredTrajectory (DesiredTrajectory.from_arrays, read_trajectory_csv)"
        )
    if robot is None:
        raise SimulationInputError(
            f"{trajectory.source}: a sampled trajectory needs the robot to play it on (robot=)"
        )
    if tuple(trajectory.joint_names) != tuple(robot.joint_names):
        raise SimulationInputError(
            f"{trajectory.source}: the trajectory's joints ({', '.join(trajectory.joint_names)}) "
            f"are not robot '{robot.name}''s ({', '.join(robot.joint_names)})"
        )
    return trajectory, robot


def _initial(position, robot: Robot) -> np.ndarray:
    values = np.asarray(position, dtype=float).reshape(-1)
    if values.shape != (robot.dof,) or not np.all(np.isfinite(values)):
        raise SimulationInputError(
            f"initial position {position!r}: expected {robot.dof} finite joint values for "
            f"({', '.join(robot.joint_names)})"
        )
    return values
