"""The candidates of a design study: which drive each chosen joint gets.

A :class:`Candidate` holds the motor-table rows of the chosen joints (the other joints keep the
robot's own table). Candidates come from a catalogue (every combination of motor, gearhead and
amplifier per joint, optionally filtered by name patterns), from the robot's own table, and from
``--vary`` ranges of motor-table fields applied on top of either (a grid, or a random sample).
"""

from __future__ import annotations

import dataclasses
import fnmatch
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..drives.catalog import Catalog, drive_mass, drive_motor
from ..model.motors import Motor
from ..model.robot import Robot
from ..support.parsing import parse_float
from .errors import StudyError

#: More candidates than this is an error unless the caller raises the limit.
MAX_CANDIDATES = 20000

#: Fields --vary accepts: name -> (strictly positive, at most 1, meaning).
VARY_FIELDS: dict[str, tuple[bool, bool, str]] = {
    "gear_ratio": (True, False, "N [-]"),
    "rotor_inertia": (False, False, "J_m [kg m^2]"),
    "gear_efficiency": (True, True, "eta [-] in (0, 1]"),
    "resistance": (True, False, "R [ohm]"),
    "inductance": (False, False, "L [H]"),
    "torque_constant": (True, False, "K [N m/A]"),
    "peak_current": (True, False, "I_p [A]"),
    "continuous_current": (True, False, "I_c [A]"),
    "max_motor_speed": (True, False, "[rad/s] at the motor"),
    "amplifier.max_current": (True, False, "I_A [A]"),
    "amplifier.max_voltage": (True, False, "U_A [V]"),
    "amplifier.nominal_voltage": (True, False, "U_nom [V]"),
    "amplifier.max_current_rate": (True, False, "dI_A [A/s]"),
}


@dataclass(frozen=True)
class DriveChoice:
    """The catalogue products of one joint's drive."""

    joint: str
    motor: str
    gearhead: str
    amplifier: str


@dataclass(frozen=True)
class Candidate:
    """One assignment of drives to the chosen joints."""

    label: str
    """Unique within a study; the key of its output row."""
    motors: tuple[Motor, ...]
    """The motor-table rows of the chosen joints."""
    drive_mass: float = math.nan
    """[kg] the drives add (motors + gearheads); NaN when unknown (not from a catalogue)."""
    choices: tuple[DriveChoice, ...] = ()
    overrides: tuple[tuple[str, str, float], ...] = ()
    """(joint, field, value) set by --vary."""


@dataclass(frozen=True)
class VarySpec:
    """A --vary range: ``field=low:high:count[:log]`` or ``field=v1,v2,...``."""

    field: str
    values: tuple[float, ...]
    low: float
    high: float
    log: bool = False


def chosen_joints(robot: Robot, joints: Sequence[str] | None) -> tuple[str, ...]:
    """The joints the study sizes (default: all), checked against the robot."""
    if joints is None:
        return robot.joint_names
    out = []
    for joint in joints:
        if joint not in robot.joint_names:
            raise StudyError(f"--joints: {robot.name} has no joint '{joint}'; its joints are "
                             f"{', '.join(robot.joint_names)}")
        if joint in out:
            raise StudyError(f"--joints: joint '{joint}' is given twice")
        out.append(joint)
    if not out:
        raise StudyError("--joints: no joint given")
    return tuple(out)


def base_candidate(robot: Robot, joints: Sequence[str]) -> Candidate:
    """The robot's own motor table for the chosen joints."""
    table = robot.require_motors()
    return Candidate(label="table", motors=tuple(table[j] for j in joints))


def catalog_candidates(
    catalog: Catalog,
    robot: Robot,
    joints: Sequence[str],
    *,
    motors: Sequence[str] = ("*",),
    gearheads: Sequence[str] = ("*",),
    amplifiers: Sequence[str] = ("*",),
    limit: int = MAX_CANDIDATES,
) -> tuple[Candidate, ...]:
    """Every combination of (motor, gearhead, amplifier) per chosen joint, the products picked
    by shell-style name patterns; the joint's friction is the robot's.
    """
    table = robot.require_motors()
    picked = {
        "motor": _pick(catalog.motors, motors, "--motors"),
        "gearhead": _pick(catalog.gearheads, gearheads, "--gearheads"),
        "amplifier": _pick(catalog.amplifiers, amplifiers, "--amplifiers"),
    }
    per_joint = len(picked["motor"]) * len(picked["gearhead"]) * len(picked["amplifier"])
    total = per_joint ** len(joints)
    if total > limit:
        raise StudyError(
            f"the catalogue gives {total} candidates ({per_joint} drives per joint, "
            f"{len(joints)} joints), more than the limit of {limit}; narrow --motors, "
            "--gearheads, --amplifiers or --joints"
        )
    options = []
    for joint in joints:
        base = table[joint]
        rows = []
        for m, g, a in itertools.product(picked["motor"], picked["gearhead"],
                                          picked["amplifier"]):
            motor, gear, amp = catalog.motor(m), catalog.gearhead(g), catalog.amplifier(a)
            rows.append((DriveChoice(joint, m, g, a),
                         drive_motor(joint, motor, gear, amp,
                                     coulomb_friction=base.coulomb_friction,
                                     viscous_friction=base.viscous_friction),
                         drive_mass(motor, gear)))
        options.append(rows)
    out = []
    for combo in itertools.product(*options):
        label = "; ".join(f"{c.joint}={c.motor} + {c.gearhead} + {c.amplifier}"
                          for c, _, _ in combo)
        out.append(Candidate(label=label, motors=tuple(m for _, m, _ in combo),
                             drive_mass=float(sum(mass for _, _, mass in combo)),
                             choices=tuple(c for c, _, _ in combo)))
    return tuple(out)


