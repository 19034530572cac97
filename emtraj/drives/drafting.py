"""Drafting a motor table for a URDF that has none: first figures to plan with, to replace.

:func:`draft_motor_table` sizes one DC motor, gear and amplifier per planned joint from

- the URDF's effort limit (peak joint torque) and velocity limit (top joint speed), or the values
  given for them;
- the worst gravity torque over the joint ranges (:func:`emtraj.drives.sizing.survey_joint_ranges`),
  which the continuous current must hold with a margin;
- a documented drive family (:data:`FAMILIES`): gear ratio, efficiency, supply voltage and the
  rules below.

The sizing rules, at one joint, with τ̄ the peak joint torque, v̄ the top joint speed, U the
supply voltage, N the gear ratio and η its efficiency (eqs. 3, 7, 8, 9, 10 of the paper):

- max motor speed q̄̇_m = N·v̄ (so q̄̇_m/N is the URDF velocity);
- back-EMF headroom: K = U / (h·q̄̇_m), h = the family's headroom, so U/K ≥ q̄̇_m;
- peak current Ī_p = τ̄ / (K·N·η), so K·Ī_p·N·η is the URDF effort;
- R = r·U/Ī_p (the IR drop at peak current is a share r of U), so R·Ī_p + K·q̄̇_m < U;
- L = R·τ_e (the family's electrical time constant);
- continuous current Ī_c = max(Ī_p/p, m·max|G|/(K·N·η)): the family's peak/continuous ratio p,
  raised until it holds the worst gravity torque with the margin m = :data:`DRAFT_HOLD_MARGIN`;
- rotor inertia J_m from the family's scaling law J_m = J_ref·(K·Ī_c/T_ref)^(5/3) (geometrically
  similar motors: torque ∝ r³, inertia ∝ r⁵), capped so that the rotor alone reaches the top speed
  within half of :data:`emtraj.drives.sizing.ROTOR_ACCELERATION_TIME` (never the reflected-inertia
  warning of ``emtraj check``);
- the amplifier delivers 1.25·Ī_p (the motor's Ī_p binds), U, and the current rate the voltage
  left at top speed and peak current forces through L (at least U/(4·L)).

A prismatic joint gets a lead screw: N = 2π/lead [rad/m], the smallest standard lead whose motor
speed N·v̄ stays within :data:`SCREW_MAX_MOTOR_SPEED`, as in the shipped Panda table.

The hobby-servo family is one product class, not a sizing: K and R come from the servo's
published stall torque and no-load speed, and a URDF limit above what the servo delivers is
lowered to the servo's figure (and said in the file).

The result, :class:`MotorDraft`, holds the TOML text (every field commented with its rule, the
whole file marked DRAFT) and the :class:`~emtraj.model.motors.MotorTable` parsed back from that
text, so the table and the file are the same numbers.
"""

from __future__ import annotations

import math
import os
import textwrap
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import EmtrajError
from ..model.motors import MotorTable, motor_table_from_dict
from ..model.robot import ERD_PREFIX, Robot
from ..support.parsing import DECIMAL
from .sizing import ROTOR_ACCELERATION_TIME, RangeSurvey, carries_gravity, survey_joint_ranges

