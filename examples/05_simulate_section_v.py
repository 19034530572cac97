"""Play plans on the simulated robot, as the paper's section V played them on the real SCARA.

For the SCARA's task 3 (Table 2) and one UR5 move, four trajectories go through the same motors,
amplifiers (1 kHz current loops, limits Ī, Ū, dĪ_A) and computed-torque controller (200 Hz,
10 Hz critically damped triple pole):

(a) emtraj's minimum-time plan (μ = 1): it rides the motors' short-term limits;
(b) the same plan, the controller's inertial parameters 10 % too large (model error);
(c) the same plan played 10 % faster (time-scaled: it needs more voltage and current);
(d) TOPP-RA's time-optimal parameterisation of the straight joint-space line under the joint
    torque bounds K·Ī·N·η and joint speed bounds q̄̇_m/N (no voltage or current-rate model).

It prints, per case, the worst joint's tracking errors and the amplifiers' saturation, and writes
the tracking figures to the output folder (a temporary one unless ``--out`` is given)::

    MPLBACKEND=Agg python examples/05_simulate_section_v.py [--out DIR] [--only scara]

Expect (c) and (d) to saturate the amplifiers and track worse than (a); (a) to track within a
fraction of a milliradian with the error decaying after T_f. The UR5 part takes most of the time
(six joints, a 28 µs step for its 0.56 ms electrical time constant).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import toppra
import toppra.algorithm
import toppra.constraint

import emtraj
from emtraj.model import dynamics
from emtraj.planning.paper import TASKS
from emtraj.simulation import DesiredTrajectory, SimulationResult, simulate
from emtraj.simulation.plots import plot_comparison

ROBOTS = Path(__file__).resolve().parent.parent / "robots"

MOVES = {
    "scara": ("scara_irccyn", TASKS[3][0], TASKS[3][1], None),
    "ur5": ("ur5", (0.0, -1.4, 2.4, -1.57, -1.57, 0.0), (0.5, -0.9, 1.9, -1.57, -1.57, 0.0), 3),
}


def toppra_line(robot: emtraj.Robot, start, goal) -> DesiredTrajectory:
    """TOPP-RA's time-optimal parameterisation of the straight line start -> goal under joint
    torque bounds K·Ī·N·η (less the viscous torque at the speed bound, which TOPP-RA's
    a·s̈ + b·ṡ² + c form cannot hold) with Coulomb friction as its dry friction, and joint speed
    bounds q̄̇_m/N. The rigid-body torque (armature included) is Pinocchio's RNEA. The result is
    TOPP-RA's C² cubic spline in time, evaluated exactly."""
    motors = robot.motor_parameters
    torque = motors.torque_constant * motors.current_limit * motors.gear_ratio \
        * motors.gear_efficiency
    speed = motors.max_motor_speed / motors.gear_ratio
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    direction = goal - start
    moving = np.abs(direction) > 0
    path_speed = np.min(speed[moving] / np.abs(direction[moving]))
    available = torque - robot.viscous_friction * np.abs(direction) * path_speed
    model, data = robot.model, robot.model.createData()

    def inverse_dynamics(q, qd, qdd):
        config = dynamics.configuration_from_angles(model, q)
        return np.array(pin.rnea(model, data, config, qd, qdd))

    constraints = [
        toppra.constraint.JointVelocityConstraint(np.column_stack([-speed, speed])),
        toppra.constraint.JointTorqueConstraint(
            inverse_dynamics, np.column_stack([-available, available]),
            np.asarray(robot.coulomb_friction, float),
        ),
    ]
    line = toppra.SplineInterpolator([0.0, 1.0], np.vstack([start, goal]))
    algorithm = toppra.algorithm.TOPPRA(constraints, line, gridpoints=np.linspace(0, 1, 401),
                                        parametrizer="ParametrizeSpline")
    result = algorithm.compute_trajectory(0.0, 0.0)
    if result is None:
        raise RuntimeError("TOPP-RA found no parameterisation of the line")
    spline = result.cspl  # scipy CubicSpline in time

    def evaluate(t):
        return spline(t), spline(t, 1), spline(t, 2)

    return DesiredTrajectory(
        joint_names=robot.joint_names, duration=float(result.duration),
        source=f"TOPP-RA straight line (torque and speed bounds, T_f = {result.duration:.4f} s)",
        derivatives="exact, from TOPP-RA's cubic spline", evaluator=evaluate,
    )


