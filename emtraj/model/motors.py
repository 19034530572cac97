"""DC motors and their amplifiers: the table, and the electrical model of eqs. (3), (4), (7), (11).

A motor table is a TOML file with one section per URDF joint::

    [joints.shoulder]
    gear_ratio = 1.0          # N [-], motor speed = N * joint speed (eq. 3a)
    rotor_inertia = 0.0       # J_m [kg m^2] at the motor shaft
    coulomb_friction = 0.62   # F_c [N m] joint side (eq. 2b)
    viscous_friction = 0.07   # F_v [N m s/rad] joint side (eq. 2b)
    resistance = 1.63         # R [ohm]
    inductance = 0.002        # L [H]
    torque_constant = 1.447   # K [N m/A] = back-EMF constant [V s/rad]
    peak_current = 11.84      # I_p [A] (eq. 9b)
    continuous_current = 12.6 # I_c [A], RMS bound (eq. 9c, 14f)
    max_motor_speed = 7.0     # [rad/s] at the motor shaft (eq. 8)
    [joints.shoulder.amplifier]
    max_current = 11.84       # I_A [A] (eq. 10a)
    max_voltage = 40.0        # U_A [V] (eq. 10b)
    nominal_voltage = 40.0    # U_nom [V]
    max_current_rate = 1e4    # dI_A [A/s] (eq. 10c)

Every key of every section must be a known one (an unknown key is an error suggesting the nearest
known one), and every value a finite number in :data:`POSITIVE_RANGE` (:data:`NON_NEGATIVE_RANGE`
for the fields that may be 0, :data:`EFFICIENCY_RANGE` for η). The file is read as UTF-8 with
bounded size and nesting (:mod:`emtraj.support.inputs`).

An optional top-level section selects the Coulomb friction model (:mod:`emtraj.model.friction`)::

    [friction]
    model = "exact"           # "exact" (default): sign(q̇), any value in [-F_c, F_c] at rest;
                              # "smooth": tanh(q̇/ε)
    rest_band = 0.01          # δ [rad/s], exact model: the NLP counts both extremes for |q̇| < δ
    smoothing = 0.05          # ε [rad/s], smooth model

The functions at the bottom of this module are plain arithmetic, so they work alike on NumPy arrays
(shape ``(..., n_joints)``) and on CasADi column vectors inside a nonlinear program.
"""

from __future__ import annotations

import difflib
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import MotorTableError
from ..support.inputs import load_toml
from ..support.parsing import check_number
from .friction import FRICTION_KINDS, FrictionModel
from .locking import table_locks


@dataclass(frozen=True)
class Amplifier:
    """The servo amplifier that feeds one motor (eq. 10)."""

    max_current: float
    """Ī_A [A]: the most current the amplifier delivers (eq. 10a)."""
    max_voltage: float
    """Ū_A [V]: the most voltage the amplifier applies (eq. 10b)."""
    nominal_voltage: float
    """U_nom [V]: the supply voltage the motor is rated at."""
    max_current_rate: float
    """dĪ_A [A/s]: the fastest current change the current loop follows (eq. 10c)."""