#: The continuous current holds the worst sampled gravity torque with this margin (the check
#: warns below :data:`emtraj.drives.sizing.MIN_HOLD_MARGIN`, which is smaller).
DRAFT_HOLD_MARGIN = 1.25
#: The drafted rotor reaches the joint's top speed alone within this share of
#: :data:`emtraj.drives.sizing.ROTOR_ACCELERATION_TIME`.
DRAFT_ROTOR_TIME_SHARE = 0.5
#: The amplifier's current Ī_A is this factor above the motor's Ī_p, so Ī_p is the binding bound.
AMPLIFIER_CURRENT_FACTOR = 1.25
#: Rotor-inertia scaling law, reference point: J_ref [kg·m²] at continuous motor torque T_ref
#: [N·m]: the shipped UR5 shoulder drive (RoboDrive ILM 70x18 / KBM-43 class frameless motor with
#: a CSG-25 class wave generator: K·Ī_c = 0.11 N·m/A · 8 A = 0.88 N·m, J_m = 5e-5 kg·m²).
INERTIA_REFERENCE = (5.0e-5, 0.88)
#: Exponent of the law J_m ∝ T_c^(5/3) of geometrically similar motors (T ∝ r³, J ∝ r⁵).
INERTIA_EXPONENT = 5.0 / 3.0
#: Standard lead-screw leads [m] a prismatic joint's lead is chosen from.
SCREW_LEADS = (0.5e-3, 1e-3, 2e-3, 4e-3, 5e-3, 10e-3, 20e-3, 40e-3)
#: The fastest a lead-screw motor turns [rad/s] (12 000 rpm, a small brushless motor).
SCREW_MAX_MOTOR_SPEED = 1256.7
#: Efficiency of a ball screw with its bearings [-].
SCREW_EFFICIENCY = 0.8
#: Electrical time constant L/R [s] of the small brushless motor of a lead screw.
SCREW_TIME_CONSTANT = 1e-4
#: Significant digits of the drafted numbers (the file and the table agree exactly).
DIGITS = 4
#: Width of the drafted file's header comment lines.
HEADER_WIDTH = 99
#: Column of the rule comment after ``field = value`` in the drafted file.
FIELD_COLUMN = 34


class DraftError(EmtrajError):
    """A motor table cannot be drafted as asked (missing URDF limits, bad option or flag)."""


@dataclass(frozen=True)
class ServoRating:
    """A hobby servo's published output figures at its rated voltage."""

    voltage: float
    """[V] the figures are rated at."""
    stall_torque: float
    """[N·m] at the output shaft, at :attr:`voltage`."""
    no_load_speed: float
    """[rad/s] at the output shaft, at :attr:`voltage`."""
    source: str


@dataclass(frozen=True)
class DriveFamily:
    """A class of joint drives and the figures that size one from a joint's limits."""

    name: str
    summary: str
    """One line: what the family is, with its public sources."""
    gear_ratio: float
    """N [-] of a revolute joint (``--gear-ratio`` overrides it)."""
    gear_efficiency: float
    """η [-] of the gear train."""
    voltage: float
    """U [V], supply and nominal voltage (``--voltage`` overrides it)."""
    speed_headroom: float
    """h [-]: the no-load speed U/K is h times the motor-speed bound."""
    ir_share: float
    """r [-]: R·Ī_p = r·U."""
    peak_to_continuous: float
    """p [-]: Ī_p/Ī_c before the gravity hold raises Ī_c."""
    time_constant: float
    """τ_e = L/R [s]."""
    coulomb_share: float
    """F_c [N·m] = this share of the peak joint torque."""
    viscous_share: float
    """F_v [N·m·s/rad] = this share of the peak joint torque / top joint speed."""
    servo: ServoRating | None = None
    """For a hobby servo: the published figures that fix K and R."""


#: STS3215-class bus servo (Feetech STS3215 C018, used on the SO-ARM100/101): 12 V, 1:345,
#: 30 kg·cm stall torque, 0.222 s/60° (45 rpm) no-load; published by Feetech and measured by
#: Robonine ("Testing of Feetech STS3215 servomotor", robonine.com; SO-ARM100 issue #134).
STS3215 = ServoRating(
    voltage=12.0, stall_torque=30.0 * 9.80665e-2, no_load_speed=45.0 * 2 * math.pi / 60,
    source="Feetech STS3215 C018: 12 V, 1:345, 30 kg·cm stall, 45 rpm no-load "
           "(Feetech data; Robonine bench test, SO-ARM100 issue #134)",
)

