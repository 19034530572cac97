"""Is a motor table sized for its robot? Per-joint figures beside the URDF's, and warnings.

A motor table can be valid (every field present and positive) and still be wrong for its robot: a
rotor inertia copied from the wrong catalogue line, a gear ratio off by a unit, a continuous
current that cannot hold the arm against gravity, or URDF limits that are placeholders. This
module surveys the joint ranges once (:func:`survey_joint_ranges`: gravity torque and the links'
inertia on sampled configurations) and sets, joint by joint (:func:`sizing_report`),

- the reflected rotor inertia J_m·N² (eq. 5) next to the largest diagonal entry of the links'
  mass matrix M(q) over the joint range (Pinocchio's CRBA, armature excluded);
- the short-term joint torque K·Ī·N·η and the continuous one K·Ī_c·N·η next to the URDF effort;
- the motor-speed bound expressed at the joint, q̄̇_m/N (eqs. 3a, 8), next to the URDF velocity;
- the gravity hold margin K·Ī_c·N·η / max|G(q)| at the worst sampled configuration;

and warns (never raises) when a figure is off by more than the factors below. Everything is pure:
a :class:`SizingReport` of frozen dataclasses that the command line prints.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..model.dynamics import configuration_from_angles
from ..model.robot import Robot

#: Random configurations sampled uniformly in the joint ranges for the survey (seeded).
SURVEY_SAMPLES = 4096
#: Seed of the survey's random configurations, so that a survey is reproducible.
SURVEY_SEED = 0
#: The corners of the joint box (every joint at a limit) are added up to this many joints (2^n).
SURVEY_MAX_CORNER_JOINTS = 10
#: Range [rad] sampled for a continuous joint (no limits): one full turn.
CONTINUOUS_RANGE = (-math.pi, math.pi)

#: Reflected inertia warning, first condition: J_m·N² more than this many times the largest
#: M_jj of the links. Wrist joints of real geared arms reflect 5-20x their (tiny) link inertia
#: (the shipped UR5 and Panda tables: up to 7x and 12x), so the ratio alone does not condemn.
REFLECTED_INERTIA_FACTOR = 10.0
#: Reflected inertia warning, second condition [s]: the rotor alone (no link) needs more than this
#: to reach the joint's top speed q̄̇_m/N at the short-term torque K·Ī·N·η; a rotor that slow
#: dominates every move shorter than a few seconds (1e-5 kg m² behind 345:1 on an SO-101 servo:
#: 1.9 s). Geared arm joints take milliseconds (UR5, Panda arm joints < 0.02 s).
ROTOR_ACCELERATION_TIME = 0.1
#: The short-term joint torque K·Ī·N·η should be within this factor of the URDF effort either
#: way: the shipped tables are within 25 %; a factor 1.5 off is a wrong gear ratio, torque
#: constant or catalogue line (or a URDF effort that is not the drive's).
TORQUE_FACTOR = 1.5
#: The motor-speed bound at the joint q̄̇_m/N should be within this factor of the URDF velocity
#: either way (the shipped tables: within 25 %).
SPEED_FACTOR = 1.5
#: The continuous joint torque should exceed the worst sampled gravity torque by this factor: the
#: sample can miss the true worst configuration by a few per cent, and a payload adds to it.
MIN_HOLD_MARGIN = 1.1
#: Gravity torques below this share of the URDF effort (or below 1e-6 N·m) count as none
#: (vertical axes, round-off), so no hold margin is computed from them.
NEGLIGIBLE_GRAVITY_SHARE = 1e-4


@dataclass(frozen=True)
class RangeSurvey:
    """Gravity torque and link inertia over sampled configurations within the joint ranges."""

    samples: int
    """How many configurations were evaluated."""
    method: str
    """How they were chosen, in words (for messages and drafted files)."""
    worst_gravity: np.ndarray
    """max_q |G_j(q)| [N·m or N] per joint, over the samples."""
    worst_gravity_configuration: np.ndarray
    """(n_joints, n_joints): row j is the configuration [rad or m] where |G_j| is largest."""
    link_inertia: np.ndarray
    """max_q M_jj(q) [kg·m² or kg] per joint, the links' mass matrix without armature (CRBA)."""