@dataclass(frozen=True)
class Motor:
    """One joint's permanent-magnet DC motor and gear train (eqs. 3, 4, 7)."""

    joint: str
    """The URDF joint the motor drives."""
    gear_ratio: float
    """N [-]: motor speed = N × joint speed, joint torque = N × motor torque (eq. 3)."""
    rotor_inertia: float
    """J_m [kg·m²] at the motor shaft; it adds J_m·N² at the joint (eq. 5)."""
    resistance: float
    """R [Ω], armature resistance (eq. 7a)."""
    inductance: float
    """L [H], armature inductance (eq. 7a)."""
    torque_constant: float
    """K [N·m/A], equal to the back-EMF constant [V·s/rad] (eq. 7b)."""
    peak_current: float
    """Ī_p [A]: the pulse current that does not demagnetise the motor (eq. 9b)."""
    continuous_current: float
    """Ī_c [A]: the continuous (RMS) current the windings dissipate (eq. 9c)."""
    max_motor_speed: float
    """q̄̇_m [rad/s] at the motor shaft (eq. 8)."""
    amplifier: Amplifier
    coulomb_friction: float | None = None
    """F_c [N·m] at the joint (eq. 2b); None: take it from the URDF ``<dynamics friction>``."""
    viscous_friction: float | None = None
    """F_v [N·m·s/rad] at the joint (eq. 2b); None: take it from the URDF ``<dynamics damping>``."""
    gear_efficiency: float = 1.0
    """η [-] of the gear train: the motor supplies joint torque / (N·η), in both directions."""

    @property
    def current_limit(self) -> float:
        """Ī = min(Ī_p, Ī_A) [A], the instantaneous current bound of eqs. (12) and (14c)."""
        return min(self.peak_current, self.amplifier.max_current)

    @property
    def voltage_limit(self) -> float:
        """Ū = min(U_nom, Ū_A) [V], the voltage bound of eqs. (12) and (14d)."""
        return min(self.amplifier.nominal_voltage, self.amplifier.max_voltage)

    @property
    def reflected_inertia(self) -> float:
        """J_m·N² [kg·m²]: the rotor inertia seen at the joint (eq. 5)."""
        return self.rotor_inertia * self.gear_ratio**2

    @property
    def joint_speed_limit(self) -> float:
        """q̄̇_m / N [rad/s]: the motor-speed bound expressed at the joint (eqs. 3a, 8)."""
        return self.max_motor_speed / self.gear_ratio

    @property
    def continuous_joint_torque(self) -> float:
        """K·Ī_c·N·η [N·m]: the joint torque the motor sustains continuously."""
        return (self.torque_constant * self.continuous_current * self.gear_ratio
                * self.gear_efficiency)

    @property
    def peak_joint_torque(self) -> float:
        """K·Ī·N·η [N·m]: the short-term joint torque at the current bound Ī."""
        return self.torque_constant * self.current_limit * self.gear_ratio * self.gear_efficiency


#: The range every positive field of the table is accepted in, in its SI unit: wide enough for
#: "effectively unlimited" bounds (1e9 V), narrow enough that the products and quotients of the
#: electrical model (K·N·q̇, Γ/(N·η·K), L·dI/dt) stay finite and far from subnormal numbers.
POSITIVE_RANGE = (1e-9, 1e12)
#: The range of the fields that may be zero (inductance, rotor inertia, frictions).
NON_NEGATIVE_RANGE = (0.0, 1e12)
#: The range of the gear efficiency η [-].
EFFICIENCY_RANGE = (1e-3, 1.0)

# The table's fields: name -> (required, accepted range, unit/description for messages).
_MOTOR_FIELDS: dict[str, tuple[bool, tuple[float, float], str]] = {
    "gear_ratio": (False, POSITIVE_RANGE, "N [-], motor speed / joint speed"),
    "rotor_inertia": (False, NON_NEGATIVE_RANGE, "J_m [kg m^2] at the motor shaft"),
    "coulomb_friction": (False, NON_NEGATIVE_RANGE, "F_c [N m] at the joint"),
    "viscous_friction": (False, NON_NEGATIVE_RANGE, "F_v [N m s/rad] at the joint"),
    "gear_efficiency": (False, EFFICIENCY_RANGE, "eta [-]"),
    "resistance": (True, POSITIVE_RANGE, "R [ohm]"),
    "inductance": (True, NON_NEGATIVE_RANGE, "L [H]"),
    "torque_constant": (True, POSITIVE_RANGE, "K [N m/A]"),
    "peak_current": (True, POSITIVE_RANGE, "I_p [A]"),
    "continuous_current": (True, POSITIVE_RANGE, "I_c [A]"),
    "max_motor_speed": (True, POSITIVE_RANGE, "[rad/s] at the motor shaft"),
}
_AMPLIFIER_FIELDS: dict[str, tuple[bool, tuple[float, float], str]] = {
    "max_current": (True, POSITIVE_RANGE, "I_A [A]"),
    "max_voltage": (True, POSITIVE_RANGE, "U_A [V]"),
    "nominal_voltage": (True, POSITIVE_RANGE, "U_nom [V]"),
    "max_current_rate": (True, POSITIVE_RANGE, "dI_A [A/s]"),
}
#: The keys of the optional ``[robot]`` section.
ROBOT_KEYS = {"urdf": "the URDF of the robot: a path relative to the table, or "
                      "example-robot-data:NAME",
              "locked": "joints held fixed, { joint = value [rad or m] } (emtraj.model.locking)"}