def _pick(products, patterns: Sequence[str], flag: str) -> list[str]:
    names = [n for n in products if any(fnmatch.fnmatchcase(n, p) for p in patterns)]
    if not names:
        raise StudyError(f"{flag} {','.join(patterns)}: matches no catalogue entry; the entries "
                         f"are {', '.join(sorted(products))}")
    return names


def parse_vary(text: str) -> VarySpec:
    """``gear_ratio=1:50:10`` (10 values from 1 to 50), ``...:log`` (log-spaced) or
    ``gear_ratio=1,5,10``; the field must be a motor-table field of :data:`VARY_FIELDS`.
    """
    flag = f"--vary {text}"
    name, sep, spec = text.partition("=")
    name = name.strip()
    if not sep or not spec.strip():
        raise StudyError(f"{flag}: expected FIELD=LOW:HIGH:COUNT or FIELD=V1,V2,...")
    if name not in VARY_FIELDS:
        raise StudyError(f"{flag}: unknown field '{name}'; the fields are "
                         f"{', '.join(VARY_FIELDS)}")
    positive, at_most_one, meaning = VARY_FIELDS[name]
    log = False
    if ":" in spec:
        parts = spec.split(":")
        if len(parts) == 4 and parts[3] == "log":
            log, parts = True, parts[:3]
        if len(parts) != 3:
            raise StudyError(f"{flag}: expected LOW:HIGH:COUNT (optionally :log)")
        low, high = (_number(p, flag) for p in parts[:2])
        try:
            count = int(parts[2])
        except ValueError:
            raise StudyError(f"{flag}: COUNT '{parts[2]}' is not a whole number") from None
        if count < 1 or high < low or (count > 1 and high == low):
            raise StudyError(f"{flag}: empty range (need LOW < HIGH and COUNT >= 1, or LOW = "
                             "HIGH with COUNT = 1)")
        if log and low <= 0:
            raise StudyError(f"{flag}: a log range needs LOW > 0")
        values = (np.geomspace(low, high, count) if log else np.linspace(low, high, count))
        vals = tuple(float(v) for v in values)
    else:
        vals = tuple(_number(p, flag) for p in spec.split(","))
        low, high = min(vals), max(vals)
    for v in vals:
        if (positive and v <= 0) or v < 0 or (at_most_one and v > 1):
            bound = "in (0, 1]" if at_most_one else ("> 0" if positive else ">= 0")
            raise StudyError(f"{flag}: value {v:g} is not physical; {name} is {meaning}, "
                             f"expected {bound}")
    return VarySpec(field=name, values=vals, low=low, high=high, log=log)


def _number(text: str, flag: str) -> float:
    """A value of a ``--vary`` range or list, read strictly (:func:`parse_float`)."""
    return parse_float(text, flag, StudyError)


def vary_candidates(
    bases: Sequence[Candidate],
    specs: Sequence[VarySpec],
    *,
    sample: int | None = None,
    seed: int = 0,
    limit: int = MAX_CANDIDATES,
) -> tuple[Candidate, ...]:
    """Each base candidate with every combination of the --vary values on every chosen joint
    (a grid: the product over fields and joints), or with ``sample`` random draws per base
    (uniform in [low, high], log-uniform for log ranges).
    """
    if not specs:
        return tuple(bases)
    if not bases:
        raise StudyError("no candidates to vary")
    joints = [m.joint for m in bases[0].motors]
    axes = [(joint, spec) for joint in joints for spec in specs]
    rng = np.random.default_rng(seed)
    if sample is not None:
        if sample < 1:
            raise StudyError(f"--random {sample}: expected a number of samples >= 1")
        draws = [tuple(_draw(spec, rng) for _, spec in axes) for _ in range(sample)]
    else:
        draws = list(itertools.product(*(spec.values for _, spec in axes)))
    total = len(draws) * len(bases)
    if total > limit:
        raise StudyError(f"--vary gives {total} candidates, more than the limit of {limit}; "
                         "use fewer values or --random")
    out = []
    for base in bases:
        for values in draws:
            overrides = tuple((j, s.field, float(v)) for (j, s), v in zip(axes, values,
                                                                           strict=True))
            motors = tuple(_override(m, [(f, v) for j, f, v in overrides if j == m.joint])
                           for m in base.motors)
            tag = ", ".join(f"{j}.{f}={v:.6g}" for j, f, v in overrides)
            label = tag if base.label == "table" else f"{base.label}; {tag}"
            out.append(dataclasses.replace(base, label=label, motors=motors,
                                           overrides=base.overrides + overrides))
    return tuple(out)


def _draw(spec: VarySpec, rng: np.random.Generator) -> float:
    if spec.log:
        return float(np.exp(rng.uniform(np.log(spec.low), np.log(spec.high))))
    return float(rng.uniform(spec.low, spec.high))


def _override(motor: Motor, pairs: Sequence[tuple[str, float]]) -> Motor:
    for name, value in pairs:
        if name.startswith("amplifier."):
            amp = dataclasses.replace(motor.amplifier, **{name.split(".", 1)[1]: value})
            motor = dataclasses.replace(motor, amplifier=amp)
        else:
            motor = dataclasses.replace(motor, **{name: value})  # type: ignore[arg-type]
    return motor