def cases(robot: emtraj.Robot, start, goal, segments) -> dict[str, DesiredTrajectory | tuple]:
    began = time.perf_counter()
    solution = emtraj.plan(robot, start, goal, mu=1.0, segments=segments)
    print(f"  emtraj plan: T_f = {solution.duration:.4f} s "
          f"({time.perf_counter() - began:.1f} s to plan)", file=sys.stderr)
    planned = DesiredTrajectory.from_solution(solution)
    return {
        "(a) emtraj plan": (solution, {}),
        "(b) +10 % inertia in the controller": (solution, {"inertia_scale": 1.1}),
        "(c) plan played 10 % faster": (planned.time_scaled(1.1), {}),
        "(d) TOPP-RA, torque + speed bounds": (toppra_line(robot, start, goal), {}),
    }


def row(label: str, result: SimulationResult) -> str:
    joints = result.report.joints
    worst = {
        "max": max(j.max_error for j in joints), "rms": max(j.rms_error for j in joints),
        "end": max(j.error_at_end for j in joints), "after": max(j.error_after for j in joints),
        "usat": max(j.voltage_saturated_s for j in joints),
        "isat": max(j.current_saturated_s for j in joints),
        "i": max(j.peak_current / j.current_limit for j in joints),
        "u": max(j.peak_voltage / j.voltage_limit for j in joints),
    }
    return (f"| {label:<36} | {result.report.duration:6.3f} | {1e3 * worst['max']:8.3f} | "
            f"{1e3 * worst['rms']:8.3f} | {1e3 * worst['end']:8.3f} | "
            f"{1e3 * worst['after']:9.3f} | "
            f"{1e3 * worst['usat']:7.1f} | {1e3 * worst['isat']:7.1f} | {worst['i']:5.2f} | "
            f"{worst['u']:5.2f} | {result.wall_time_s:6.1f} |")


HEADER = (
    "| case                                 | T_f [s] | max e [mrad] | rms e [mrad] | "
    "e(T_f) [mrad] | e(T_f+0.2) [mrad] | U sat [ms] | I sat [ms] | I/Ī | U/Ū | wall [s] |\n"
    "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="folder for the figures (default: a temporary folder)")
    parser.add_argument("--only", choices=sorted(MOVES), help="only this robot")
    args = parser.parse_args(argv)
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="emtraj_simulate_"))
    out.mkdir(parents=True, exist_ok=True)
    for name, (folder, start, goal, segments) in MOVES.items():
        if args.only and name != args.only:
            continue
        robot = emtraj.load_robot(ROBOTS / folder)
        print(f"\n{robot.name}: {start} -> {goal}")
        results, labels = [], []
        print(HEADER)
        for label, (trajectory, options) in cases(robot, start, goal, segments).items():
            result = simulate(trajectory, robot, **options)
            results.append(result)
            labels.append(label)
            print(row(label, result), flush=True)
        worst = [max(j.max_error for j in r.report.joints) for r in results]
        flags = ", ".join(f"{label[:3]} {r.report.saturated}"
                          for label, r in zip(labels, results, strict=True))
        print(f"  (c) and (d) track worse than (a): {worst[2] > worst[0] and worst[3] > worst[0]}"
              f"; saturated: {flags}")
        plot_comparison(results, labels, out / f"simulate_{name}.png")
        results[0].plot(out / f"simulate_{name}_a_tracking.png")
        print(f"  wrote {out / f'simulate_{name}.png'} and "
              f"{out / f'simulate_{name}_a_tracking.png'}")
        per_second = [r.wall_time_s / r.t[-1] for r in results]
        print(f"  wall time per simulated second: {np.mean(per_second):.2f} s "
              f"(step {results[0].step_s * 1e6:.1f} µs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