@dataclass(frozen=True)
class MotorTable:
    """The motors of a robot, one per joint, as read from a motor table."""

    source: str
    """Where the table came from (a file path), for messages."""
    motors: tuple[Motor, ...]
    friction: FrictionModel | None = None
    """The table's ``[friction]`` section, or None when it has none (the exact model)."""
    locked: tuple[tuple[str, float], ...] = ()
    """The ``[robot] locked = { joint = value }`` joints and values [rad or m]
    (:mod:`emtraj.model.locking`)."""

    def __getitem__(self, joint: str) -> Motor:
        """The motor of ``joint``; MotorTableError when the table has none."""
        for motor in self.motors:
            if motor.joint == joint:
                return motor
        raise KeyError(joint)

    def __contains__(self, joint: object) -> bool:
        """True when the table has a motor for ``joint``."""
        return any(motor.joint == joint for motor in self.motors)

    @property
    def joints(self) -> tuple[str, ...]:
        """The joint names, in the table's order."""
        return tuple(motor.joint for motor in self.motors)


def load_motor_table(path: str | Path) -> MotorTable:
    """Read and validate a motor table (TOML, SI units; see the module docstring)."""
    return motor_table_from_dict(read_toml(path), source=str(path))


def read_toml(path: str | Path) -> dict[str, Any]:
    """The parsed TOML file; a :class:`MotorTableError` naming the file if it cannot be read
    (see :func:`emtraj.support.inputs.load_toml`: UTF-8, bounded size and nesting).
    """
    return load_toml(path, "the motor table",
                     lambda problem: MotorTableError(str(path), None, None, problem))


def motor_table_from_dict(data: Mapping[str, Any], source: str = "<motor table>") -> MotorTable:
    """Validate a motor table already parsed into a dictionary ``{"joints": {name: {...}}}``.

    Every key is checked, in every section: an unknown one is an error that suggests the known
    key it is closest to.
    """
    joints = data.get("joints")
    if not isinstance(joints, Mapping) or not joints:
        raise MotorTableError(
            source, None, "joints", "expected one [joints.<urdf joint name>] section per motor"
        )
    _known_keys(data, {"joints": "", "robot": "", "friction": ""}, source, None, "section")
    robot_urdf(data, source)
    robot = data.get("robot")
    locked = table_locks(robot.get("locked"), source) if isinstance(robot, Mapping) else {}
    return MotorTable(
        source=source,
        motors=tuple(_motor_from_dict(name, row, source) for name, row in joints.items()),
        friction=_friction_from_dict(data["friction"], source) if "friction" in data else None,
        locked=tuple(locked.items()),
    )


def robot_urdf(data: Mapping[str, Any], source: str) -> str | None:
    """The ``[robot] urdf = "..."`` entry of a parsed table, or None; a non-string value, an
    empty one, or another key in ``[robot]`` is an error.
    """
    section = data.get("robot")
    if section is None:
        return None
    if not isinstance(section, Mapping):
        raise MotorTableError(source, None, "robot", "expected a [robot] section with "
                              "urdf = \"...\"")
    _known_keys(section, ROBOT_KEYS, source, None, "key", prefix="robot.")
    urdf = section.get("urdf")
    if urdf is None:
        return None
    if not isinstance(urdf, str) or not urdf.strip():
        raise MotorTableError(source, None, "robot.urdf", f"got {urdf!r}, expected "
                              + ROBOT_KEYS["urdf"])
    return urdf


def _known_keys(row: Mapping[str, Any], known: Mapping[str, Any], source: str,
                joint: str | None, kind: str, prefix: str = "") -> None:
    """Every key of ``row`` is one of ``known``; else an error with a "did you mean"."""
    for name in row:
        if name in known:
            continue
        close = difflib.get_close_matches(str(name), list(known), n=1, cutoff=0.6)
        hint = f"did you mean '{close[0]}'? " if close else ""
        raise MotorTableError(
            source, joint, prefix + str(name),
            f"unknown {kind}; {hint}the {kind}s are {', '.join(sorted(known))}",
        )


