"""Checking a solution read from a file: every number, and the certificate it carries.

A solution file is data from outside: it may have been edited, truncated, or written by someone
who wants a controller to run an unchecked trajectory. :func:`check_solution_numbers` refuses any
number that a plan emtraj returns cannot hold (non-finite, out of range, inconsistent sizes, a
transfer time beyond :data:`MAX_TRANSFER_TIME`); :func:`check_certificate` re-audits the
trajectory on the robot it is used with and refuses the file when the stored audit is not what
the trajectory gives (one control point moved by 2 rad, a feasible flag set by hand).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import SolutionFileError
from ..model.motors import EFFICIENCY_RANGE, NON_NEGATIVE_RANGE, POSITIVE_RANGE
from ..support.parsing import check_number
from . import keys

if TYPE_CHECKING:
    from ..audit.dense import Audit
    from ..planning.solution import Solution

#: The longest transfer time [s] a solution file may hold: an hour, far beyond any
#: point-to-point move (and what the command line's --max-duration accepts).
MAX_TRANSFER_TIME = 3600.0

#: The accepted range of the friction smoothing ε [rad/s] a file restores (eq. 2b's tanh(q̇/ε)):
#: an infinite ε would remove the Coulomb friction from the dynamics.
FRICTION_SMOOTHING_RANGE = (1e-6, 10.0)

#: The most points of a stored audit grid (the audit of a 1000-segment plan has about 10^5).
MAX_AUDIT_POINTS = 10_000_000

#: How far a waypoint may lie outside the joint's stops [rad or m]: the optimiser's bound
#: tolerance on the control points.
POSITION_TOLERANCE = 1e-6

#: How closely a re-audit must reproduce every stored ratio to the limit [-]: the same
#: computation on the same numbers gives the same ratio up to rounding.
CERTIFICATE_TOLERANCE = 1e-6

#: The accepted range of every :class:`~emtraj.model.motors.MotorParameters` field.
MOTOR_RANGES = {
    "gear_ratio": POSITIVE_RANGE,
    "torque_constant": POSITIVE_RANGE,
    "resistance": POSITIVE_RANGE,
    "inductance": NON_NEGATIVE_RANGE,
    "gear_efficiency": EFFICIENCY_RANGE,
    "current_limit": POSITIVE_RANGE,
    "voltage_limit": POSITIVE_RANGE,
    "current_rate_limit": POSITIVE_RANGE,
    "continuous_current": POSITIVE_RANGE,
    "max_motor_speed": POSITIVE_RANGE,
    "rotor_inertia": NON_NEGATIVE_RANGE,
}


def check_solution_numbers(solution: Solution, where: str) -> None:
    """Every number of a loaded solution finite, in range and of consistent size; ``where`` (the
    file) starts every message of the :class:`~emtraj.errors.SolutionFileError` raised.
    """

    def fail(key: str, problem: str) -> SolutionFileError:
        return SolutionFileError(f"{where}: key '{key}': {problem}")

    def number(value: float, key: str, **bounds) -> float:
        return check_number(float(value), f"{where}: key '{key}'", SolutionFileError, **bounds)

    robot = solution.robot
    n = robot.dof
    duration = number(solution.duration, f"trajectory.{keys.DURATION}", low=0.0, low_open=True,
                      high=MAX_TRANSFER_TIME, unit="s", expected="a transfer time")
    number(solution.mu, f"trajectory.{keys.MU}", low=0.0, high=1.0,
           expected="a weight (eq. 12)")
    for key, value in ((keys.COST, solution.cost), (keys.ENERGY, solution.energy)):
        number(value, f"trajectory.{key}", low=0.0, unit="s", expected="a finite number")
    fractions = np.asarray(solution.knot_fractions, dtype=float)
    if (not np.all(np.isfinite(fractions)) or fractions[0] != 0.0 or fractions[-1] != 1.0
            or not np.all(np.diff(fractions) > 0)):
        raise fail("trajectory.knot_fractions", "expected finite fractions increasing strictly "
                   "from 0 to 1")
    waypoints = np.asarray(solution.waypoints, dtype=float)
    if waypoints.ndim != 2 or waypoints.shape[1] != n:
        raise fail("trajectory.waypoints", f"shape {waypoints.shape}, expected (any, {n})")
    if not np.all(np.isfinite(waypoints)):
        row, joint = np.argwhere(~np.isfinite(waypoints))[0]
        raise fail("trajectory.waypoints", f"waypoint {row} of joint "
                   f"'{robot.joint_names[joint]}' is {float(waypoints[row, joint])!r}, expected a "
                   "finite position [rad or m]")
    lower = np.asarray(robot.lower) - POSITION_TOLERANCE
    upper = np.asarray(robot.upper) + POSITION_TOLERANCE
    outside = (waypoints < lower) | (waypoints > upper)
    if np.any(outside):
        row, joint = np.argwhere(outside)[0]
        raise fail("trajectory.waypoints", f"waypoint {row} puts joint "
                   f"'{robot.joint_names[joint]}' at {waypoints[row, joint]:.6g}, outside its "
                   f"limits [{robot.lower[joint]:.6g}, {robot.upper[joint]:.6g}] (eq. 14a)")
    for name, (low, high) in MOTOR_RANGES.items():
        values = np.broadcast_to(np.asarray(getattr(solution.motors, name), dtype=float), (n,))
        bad = ~(np.isfinite(values) & (values >= low) & (values <= high))
        if low > 0:
            bad |= values <= 0
        if np.any(bad):
            joint = int(np.flatnonzero(bad)[0])
            raise fail(f"motors.{name}", f"joint '{robot.joint_names[joint]}' has "
                       f"{float(values[joint])!r}, expected a number in [{low:g}, {high:g}]")
    _check_audit_numbers(solution.audit, duration, robot.joint_names, where)


def _check_audit_numbers(audit: Audit, duration: float, joints: tuple[str, ...],
                         where: str) -> None:
    def fail(key: str, problem: str) -> SolutionFileError:
        return SolutionFileError(f"{where}: key '{key}': {problem}")

    def number(value: float, key: str, **bounds) -> float:
        return check_number(float(value), f"{where}: key '{key}'", SolutionFileError, **bounds)

    if not 2 <= audit.n_points <= MAX_AUDIT_POINTS:
        raise fail("audit.n_points", f"got {audit.n_points}, expected an integer in "
                   f"[2, {MAX_AUDIT_POINTS}]")
    for key, value in ((keys.COST, audit.cost), (keys.ENERGY, audit.energy)):
        number(value, f"audit.{key}", low=0.0, unit="s", expected="a finite number")
    if not audit.checks:
        raise fail("audit.checks", "empty; expected the worst ratio to every limit")
    for i, check in enumerate(audit.checks):
        if check.joint not in joints:
            raise fail(f"audit.checks[{i}].{keys.JOINT}", f"'{check.joint}' is not a joint of "
                       "the robot")
        number(check.ratio, f"audit.checks[{i}].{keys.RATIO}", low=0.0,
               expected="a finite ratio")
        number(check.time, f"audit.checks[{i}].{keys.TIME}", low=0.0,
               high=duration * (1 + 1e-12), unit="s", expected="a time")


def check_certificate(stored: Audit, recomputed: Audit, where: str) -> None:
    """The stored audit is what the trajectory gives: the same limits checked, every ratio within
    :data:`CERTIFICATE_TOLERANCE`, the same verdict; else a
    :class:`~emtraj.errors.SolutionFileError` naming the first difference.
    """
    def key(check) -> tuple[str, str]:
        return (check.constraint, check.joint)

    saved = {key(c): c for c in stored.checks}
    fresh = {key(c): c for c in recomputed.checks}
    missing = sorted(set(fresh) - set(saved))
    if missing:
        raise SolutionFileError(
            f"{where}: the stored audit does not check the {missing[0][0]} limit of joint "
            f"'{missing[0][1]}'; a solution file must carry the audit of every limit; re-plan"
        )
    for name, check in fresh.items():
        old = saved[name]
        if not abs(check.ratio - old.ratio) <= CERTIFICATE_TOLERANCE * max(1.0, abs(check.ratio)):
            raise SolutionFileError(
                f"{where}: the stored audit says the {name[0]} ratio of joint '{name[1]}' is "
                f"{old.ratio:.6g}, but the trajectory in the file gives {check.ratio:.6g}: the "
                "trajectory is not the one that was audited; re-plan"
            )
    if recomputed.feasible != stored.feasible or not recomputed.feasible:
        worst = (recomputed.violations or (recomputed.worst(),))[0]
        raise SolutionFileError(
            f"{where}: the trajectory in the file exceeds the {worst.constraint} limit of joint "
            f"'{worst.joint}' (ratio {worst.ratio:.6g}); a solution file must hold a feasible "
            "plan; re-plan"
        )