def sample_ranges(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """The sampled box [lower, upper] [rad or m] per joint; a continuous joint gets one turn."""
    lower = np.where(np.isfinite(robot.lower), robot.lower, CONTINUOUS_RANGE[0])
    upper = np.where(np.isfinite(robot.upper), robot.upper, CONTINUOUS_RANGE[1])
    return lower, upper


def survey_joint_ranges(
    robot: Robot, samples: int = SURVEY_SAMPLES, seed: int = SURVEY_SEED
) -> RangeSurvey:
    """Evaluate G(q) [N·m or N] and M(q) [kg·m² or kg] (armature excluded) on ``samples`` seeded
    uniform random configurations in the joint ranges, the mid-range configuration, and (up to
    :data:`SURVEY_MAX_CORNER_JOINTS` joints) every corner of the joint box.
    """
    lower, upper = sample_ranges(robot)
    n = robot.dof
    rng = np.random.default_rng(seed)
    configurations = [lower + (upper - lower) * rng.random((int(samples), n)),
                      ((lower + upper) / 2)[None, :]]
    method = f"{int(samples)} seeded (seed {seed}) uniform random configurations, the mid-range one"
    if n <= SURVEY_MAX_CORNER_JOINTS:
        configurations.append(np.array(list(itertools.product(*zip(lower, upper, strict=True)))))
        method += f" and the {2 ** n} corners of the joint ranges"
    else:
        method += f" (no corners: {n} joints > {SURVEY_MAX_CORNER_JOINTS})"
    thetas = np.concatenate(configurations)

    model = pin.Model(robot.model)
    model.armature[:] = 0.0  # the links' inertia only
    data = model.createData()
    idx_v = np.array([model.joints[model.getJointId(name)].idx_v for name in robot.joint_names])
    worst_g, worst_q, inertia = np.zeros(n), np.zeros((n, n)), np.zeros(n)
    for theta in thetas:
        config = configuration_from_angles(model, theta)
        gravity = np.abs(pin.computeGeneralizedGravity(model, data, config)[idx_v])
        diagonal = np.diag(pin.crba(model, data, config))[idx_v]
        larger = gravity > worst_g
        worst_g[larger] = gravity[larger]
        worst_q[larger] = theta
        inertia = np.maximum(inertia, diagonal)
    for array in (worst_g, worst_q, inertia):
        array.setflags(write=False)
    return RangeSurvey(
        samples=len(thetas), method=method, worst_gravity=worst_g,
        worst_gravity_configuration=worst_q, link_inertia=inertia,
    )


def placeholder_limits(effort: np.ndarray, velocity: np.ndarray) -> bool:
    """True when every joint (of two or more) has the same URDF effort and the same velocity
    limit, finite: what exporters write when the real limits are unknown (e.g. 10 N·m, 10 rad/s).
    """
    effort, velocity = np.asarray(effort, dtype=float), np.asarray(velocity, dtype=float)
    if effort.size < 2 or not (np.all(np.isfinite(effort)) and np.all(np.isfinite(velocity))):
        return False
    return bool(np.all(effort == effort[0]) and np.all(velocity == velocity[0]))


def carries_gravity(worst_gravity: float, effort: float) -> bool:
    """Whether a joint whose worst gravity torque is ``worst_gravity`` [N·m or N] carries gravity
    at all, against its effort limit ``effort`` [N·m or N] (see NEGLIGIBLE_GRAVITY_SHARE).
    """
    scale = effort if math.isfinite(effort) else 1.0
    return worst_gravity > max(NEGLIGIBLE_GRAVITY_SHARE * scale, 1e-6)


@dataclass(frozen=True)
class JointSizing:
    """One joint's sizing figures (SI, joint side unless said; N·m/kg·m² read N/kg for a
    prismatic joint). The motor figures are None when the robot has no motor table.
    """

    joint: str
    kind: str
    link_inertia: float
    """max_q M_jj(q) [kg·m² or kg], armature excluded."""
    worst_gravity: float
    """max_q |G_j(q)| [N·m or N] over the survey."""
    urdf_effort: float
    """[N·m or N]; inf when the URDF gives none."""
    urdf_velocity: float
    """[rad/s or m/s]; inf when the URDF gives none."""
    reflected_inertia: float | None = None
    """J_m·N² [kg·m² or kg] (eq. 5)."""
    peak_torque: float | None = None
    """K·Ī·N·η [N·m or N], Ī = min(Ī_p, Ī_A)."""
    continuous_torque: float | None = None
    """K·Ī_c·N·η [N·m or N]."""
    speed_limit: float | None = None
    """q̄̇_m/N [rad/s or m/s]."""
    no_load_speed: float | None = None
    """Ū/K [rad/s] at the motor shaft: the back-EMF alone reaches Ū there (eq. 7a)."""
    max_motor_speed: float | None = None
    """q̄̇_m [rad/s] at the motor shaft."""

    @property
    def inertia_ratio(self) -> float | None:
        """J_m·N² / max M_jj [-]."""
        if self.reflected_inertia is None:
            return None
        return self.reflected_inertia / self.link_inertia if self.link_inertia > 0 else math.inf

    @property
    def rotor_acceleration_time(self) -> float | None:
        """J_m·N²·(q̄̇_m/N) / (K·Ī·N·η) [s]: the rotor alone, at the short-term torque, from rest
        to the joint's top speed.
        """
        if self.reflected_inertia is None or self.peak_torque is None or self.speed_limit is None:
            return None
        return self.reflected_inertia * self.speed_limit / self.peak_torque

    @property
    def gravity_matters(self) -> bool:
        """Whether the joint carries gravity at all (not a vertical axis)."""
        return carries_gravity(self.worst_gravity, self.urdf_effort)

    @property
    def hold_margin(self) -> float | None:
        """K·Ī_c·N·η / max|G_j| [-]; inf where the joint carries no gravity."""
        if self.continuous_torque is None:
            return None
        return self.continuous_torque / self.worst_gravity if self.gravity_matters else math.inf


@dataclass(frozen=True)
class SizingWarning:
    """One figure off by more than its documented factor."""

    figure: str
    """``"reflected_inertia"``, ``"peak_torque"``, ``"speed_limit"``, ``"hold_margin"``,
    ``"back_emf"`` or ``"placeholder_limits"``."""
    joint: str | None
    message: str


@dataclass(frozen=True)
class SizingReport:
    """The figures of every joint and the warnings, for one robot and its motor table."""

    robot: str
    survey: RangeSurvey
    joints: tuple[JointSizing, ...]
    warnings: tuple[SizingWarning, ...]


def sizing_report(robot: Robot, survey: RangeSurvey | None = None) -> SizingReport:
    """The sizing figures and warnings of ``robot`` (its URDF alone without a motor table)."""
    survey = survey if survey is not None else survey_joint_ranges(robot)
    table = robot.motors
    joints = []
    for j, (name, kind) in enumerate(zip(robot.joint_names, robot.joint_kinds, strict=True)):
        urdf = JointSizing(
            joint=name, kind=kind, link_inertia=float(survey.link_inertia[j]),
            worst_gravity=float(survey.worst_gravity[j]),
            urdf_effort=float(robot.effort_limit[j]), urdf_velocity=float(robot.velocity_limit[j]),
        )
        if table is None:
            joints.append(urdf)
            continue
        m = table[name]
        joints.append(dataclasses.replace(
            urdf, reflected_inertia=m.reflected_inertia, peak_torque=m.peak_joint_torque,
            continuous_torque=m.continuous_joint_torque, speed_limit=m.joint_speed_limit,
            no_load_speed=m.voltage_limit / m.torque_constant, max_motor_speed=m.max_motor_speed,
        ))
    warnings = []
    placeholders = placeholder_limits(robot.effort_limit, robot.velocity_limit)
    if placeholders:
        warnings.append(SizingWarning(
            "placeholder_limits", None,
            f"every joint has the URDF effort {robot.effort_limit[0]:g} and velocity "
            f"{robot.velocity_limit[0]:g}: these look like placeholders, not the drives' limits; "
            "size the motors from datasheets (or pass --effort/--velocity to emtraj motors init)",
        ))
    for joint in joints:
        warnings.extend(_joint_warnings(joint, compare_with_urdf=not placeholders))
    return SizingReport(robot=robot.name, survey=survey, joints=tuple(joints),
                        warnings=tuple(warnings))


def _joint_warnings(j: JointSizing, compare_with_urdf: bool) -> list[SizingWarning]:
    """The warnings of one joint; the torque and speed are compared with the URDF limits only
    when ``compare_with_urdf`` (not with placeholders, which have their own warning).
    """
    if j.reflected_inertia is None:
        return []
    assert j.peak_torque is not None and j.speed_limit is not None  # set with the table
    assert j.no_load_speed is not None and j.max_motor_speed is not None
    assert j.continuous_torque is not None
    torque_unit, inertia_unit = ("N", "kg") if j.kind == "prismatic" else ("N·m", "kg·m²")
    speed_unit = "m/s" if j.kind == "prismatic" else "rad/s"
    found = []
    ratio, rotor_time = j.inertia_ratio, j.rotor_acceleration_time
    if (ratio is not None and rotor_time is not None and ratio > REFLECTED_INERTIA_FACTOR
            and rotor_time > ROTOR_ACCELERATION_TIME):
        found.append(SizingWarning(
            "reflected_inertia", j.joint,
            f"reflected rotor inertia J_m·N² = {j.reflected_inertia:.3g} {inertia_unit} is "
            f"{ratio:.3g}x the links' largest M_jj ({j.link_inertia:.3g} {inertia_unit}), and the "
            f"rotor alone needs {rotor_time:.3g} s to reach {j.speed_limit:.3g} {speed_unit} at "
            f"{j.peak_torque:.3g} {torque_unit}: check rotor_inertia (kg·m², not g·cm²) and "
            "gear_ratio",
        ))
    if compare_with_urdf and math.isfinite(j.urdf_effort):
        factor = j.peak_torque / j.urdf_effort
        if not 1 / TORQUE_FACTOR <= factor <= TORQUE_FACTOR:
            found.append(SizingWarning(
                "peak_torque", j.joint,
                f"short-term torque K·Ī·N·η = {j.peak_torque:.4g} {torque_unit} is {factor:.3g}x "
                f"the URDF effort {j.urdf_effort:.4g} {torque_unit} (expected within "
                f"{TORQUE_FACTOR:g}x): check torque_constant, peak_current, gear_ratio",
            ))
    if compare_with_urdf and math.isfinite(j.urdf_velocity):
        factor = j.speed_limit / j.urdf_velocity
        if not 1 / SPEED_FACTOR <= factor <= SPEED_FACTOR:
            found.append(SizingWarning(
                "speed_limit", j.joint,
                f"motor speed bound / N = {j.speed_limit:.4g} {speed_unit} is {factor:.3g}x the "
                f"URDF velocity {j.urdf_velocity:.4g} {speed_unit} (expected within "
                f"{SPEED_FACTOR:g}x): check max_motor_speed and gear_ratio",
            ))
    margin = j.hold_margin
    if margin is not None and margin < MIN_HOLD_MARGIN:
        found.append(SizingWarning(
            "hold_margin", j.joint,
            f"continuous torque K·Ī_c·N·η = {j.continuous_torque:.4g} {torque_unit} holds "
            f"{margin:.3g}x the worst gravity torque {j.worst_gravity:.4g} {torque_unit} "
            f"(expected at least {MIN_HOLD_MARGIN:g}x): raise continuous_current or gear_ratio",
        ))
    if j.no_load_speed < j.max_motor_speed:
        found.append(SizingWarning(
            "back_emf", j.joint,
            f"the back-EMF reaches the voltage bound at U/K = {j.no_load_speed:.4g} rad/s, below "
            f"max_motor_speed {j.max_motor_speed:.4g} rad/s: the speed bound cannot be reached "
            "(lower torque_constant or max_motor_speed, or raise the voltage)",
        ))
    return found