#: The fields of the ``[friction]`` section.
_FRICTION_FIELDS = {
    "model": "'exact' or 'smooth'",
    "rest_band": "delta [rad/s] > 0, the exact model's rest band in the NLP",
    "smoothing": "epsilon [rad/s] > 0 of the smooth model tanh(qd/epsilon)",
}

#: What the widths of the ``[friction]`` section are, for messages.
_FRICTION_WIDTHS = {
    "rest_band": "the exact model's rest band delta in the NLP",
    "smoothing": "the smoothing epsilon of the smooth model tanh(qd/epsilon)",
}


def _friction_from_dict(row: Any, source: str) -> FrictionModel:
    if not isinstance(row, Mapping):
        raise MotorTableError(source, None, "friction", "expected a [friction] section")
    _known_keys(row, _FRICTION_FIELDS, source, None, "field", prefix="friction.")
    kind = row.get("model", "exact")
    if kind not in FRICTION_KINDS:
        raise MotorTableError(
            source, None, "friction.model", f"got {kind!r}, expected {_FRICTION_FIELDS['model']}"
        )
    values: dict[str, Any] = {"kind": kind}
    for name in ("rest_band", "smoothing"):
        if name in row:
            fail = functools.partial(MotorTableError, source, None, f"friction.{name}")
            values[name] = check_number(row[name], "", fail, low=0.0, low_open=True,
                                        unit="rad/s", expected=_FRICTION_WIDTHS[name])
    return FrictionModel(**values)


def _motor_from_dict(joint: str, row: Any, source: str) -> Motor:
    if not isinstance(row, Mapping):
        raise MotorTableError(source, joint, None, "expected a table of motor fields")
    _known_keys(row, {**_MOTOR_FIELDS, "amplifier": ""}, source, joint, "field")
    values: dict[str, Any] = {
        name: _number(row, name, spec, source, joint) for name, spec in _MOTOR_FIELDS.items()
    }
    amp_row = row.get("amplifier")
    if not isinstance(amp_row, Mapping):
        raise MotorTableError(
            source, joint, "amplifier", "missing [joints.<name>.amplifier] section"
        )
    _known_keys(amp_row, _AMPLIFIER_FIELDS, source, joint, "field", prefix="amplifier.")
    amp: dict[str, Any] = {
        name: _number(amp_row, name, spec, source, joint, prefix="amplifier.")
        for name, spec in _AMPLIFIER_FIELDS.items()
    }
    motor_kwargs: dict[str, Any] = {
        "joint": joint,
        "amplifier": Amplifier(**amp),
        # gear_ratio None: let the robot loader take a URDF <transmission>, or 1.
        "gear_ratio": values.pop("gear_ratio"),
        "rotor_inertia": values.pop("rotor_inertia") or 0.0,
        "gear_efficiency": values.pop("gear_efficiency") or 1.0,
    }
    motor_kwargs.update(values)
    return Motor(**motor_kwargs)


def _number(
    row: Mapping[str, Any],
    name: str,
    spec: tuple[bool, tuple[float, float], str],
    source: str,
    joint: str,
    prefix: str = "",
) -> float | None:
    required, (low, high), meaning = spec
    if name not in row:
        if required:
            raise MotorTableError(source, joint, prefix + name, f"missing; expected {meaning}")
        return None
    value = row[name]

    def fail(problem: str) -> MotorTableError:
        return MotorTableError(source, joint, prefix + name, problem)

    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise fail(f"got {value!r}, expected a finite number: {meaning}")
    if isinstance(value, int) and abs(value) > high:  # also before float() can overflow
        raise fail(f"got an integer of {value.bit_length()} bits, expected {meaning} in "
                   f"[{low:g}, {high:g}]")
    number = float(value)
    if not math.isfinite(number):
        raise fail(f"got {value!r}, expected a finite number: {meaning}")
    if number <= 0 < low:
        raise fail(f"got {value!r}, expected > 0: {meaning}")
    if number < 0 <= low:
        raise fail(f"got {value!r}, expected >= 0: {meaning}")
    if not low <= number <= high:
        raise fail(f"got {value!r}, expected {meaning} in [{low:g}, {high:g}] (the range in "
                   "which the electrical model stays finite)")
    return number