FAMILIES: dict[str, DriveFamily] = {
    "harmonic": DriveFamily(
        name="harmonic",
        summary="frameless brushless torque motor (Kollmorgen KBM / TQ RoboDrive ILM class, "
                "driven as a DC motor by a 48 V servo amplifier) on a Harmonic Drive CSG/SHG "
                "component set (catalogue ratios 50-160, efficiency 0.75-0.85 at rated load)",
        gear_ratio=100.0, gear_efficiency=0.8, voltage=48.0, speed_headroom=1.35,
        ir_share=0.12, peak_to_continuous=2.0, time_constant=1e-3,
        coulomb_share=0.03, viscous_share=0.03,
    ),
    "direct": DriveFamily(
        name="direct",
        summary="direct-drive frameless torque motor (Kollmorgen KBM / ETEL TMB class, no gear), "
                "48 V servo amplifier",
        gear_ratio=1.0, gear_efficiency=1.0, voltage=48.0, speed_headroom=1.35,
        ir_share=0.12, peak_to_continuous=2.0, time_constant=2e-3,
        coulomb_share=0.01, viscous_share=0.01,
    ),
    "servo": DriveFamily(
        name="servo",
        summary="hobby bus servo, STS3215 class: a small DC motor behind a 345:1 spur gear train "
                "(efficiency taken as 0.6, five stages of about 0.9), 12 V; "
                + STS3215.source,
        gear_ratio=345.0, gear_efficiency=0.6, voltage=12.0, speed_headroom=1.0,
        ir_share=1.0, peak_to_continuous=2.0, time_constant=3e-4,
        coulomb_share=0.05, viscous_share=0.05, servo=STS3215,
    ),
}


@dataclass(frozen=True)
class MotorDraft:
    """A drafted motor table: the TOML text to write, and the table it reads back as."""

    text: str
    table: MotorTable
    family: DriveFamily
    survey: RangeSurvey
    notes: tuple[str, ...]
    """What the draft changed from the URDF or could not meet (also in the file)."""


def parse_joint_values(text: str | None, flag: str, joints: Sequence[str]) -> dict[str, float]:
    """``"joint1=40,joint2=12.5"`` -> {joint: value > 0}; ``"*=10"`` gives every joint 10.

    A :class:`DraftError` names the flag and the joint for a missing ``=``, an unknown joint, a
    repeated one, or a value that is not a finite number > 0.
    """
    if text is None:
        return {}
    values: dict[str, float] = {}
    for item in text.split(","):
        item = item.strip()
        if "=" not in item:
            raise DraftError(
                f"{flag}: '{item}' is not JOINT=VALUE; give e.g. {flag} {joints[0]}=10 "
                f"(or '*=10' for every joint)"
            )
        name, _, number = (part.strip() for part in item.partition("="))
        if name != "*" and name not in joints:
            raise DraftError(
                f"{flag}: the robot has no joint '{name}'; its joints are {', '.join(joints)}"
            )
        if not DECIMAL.fullmatch(number):  # float() would read "1_0", "nan", "١"
            raise DraftError(f"{flag}: '{number}' for joint '{name}' is not a number")
        value = float(number)
        if not (math.isfinite(value) and value > 0):
            raise DraftError(f"{flag}: {number} for joint '{name}': expected a finite value > 0")
        targets = list(joints) if name == "*" else [name]
        for target in targets:
            if target in values and name != "*":
                raise DraftError(f"{flag}: joint '{target}' is given twice")
            values[target] = value
    return values


def urdf_reference(robot: Robot, folder: str | os.PathLike) -> str:
    """What ``[robot] urdf`` says for ``robot`` in a table in ``folder``: the
    ``example-robot-data:NAME`` it was loaded as, else the URDF's path relative to the folder.
    """
    if robot.source.startswith(ERD_PREFIX):
        return robot.source
    return Path(os.path.relpath(robot.urdf_path, Path(folder).resolve())).as_posix()


