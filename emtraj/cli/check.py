"""``emtraj check ROBOT``: load a robot, validate its URDF and motor table, print its limits, its
motors and amplifiers, and the sizing figures beside the URDF's (:mod:`emtraj.drives.sizing`).
"""

from __future__ import annotations

import argparse
import math
import sys

from ..drives.sizing import sizing_report
from .common import MOTORS_HELP, ROBOT_HELP, add_command, add_lock, robot_of

EXAMPLE = "example:\n  emtraj check robots/scara_irccyn\n  emtraj check example-robot-data:ur5"


def register(commands) -> None:
    """Add the ``check`` subcommand to the ``emtraj`` parser's subcommands."""
    sub = add_command(commands, "check", "load a robot, validate its URDF and motor table, "
                      "print its limits", EXAMPLE)
    sub.add_argument("robot", help=ROBOT_HELP)
    sub.add_argument("--motors", help=MOTORS_HELP)
    sub.add_argument("--strict", action="store_true",
                     help="treat the sizing warnings as errors (exit status 2)")
    add_lock(sub)


def run(args: argparse.Namespace) -> int:
    """Run ``emtraj check``: 0, or 2 with --strict when the sizing has warnings."""
    robot = robot_of(args)
    print(f"{robot.name}: {robot.dof} joints, URDF {robot.urdf_path}")
    for lock in robot.locked:
        print(f"locked: {lock.joint} = {lock.value:g}"
              + (f" (with its leader {lock.mimics})" if lock.mimics else ""))
    for mimic in robot.mimics:
        print(f"mimic: {mimic.follower} = {mimic.multiplier:g} · {mimic.leader} "
              f"+ {mimic.offset:g}, planned with its leader")
    print(f"motor table: {robot.motors.source if robot.motors else 'none'}")
    print(f"friction model: {robot.friction.describe()}")
    _print_limits(robot)
    report = sizing_report(robot)
    if robot.motors is None:
        _print_sizing_warnings(report)
        print("\nno motor table: the robot can be inspected but not planned for; "
              "`emtraj motors init` drafts one")
        return _sizing_status(report, args.strict)
    _print_motors(robot)
    _print_sizing(report)
    return _sizing_status(report, args.strict)


def _print_limits(robot) -> None:
    """The URDF's limits and the friction of every joint."""
    header = (f"{'joint':<22}{'kind':<11}{'lower':>9}{'upper':>9}{'v_max':>9}{'effort':>9}"
              f"{'F_c':>7}{'F_v':>7}")
    print("\nlimits (rad, rad/s, N·m from the URDF; friction at the joint)")
    print(header)
    for j, name in enumerate(robot.joint_names):
        print(f"{name:<22}{robot.joint_kinds[j]:<11}{robot.lower[j]:>9.4g}{robot.upper[j]:>9.4g}"
              f"{_limit(robot.velocity_limit[j]):>9}{_limit(robot.effort_limit[j]):>9}"
              f"{robot.coulomb_friction[j]:>7.3g}{robot.viscous_friction[j]:>7.3g}")


def _print_motors(robot) -> None:
    """The motor table: motors, then amplifiers and what the joint gets."""
    print("\nmotors (N, J_m kg·m², R Ω, L H, K N·m/A, currents A, speed rad/s at the motor)")
    print(f"{'joint':<22}{'N':>7}{'J_m':>10}{'R':>8}{'L':>9}{'K':>8}{'I_p':>8}{'I_c':>8}"
          f"{'speed':>8}")
    for m in robot.motors.motors:
        print(f"{m.joint:<22}{m.gear_ratio:>7.4g}{m.rotor_inertia:>10.3g}{m.resistance:>8.4g}"
              f"{m.inductance:>9.3g}{m.torque_constant:>8.4g}{m.peak_current:>8.4g}"
              f"{m.continuous_current:>8.4g}{m.max_motor_speed:>8.4g}")
    print("\namplifiers (A, V, A/s) and what the joint gets (N·m, rad/s)")
    print(f"{'joint':<22}{'I_A':>8}{'U_A':>8}{'U_nom':>8}{'dI_A':>9}{'I_bar':>8}{'U_bar':>8}"
          f"{'cont. τ':>9}{'short τ':>9}{'speed':>8}")
    for m in robot.motors.motors:
        a = m.amplifier
        print(f"{m.joint:<22}{a.max_current:>8.4g}{a.max_voltage:>8.4g}{a.nominal_voltage:>8.4g}"
              f"{a.max_current_rate:>9.3g}{m.current_limit:>8.4g}{m.voltage_limit:>8.4g}"
              f"{m.continuous_joint_torque:>9.4g}{m.peak_joint_torque:>9.4g}"
              f"{m.joint_speed_limit:>8.4g}")


def _print_sizing(report) -> None:
    """The sizing figures beside the URDF's (emtraj.drives.sizing), then the warnings."""
    print(f"\nsizing (N·m, rad/s, kg·m²; N, m/s, kg for prismatic joints); link inertia and "
          f"gravity over {report.survey.samples} configurations")
    print(f"{'joint':<22}{'J_m·N²':>9}{'max M_jj':>10}{'short τ':>9}{'cont. τ':>9}{'effort':>9}"
          f"{'speed':>8}{'v_max':>8}{'max|G|':>10}{'hold':>8}")
    for j in report.joints:
        hold = "-" if j.hold_margin == math.inf else f"{j.hold_margin:.3g}x"
        print(f"{j.joint:<22}{j.reflected_inertia:>9.3g}{j.link_inertia:>10.3g}"
              f"{j.peak_torque:>9.4g}{j.continuous_torque:>9.4g}{j.urdf_effort:>9.4g}"
              f"{j.speed_limit:>8.4g}{j.urdf_velocity:>8.4g}{j.worst_gravity:>10.3g}{hold:>8}")
    _print_sizing_warnings(report)


def _print_sizing_warnings(report) -> None:
    if not report.warnings:
        print("\nsizing: no warnings")
        return
    print(f"\nsizing warnings ({len(report.warnings)}; figures off by more than the factors "
          "of emtraj/drives/sizing.py):")
    by_message: dict[str, list[str]] = {}
    for w in report.warnings:
        by_message.setdefault(w.message, []).append(w.joint or "")
    for message, joints in by_message.items():
        named = ", ".join(j for j in joints if j)
        print(f"  warning: {named + ': ' if named else ''}{message}")


def _sizing_status(report, strict: bool) -> int:
    if strict and report.warnings:
        print(f"emtraj: error: --strict: {len(report.warnings)} sizing warnings", file=sys.stderr)
        return 2
    return 0


def _limit(value: float) -> str:
    """A URDF velocity or effort limit for the table: 'none' where the URDF gives none (or 0)."""
    return f"{value:.4g}" if math.isfinite(value) else "none"