@dataclass(frozen=True)
class MotorParameters:
    """The motor data of the planned joints as arrays ``(n_joints,)``, in joint order.

    These arrays (or CasADi symbols of the same shape, for motor-sizing studies) are what the
    electrical model below and the planner's constraints read.
    """

    gear_ratio: Any
    torque_constant: Any
    resistance: Any
    inductance: Any
    gear_efficiency: Any
    current_limit: Any
    """Ī = min(Ī_p, Ī_A) [A]."""
    voltage_limit: Any
    """Ū = min(U_nom, Ū_A) [V]."""
    current_rate_limit: Any
    """dĪ_A [A/s]."""
    continuous_current: Any
    """Ī_c [A]."""
    max_motor_speed: Any
    """[rad/s] at the motor shaft."""
    rotor_inertia: Any = None
    """J_m [kg·m²] at the motor shaft; J_m·N² adds to the joint inertia (eq. 5). None: the
    robot's own (its motor table's), filled in by the planner and the audit
    (:meth:`completed`)."""

    @classmethod
    def from_motors(cls, motors: tuple[Motor, ...]) -> MotorParameters:
        """The motor data of a table's motors, in their order."""
        def column(get):
            return np.array([float(get(m)) for m in motors])

        return cls(
            gear_ratio=column(lambda m: m.gear_ratio),
            torque_constant=column(lambda m: m.torque_constant),
            resistance=column(lambda m: m.resistance),
            inductance=column(lambda m: m.inductance),
            gear_efficiency=column(lambda m: m.gear_efficiency),
            current_limit=column(lambda m: m.current_limit),
            voltage_limit=column(lambda m: m.voltage_limit),
            current_rate_limit=column(lambda m: m.amplifier.max_current_rate),
            continuous_current=column(lambda m: m.continuous_current),
            max_motor_speed=column(lambda m: m.max_motor_speed),
            rotor_inertia=column(lambda m: m.rotor_inertia),
        )

    def completed(self, own: MotorParameters) -> MotorParameters:
        """These motor data with every field left None taken from ``own`` (a robot's)."""
        missing = {f.name: getattr(own, f.name) for f in fields(self)
                   if getattr(self, f.name) is None}
        return replace(self, **missing) if missing else self

    def names(self) -> tuple[str, ...]:
        """The field names, in order (for packing them into a CasADi parameter vector)."""
        return tuple(f.name for f in fields(self))


def reflected_inertia(params: MotorParameters):
    """J_m·N² [kg·m²]: the rotor inertia seen at the joint (eq. 5), what Pinocchio's armature
    holds; it adds J_m·N²·q̈ to the joint torque and J_m·N²·q⃛ to its rate.
    """
    return params.rotor_inertia * params.gear_ratio**2


def motor_current(params: MotorParameters, joint_torque):
    """I = Γ_m / K = Γ / (N·η·K) [A] (eqs. 3b, 4, 7b); Γ [N·m] is the joint torque of eq. (5)."""
    return joint_torque / (params.gear_ratio * params.gear_efficiency * params.torque_constant)


def motor_current_rate(params: MotorParameters, joint_torque_rate):
    """dI/dt [A/s] from the time derivative of the joint torque dΓ/dt [N·m/s]."""
    return motor_current(params, joint_torque_rate)


def motor_speed(params: MotorParameters, joint_velocity):
    """q̇_m = N·q̇ [rad/s] (eq. 3a)."""
    return params.gear_ratio * joint_velocity


def motor_voltage(params: MotorParameters, current, current_rate, joint_velocity):
    """U = L·dI/dt + R·I + K·N·q̇ [V] (eqs. 7a, 11), with K the back-EMF constant [V·s/rad]."""
    return (
        params.inductance * current_rate
        + params.resistance * current
        + params.torque_constant * motor_speed(params, joint_velocity)
    )