def draft_motor_table(
    robot: Robot,
    urdf: str,
    *,
    family: str = "harmonic",
    gear_ratio: float | None = None,
    voltage: float | None = None,
    effort: Mapping[str, float] | None = None,
    velocity: Mapping[str, float] | None = None,
    survey: RangeSurvey | None = None,
) -> MotorDraft:
    """Draft a motor table for every planned joint of ``robot`` (see the module docstring).

    ``urdf`` is what ``[robot] urdf`` names (see :func:`urdf_reference`); ``gear_ratio`` N [-]
    and ``voltage`` U [V] override the family's; ``effort`` [N·m or N] and ``velocity`` [rad/s or
    m/s] give or override URDF limits per joint. Raises :class:`DraftError` on an unknown family,
    a ratio or voltage that is not > 0, or joints without an effort or velocity limit.
    """
    if family not in FAMILIES:
        raise DraftError(
            f"--family {family}: unknown drive family; the families are {', '.join(FAMILIES)}"
        )
    drive = FAMILIES[family]
    for flag, value in (("--gear-ratio", gear_ratio), ("--voltage", voltage)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise DraftError(f"{flag} {value}: expected a finite value > 0")
    effort, velocity = dict(effort or {}), dict(velocity or {})
    for flag, given in (("--effort", effort), ("--velocity", velocity)):
        for name in given:
            if name not in robot.joint_names:
                raise DraftError(
                    f"{flag}: the robot has no joint '{name}'; its joints are "
                    + ", ".join(robot.joint_names)
                )
    efforts = np.array([effort.get(n, robot.effort_limit[j])
                        for j, n in enumerate(robot.joint_names)])
    speeds = np.array([velocity.get(n, robot.velocity_limit[j])
                       for j, n in enumerate(robot.joint_names)])
    for flag, what, values in (("--effort", "effort", efforts), ("--velocity", "velocity", speeds)):
        missing = [n for n, v in zip(robot.joint_names, values, strict=True)
                   if not math.isfinite(v)]
        if missing:
            raise DraftError(
                f"{robot.urdf_path}: joints {', '.join(missing)} have no URDF {what} limit; give "
                f"them with {flag} " + ",".join(f"{n}=VALUE" for n in missing)
            )
    survey = survey if survey is not None else survey_joint_ranges(robot)
    n_gear = float(gear_ratio) if gear_ratio is not None else drive.gear_ratio
    supply = float(voltage) if voltage is not None else drive.voltage

    sections: list[str] = []
    joints_by_note: dict[str, list[str]] = {}
    for j, name in enumerate(robot.joint_names):
        overridden = [f"{what} from --{what}" for what, values in
                      (("effort", effort), ("velocity", velocity)) if name in values]
        section, joint_notes = _draft_joint(
            name, robot.joint_kinds[j], float(efforts[j]), float(speeds[j]),
            float(survey.worst_gravity[j]), survey.worst_gravity_configuration[j],
            float(survey.link_inertia[j]), drive, n_gear, supply, overridden,
        )
        sections.append(section)
        for note in joint_notes:
            joints_by_note.setdefault(note, []).append(name)
    notes = [f"{', '.join(names)}: {note}" for note, names in joints_by_note.items()]
    text = _header(robot, urdf, drive, n_gear, supply, survey, notes) + "\n".join(sections)
    table = motor_table_from_dict(tomllib.loads(text), source="<drafted motor table>")
    return MotorDraft(text=text, table=table, family=drive, survey=survey, notes=tuple(notes))


def _round(value: float) -> float:
    """``value`` to :data:`DIGITS` significant digits."""
    if value == 0 or not math.isfinite(value):
        return value
    return float(f"{value:.{DIGITS}g}")


def _round_down(value: float) -> float:
    """``value`` > 0 rounded down to :data:`DIGITS` significant digits (a torque constant rounded
    down keeps the no-load speed U/K at or above the speed bound).
    """
    scale = 10.0 ** (math.floor(math.log10(value)) - DIGITS + 1)
    return float(f"{math.floor(value / scale * (1 + 1e-12)) * scale:.{DIGITS}g}")


def _number(value: float) -> str:
    """A TOML float with :data:`DIGITS` significant digits."""
    text = repr(_round(value))
    return text if any(c in text for c in ".en") else text + ".0"


def _draft_joint(
    name: str, kind: str, effort: float, speed: float, gravity: float, gravity_q: np.ndarray,
    link_inertia: float, drive: DriveFamily, n_revolute: float, supply: float, given: list[str],
) -> tuple[str, list[str]]:
    """One joint's ``[joints.NAME]`` and amplifier sections, every value commented with its
    rule, and the joint's notes: the steps of :class:`_JointDraft` in turn.
    """
    draft = _JointDraft(name, kind, effort, speed, drive, supply, given)
    draft.size_gear(n_revolute)
    draft.size_winding()
    draft.size_continuous_current(gravity, gravity_q)
    draft.size_rotor(link_inertia)
    draft.size_friction_and_amplifier()
    return draft.text(), draft.notes


@dataclass
class _JointDraft:
    """One joint's drive as :func:`_draft_joint` sizes it (the rules of the module docstring):
    each figure, the rule that gave it (its comment in the file) and what departs from the URDF.
    """

    name: str
    kind: str
    effort: float
    """τ̄ [N·m or N]: the peak joint torque to deliver (lowered to a servo's stall torque)."""
    speed: float
    """v̄ [rad/s or m/s]: the top joint speed (lowered to a servo's no-load speed)."""
    drive: DriveFamily
    supply: float
    """U [V]."""
    given: list[str]
    """The targets given by flags rather than the URDF (named in the peak-current rule)."""
    notes: list[str] = field(default_factory=list)
    rules: dict[str, str] = field(default_factory=dict)
    """The rule of each motor field."""
    rules_amp: dict[str, str] = field(default_factory=dict)
    """The rule of each amplifier field."""
    gear: float = math.nan
    efficiency: float = math.nan
    headroom: float = math.nan
    ir_share: float = math.nan
    tau_e: float = math.nan
    k: float = math.nan
    resistance: float = math.nan
    max_speed: float = math.nan
    peak: float = math.nan
    inductance: float = math.nan
    continuous: float = math.nan
    rotor: float = math.nan
    coulomb: float = math.nan
    viscous: float = math.nan
    amp_current: float = math.nan
    rate: float = math.nan

    @property
    def prismatic(self) -> bool:
        """Whether the joint is prismatic (a lead screw)."""
        return self.kind == "prismatic"

    @property
    def units(self) -> tuple[str, str, str]:
        """The joint's torque, speed and inertia units."""
        return ("N", "m/s", "kg") if self.prismatic else ("N·m", "rad/s", "kg·m²")

    @property
    def servo(self) -> ServoRating | None:
        """The servo's published figures (a revolute joint of the servo family), else None."""
        return self.drive.servo if not self.prismatic else None

    def size_gear(self, n_revolute: float) -> None:
        """N and η, with h, r and τ_e: a lead screw's on a prismatic joint, else the family's
        (and N = ``n_revolute``).
        """
        drive, speed, rules = self.drive, self.speed, self.rules
        self.headroom, self.ir_share, self.tau_e = (drive.speed_headroom, drive.ir_share,
                                                    drive.time_constant)
        if self.prismatic:
            lead = next((x for x in SCREW_LEADS
                         if 2 * math.pi / x * speed <= SCREW_MAX_MOTOR_SPEED), SCREW_LEADS[-1])
            gear, efficiency = 2 * math.pi / lead, SCREW_EFFICIENCY
            self.headroom, self.ir_share, self.tau_e = 1.35, 0.12, SCREW_TIME_CONSTANT
            rules["gear_ratio"] = (f"N [rad/m] = 2π/lead, lead {lead * 1e3:g} mm: the smallest "
                                   f"standard lead with N·v̄ ≤ {SCREW_MAX_MOTOR_SPEED:g} rad/s")
            rules["gear_efficiency"] = "η [-]: ball screw with its bearings"
        else:
            gear, efficiency = n_revolute, drive.gear_efficiency
            rules["gear_ratio"] = f"N [-]: {drive.name} family (--gear-ratio to change)"
            rules["gear_efficiency"] = f"η [-]: {drive.name} family"
        self.gear, self.efficiency = _round(gear), _round(efficiency)

    def size_winding(self) -> None:
        """q̄̇_m, K, Ī_p, R and L: a servo's K and R from its published figures, else by the
        back-EMF headroom h and the IR share r.
        """
        servo = self.servo
        if servo is not None:
            self._size_servo_winding(servo)
        gear, efficiency, speed, supply, rules = (self.gear, self.efficiency, self.speed,
                                                  self.supply, self.rules)
        t_unit, v_unit, _ = self.units
        max_speed = _round_down(gear * speed)
        rules["max_motor_speed"] = (f"q̄̇_m [rad/s] = N·v̄ = {gear:g}·{speed:.4g} {v_unit}"
                                    f" ({max_speed * 30 / math.pi:.0f} rpm)")
        if servo is None:
            headroom = self.headroom
            self.k = _round_down(supply / (headroom * max_speed))
            rules["torque_constant"] = (f"K [N·m/A] = U/(h·q̄̇_m), h = {headroom:g}: no-load "
                                        f"speed U/K {100 * (headroom - 1):.0f} % above q̄̇_m")
        k, effort, given = self.k, self.effort, self.given
        peak = _round(effort / (k * gear * efficiency))
        rules["peak_current"] = (f"Ī_p [A] = τ̄/(K·N·η) = {effort:.4g} {t_unit} / "
                                 f"({k:g}·{gear:g}·{efficiency:g})"
                                 + (f" ({', '.join(given)})" if given else " (URDF effort)"))
        if servo is None:
            ir_share = self.ir_share
            self.resistance = _round(ir_share * supply / peak)
            rules["resistance"] = (f"R [Ω] = {ir_share:g}·U/Ī_p: IR drop at peak current "
                                   f"{100 * ir_share:.0f} % of {supply:g} V; R·Ī_p + K·q̄̇_m = "
                                   f"{self.resistance * peak + k * max_speed:.3g} V < "
                                   f"{supply:g} V")
        tau_e = self.tau_e
        self.inductance = _round(self.resistance * tau_e)
        rules["inductance"] = f"L [H] = R·τ_e, τ_e = L/R = {tau_e * 1e3:g} ms"
        self.max_speed, self.peak = max_speed, peak

    def _size_servo_winding(self, servo: ServoRating) -> None:
        """τ̄ and v̄ lowered to what the servo delivers at U, then its K and R."""
        supply, gear, efficiency, rules = self.supply, self.gear, self.efficiency, self.rules
        t_unit, v_unit, _ = self.units
        scale = supply / servo.voltage
        stall, no_load = servo.stall_torque * scale, servo.no_load_speed * scale
        if self.effort > stall:
            self.notes.append(f"effort {self.effort:g} {t_unit} is more than the servo's stall "
                              f"torque {stall:.3g} {t_unit} at {supply:g} V; drafted at the "
                              "stall torque")
            self.effort = stall
        if self.speed > no_load:
            self.notes.append(f"velocity {self.speed:g} {v_unit} is more than the servo's "
                              f"no-load speed {no_load:.3g} {v_unit} at {supply:g} V; drafted at "
                              "the no-load speed")
            self.speed = no_load
        k = self.k = _round_down(servo.voltage / (gear * servo.no_load_speed))
        rules["torque_constant"] = (f"K [N·m/A] = U_rated/(N·ω_0) = {servo.voltage:g} V / "
                                    f"({gear:g}·{servo.no_load_speed:.4g} rad/s no-load)")
        stall_current = servo.stall_torque / (k * gear * efficiency)
        self.resistance = _round(servo.voltage / stall_current)
        rules["resistance"] = (f"R [Ω] = U_rated/I_stall, I_stall = τ_stall/(K·N·η) = "
                               f"{servo.stall_torque:.4g} N·m/(K·N·η) = {stall_current:.4g} A")

    def size_continuous_current(self, gravity: float, gravity_q: np.ndarray) -> None:
        """Ī_c: the family's share of Ī_p, raised to hold the worst gravity torque ``gravity``
        (at ``gravity_q``) with :data:`DRAFT_HOLD_MARGIN`, and Ī_p raised with it if need be.
        """
        drive, rules, peak, effort = self.drive, self.rules, self.peak, self.effort
        t_unit = self.units[0]
        hold = gravity / (self.k * self.gear * self.efficiency)
        continuous = peak / drive.peak_to_continuous
        where = "[" + ", ".join(f"{x:.3g}" for x in gravity_q) + "]"
        if not carries_gravity(gravity, effort):
            rules["continuous_current"] = (f"Ī_c [A] = Ī_p/{drive.peak_to_continuous:g} "
                                           "(family); no gravity torque on this joint")
        elif DRAFT_HOLD_MARGIN * hold > continuous:
            continuous = DRAFT_HOLD_MARGIN * hold
            rules["continuous_current"] = (
                f"Ī_c [A] = {DRAFT_HOLD_MARGIN:g}·max|G|/(K·N·η): holds the worst sampled "
                f"gravity torque {gravity:.4g} {t_unit} (at q = {where}) with a "
                f"{DRAFT_HOLD_MARGIN:g} margin")
            if continuous > peak:
                self.notes.append(f"holding {gravity:.4g} {t_unit} against gravity with a "
                                  f"{DRAFT_HOLD_MARGIN:g} margin needs more than the URDF "
                                  f"effort {effort:.4g} {t_unit}; the peak current is raised "
                                  "to hold it")
                self.peak = _round(continuous)
                rules["peak_current"] = (f"Ī_p [A] = Ī_c: raised above τ̄/(K·N·η) to hold "
                                         f"gravity (the URDF effort {effort:.4g} {t_unit} "
                                         "cannot)")
        else:
            rules["continuous_current"] = (
                f"Ī_c [A] = Ī_p/{drive.peak_to_continuous:g} (family); holds the worst sampled "
                f"gravity torque {gravity:.4g} {t_unit} with margin {continuous / hold:.3g}")
        self.continuous = _round(continuous)

    def size_rotor(self, link_inertia: float) -> None:
        """J_m by the 5/3 law, capped so that the rotor alone reaches v̄ in time; the rule
        compares J_m·N² with the links' largest inertia ``link_inertia``.
        """
        k, gear, efficiency, rules = self.k, self.gear, self.efficiency, self.rules
        i_unit = self.units[2]
        torque_c = k * self.continuous
        rotor = INERTIA_REFERENCE[0] * (torque_c / INERTIA_REFERENCE[1]) ** INERTIA_EXPONENT
        rules["rotor_inertia"] = (f"J_m [kg·m²] = {INERTIA_REFERENCE[0]:g}·(K·Ī_c/"
                                  f"{INERTIA_REFERENCE[1]:g} N·m)^(5/3), K·Ī_c = "
                                  f"{torque_c:.3g} N·m")
        joint_peak = k * self.peak * gear * efficiency
        cap = (DRAFT_ROTOR_TIME_SHARE * ROTOR_ACCELERATION_TIME * joint_peak
               / (self.speed * gear ** 2))
        if rotor > cap:
            rotor = cap
            rules["rotor_inertia"] = (f"J_m [kg·m²] capped: the rotor alone reaches v̄ within "
                                      f"{DRAFT_ROTOR_TIME_SHARE * ROTOR_ACCELERATION_TIME:g} s "
                                      "at the peak torque (the 5/3 law gave more)")
        rotor = self.rotor = _round(rotor)
        reflected = rotor * gear ** 2
        rules["rotor_inertia"] += (f"; reflected J_m·N² = {reflected:.3g} {i_unit}, links' "
                                   f"largest M_jj = {link_inertia:.3g} {i_unit}")

    def size_friction_and_amplifier(self) -> None:
        """F_c and F_v as the family's shares of τ̄, then the amplifier's Ī_A and dĪ_A."""
        drive, effort, supply, prismatic = self.drive, self.effort, self.supply, self.prismatic
        rules, rules_amp, servo = self.rules, self.rules_amp, self.servo
        self.coulomb = _round(drive.coulomb_share * effort)
        self.viscous = _round(drive.viscous_share * effort / self.speed)
        f_unit = "N" if prismatic else "N·m"
        rules["coulomb_friction"] = (f"F_c [{f_unit}] at the joint = {drive.coulomb_share:g}·τ̄ "
                                     "(replace with identified friction)")
        rules["viscous_friction"] = (f"F_v [{f_unit}·s/{'m' if prismatic else 'rad'}] = "
                                     f"{drive.viscous_share:g}·τ̄/v̄")
        self.amp_current = _round(AMPLIFIER_CURRENT_FACTOR * self.peak)
        rules_amp["max_current"] = (f"Ī_A [A] = {AMPLIFIER_CURRENT_FACTOR:g}·Ī_p: above Ī_p, so "
                                    "the motor's Ī_p is the binding current bound")
        rules_amp["max_voltage"] = "Ū_A [V]: the supply"
        rules_amp["nominal_voltage"] = "U_nom [V]: the supply" + (
            f" (the servo's figures scaled from {servo.voltage:g} V)" if servo and
            supply != servo.voltage else "")
        left = supply - self.k * self.max_speed - self.resistance * self.peak
        self.rate = _round(max(left, supply / 4) / self.inductance)
        rules_amp["max_current_rate"] = ("dĪ_A [A/s] = max(U − K·q̄̇_m − R·Ī_p, U/4)/L: what "
                                         "the voltage left at top speed and peak current forces "
                                         "through L")

    def text(self) -> str:
        """The joint's two TOML sections, after a comment of what the drive delivers."""
        name, k, gear, efficiency, supply = (self.name, self.k, self.gear, self.efficiency,
                                             self.supply)
        peak, continuous, max_speed = self.peak, self.continuous, self.max_speed
        t_unit, v_unit, _ = self.units
        fields = {
            "gear_ratio": gear, "gear_efficiency": efficiency, "rotor_inertia": self.rotor,
            "coulomb_friction": self.coulomb, "viscous_friction": self.viscous,
            "resistance": self.resistance, "inductance": self.inductance, "torque_constant": k,
            "peak_current": peak, "continuous_current": continuous, "max_motor_speed": max_speed,
        }
        amplifier = {"max_current": self.amp_current, "max_voltage": supply,
                     "nominal_voltage": supply, "max_current_rate": self.rate}
        short = k * peak * gear * efficiency
        lines = [
            f"# {name} ({self.kind}): drive target τ̄ = {self.effort:.4g} {t_unit}, v̄ = "
            f"{self.speed:.4g} {v_unit}",
            f"# gives K·Ī_p·N·η = {short:.4g} {t_unit}, continuous K·Ī_c·N·η = "
            f"{k * continuous * gear * efficiency:.4g} {t_unit}, q̄̇_m/N = {max_speed / gear:.4g} "
            f"{v_unit}, U/K = {supply / k:.4g} rad/s ≥ q̄̇_m",
            f"[joints.{_key(name)}]",
        ]
        lines += [_field(key, value, self.rules[key]) for key, value in fields.items()]
        lines += ["", f"[joints.{_key(name)}.amplifier]"]
        lines += [_field(key, value, self.rules_amp[key]) for key, value in amplifier.items()]
        return "\n".join(lines) + "\n"


def _field(key: str, value: float, rule: str) -> str:
    """``key = value`` padded to a common column, then ``# rule``."""
    return f"{key} = {_number(value)}".ljust(FIELD_COLUMN) + f"# {rule}"


def _key(name: str) -> str:
    """A TOML key for a joint name (quoted unless bare-key safe)."""
    bare = name.replace("_", "").replace("-", "").isalnum() and name.isascii()
    return name if bare else '"' + name.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _header(robot: Robot, urdf: str, drive: DriveFamily, gear: float, supply: float,
            survey: RangeSurvey, notes: list[str]) -> str:
    lines = [
        f"# DRAFT motor table for {robot.name} ({robot.source}), written by `emtraj motors init`.",
        "# REPLACE EVERY VALUE WITH DATASHEET VALUES before trusting a plan: these are first",
        "# figures sized from the URDF limits by the rules in the comments, not any maker's data.",
        "# SI units; see emtraj/model/motors.py for every field and emtraj/drives/drafting.py for",
        "# the rules.",
        "#",
        f"# Drive family '{drive.name}': {drive.summary}.",
        f"# Gear ratio N = {gear:g} (revolute joints), supply U = {supply:g} V.",
        "# Per joint: τ̄ = URDF effort [N·m or N], v̄ = URDF velocity [rad/s or m/s] unless given",
        "# with --effort/--velocity; worst gravity torque max|G| over " + survey.method + ".",
        "# Rules: q̄̇_m = N·v̄; K = U/(h·q̄̇_m) (back-EMF headroom, U/K ≥ q̄̇_m); Ī_p = τ̄/(K·N·η);",
        "#   R·Ī_p + K·q̄̇_m < U; Ī_c holds max|G| with a margin; J_m from J_m ∝ (K·Ī_c)^(5/3);",
        "#   `emtraj check` compares each figure with the URDF and warns when one is off.",
    ]
    if notes:
        lines.append("# Where the draft departs from the URDF:")
        lines += [f"#   - {note}" for note in notes]
    wrapped = [part for line in lines
               for part in textwrap.wrap(line, HEADER_WIDTH, subsequent_indent="#   ") or [line]]
    wrapped += ["", "[robot]", f"urdf = {_toml_string(urdf)}", "", ""]
    return "\n".join(wrapped)


def _toml_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'
