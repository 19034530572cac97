"""Drive catalogues: motors, gearheads and amplifiers from datasheets, and the motor-table row a
(motor, gearhead, amplifier) choice makes.

A catalogue is a folder with ``motors.toml``, ``amplifiers.toml`` and optionally
``gearheads.toml`` (one ``[motors."name"]``, ``[gearheads."name"]`` or ``[amplifiers."name"]``
table per product, SI units; see ``emtraj/drives/catalogs/README.md`` for every field). The shipped
catalogue is :data:`SHIPPED_CATALOG`. Every entry cites its source; a value that was derived or
estimated rather than read from it is listed in the entry's ``unverified`` and explained in its
``note``.

The gearhead's ratings enter the electro-mechanical model as current bounds of its motor: the
output torque Γ = K·I·N·η (eqs. 3b, 4, 7b) stays below the peak output torque T2B when
I ≤ T2B / (N·η·K) (so eq. 9b takes the smaller of that and the motor's Ī_p), and its RMS stays
below the rated output torque T2N when I_rms ≤ T2N / (N·η·K) (eq. 14f with the smaller of that
and Ī_c).
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import EmtrajError
from ..model.motors import Amplifier, Motor

#: The catalogue shipped with emtraj.
SHIPPED_CATALOG = Path(__file__).resolve().parent / "catalogs"

#: The built-in choice of no gearhead: N = 1, η = 1, no inertia and no mass.
DIRECT_DRIVE = "direct"


class CatalogError(EmtrajError):
    """A catalogue file is missing, unreadable, or has an entry with a bad or unknown field."""

    def __init__(self, source: str, entry: str | None, field_name: str | None, problem: str):
        """Name the catalogue file, the entry and the field, and say what is wrong."""
        self.source = source
        self.entry = entry
        self.field = field_name
        where = source
        if entry is not None:
            where += f": entry '{entry}'"
        if field_name is not None:
            where += f": field '{field_name}'"
        super().__init__(f"{where}: {problem}")


@dataclass(frozen=True)
class Provenance:
    """Where an entry's numbers come from, and which of them are not read from the source."""

    maker: str
    series: str
    source: str
    """The datasheet or catalogue (with its year, or the address it was read at)."""
    unverified: tuple[str, ...] = ()
    """Fields derived from other figures or estimated, not read from the source."""
    note: str = ""

    @property
    def verified(self) -> bool:
        """True when every field of the entry was checked against its cited datasheet."""
        return not self.unverified


@dataclass(frozen=True)
class CatalogMotor:
    """A DC or BLDC motor (BLDC as a DC motor: R and L phase to phase, eq. 7)."""

    name: str
    kind: str
    """``"DC"`` (brushed) or ``"BLDC"``."""
    resistance: float
    """R [Ω]."""
    inductance: float
    """L [H]."""
    torque_constant: float
    """K [N·m/A]."""
    rotor_inertia: float
    """J_m [kg·m²]."""
    continuous_current: float
    """Ī_c [A]."""
    peak_current: float
    """Ī_p [A]."""
    nominal_voltage: float
    """U_nom [V]."""
    max_speed: float
    """[rad/s] at the motor shaft."""
    mass: float
    """[kg]."""
    provenance: Provenance
    price_class: str | None = None


@dataclass(frozen=True)
class Gearhead:
    """A gearhead: ratio, efficiency, inertia at its input, mass and output torque ratings."""

    name: str
    ratio: float
    """N [-]: input speed / output speed."""
    efficiency: float
    """η [-] in (0, 1]."""
    input_inertia: float
    """J1 [kg·m²] referred to the input (motor) shaft."""
    mass: float
    """[kg]."""
    rated_output_torque: float
    """T2N [N·m], the continuous output torque."""
    peak_output_torque: float
    """T2B [N·m], the short-term output torque."""
    provenance: Provenance
    max_input_speed: float = math.inf
    """[rad/s] at the input shaft."""
    price_class: str | None = None


@dataclass(frozen=True)
class CatalogAmplifier:
    """A servo amplifier (eq. 10)."""

    name: str
    max_current: float
    """Ī_A [A]."""
    max_voltage: float
    """Ū_A [V]."""
    max_current_rate: float
    """dĪ_A [A/s]."""
    provenance: Provenance
    price_class: str | None = None


#: The direct drive as a gearhead entry.
DIRECT = Gearhead(
    name=DIRECT_DRIVE, ratio=1.0, efficiency=1.0, input_inertia=0.0, mass=0.0,
    rated_output_torque=math.inf, peak_output_torque=math.inf,
    provenance=Provenance("none", "direct drive", "built in"),
)


@dataclass(frozen=True)
class Catalog:
    """The products of one catalogue folder, by name."""

    source: str
    motors: Mapping[str, CatalogMotor] = field(default_factory=dict)
    gearheads: Mapping[str, Gearhead] = field(default_factory=dict)
    """Includes :data:`DIRECT_DRIVE`."""
    amplifiers: Mapping[str, CatalogAmplifier] = field(default_factory=dict)

    def motor(self, name: str) -> CatalogMotor:
        """The motor named ``name``; a CatalogError lists the names there are."""
        return _lookup(self.motors, name, "motor", self.source)

    def gearhead(self, name: str) -> Gearhead:
        """The gearhead named ``name``; a CatalogError lists the names there are."""
        return _lookup(self.gearheads, name, "gearhead", self.source)

    def amplifier(self, name: str) -> CatalogAmplifier:
        """The amplifier named ``name``; a CatalogError lists the names there are."""
        return _lookup(self.amplifiers, name, "amplifier", self.source)


def _lookup(table: Mapping[str, Any], name: str, what: str, source: str):
    if name not in table:
        close = difflib.get_close_matches(name, list(table), n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise CatalogError(source, name, None, f"no such {what} in the catalogue{hint}")
    return table[name]


# -- reading ----------------------------------------------------------------------------------

# Field specs: name -> (required, strictly positive, meaning for messages).
_PROVENANCE = {
    "maker": "the manufacturer", "series": "the product series", "source":
    "the datasheet or catalogue (and its year or address)",
}
_MOTOR_NUMBERS = {
    "resistance": (True, True, "R [ohm]"),
    "inductance": (True, False, "L [H]"),
    "torque_constant": (True, True, "K [N m/A]"),
    "rotor_inertia": (True, False, "J_m [kg m^2]"),
    "continuous_current": (True, True, "I_c [A]"),
    "peak_current": (True, True, "I_p [A]"),
    "nominal_voltage": (True, True, "U_nom [V]"),
    "max_speed": (True, True, "[rad/s] at the motor shaft"),
    "mass": (True, False, "[kg]"),
}
_GEAR_NUMBERS = {
    "ratio": (True, True, "N [-], input speed / output speed, >= 1"),
    "efficiency": (True, True, "eta [-] in (0, 1]"),
    "input_inertia": (True, False, "J1 [kg m^2] at the input shaft"),
    "mass": (True, False, "[kg]"),
    "rated_output_torque": (True, True, "T2N [N m]"),
    "peak_output_torque": (True, True, "T2B [N m]"),
    "max_input_speed": (False, True, "[rad/s] at the input shaft"),
}
_AMP_NUMBERS = {
    "max_current": (True, True, "I_A [A]"),
    "max_voltage": (True, True, "U_A [V]"),
    "max_current_rate": (True, True, "dI_A [A/s]"),
}
_COMMON = {"verified", "unverified", "note", "price_class"}


def load_catalog(folder: str | Path = SHIPPED_CATALOG) -> Catalog:
    """Read and validate a catalogue folder (``motors.toml``, ``amplifiers.toml`` and optionally
    ``gearheads.toml``); one :class:`CatalogError` naming file, entry and field otherwise.
    """
    root = Path(folder)
    if not root.is_dir():
        raise CatalogError(str(root), None, None, "not a folder; expected a catalogue folder "
                           "with motors.toml, gearheads.toml and amplifiers.toml")
    motors = _read_section(root / "motors.toml", "motors", _motor, required=True)
    gearheads = _read_section(root / "gearheads.toml", "gearheads", _gearhead, required=False)
    if DIRECT_DRIVE in gearheads:
        raise CatalogError(str(root / "gearheads.toml"), DIRECT_DRIVE, None,
                           f"'{DIRECT_DRIVE}' is built in (no gearhead); rename the entry")
    amplifiers = _read_section(root / "amplifiers.toml", "amplifiers", _amplifier, required=True)
    return Catalog(source=str(root), motors=motors, gearheads={DIRECT_DRIVE: DIRECT, **gearheads},
                   amplifiers=amplifiers)


def _read_section(path: Path, section: str, build, required: bool) -> dict[str, Any]:
    source = str(path)
    if not path.is_file():
        if required:
            raise CatalogError(source, None, None, f"missing; a catalogue needs {path.name}")
        return {}
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise CatalogError(source, None, None, f"cannot read ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise CatalogError(source, None, None, f"not valid TOML ({exc})") from None
    extra = set(data) - {section}
    if extra:
        raise CatalogError(source, None, sorted(extra)[0],
                           f"unknown section; expected only [{section}.\"<name>\"] tables")
    entries = data.get(section)
    if not isinstance(entries, Mapping) or not entries:
        raise CatalogError(source, None, section,
                           f"expected at least one [{section}.\"<name>\"] table")
    out = {}
    for name, row in entries.items():
        if not isinstance(row, Mapping):
            raise CatalogError(source, name, None, "expected a table of fields")
        out[name] = build(name, row, source)
    return out


def _check_fields(row: Mapping[str, Any], known: set[str], source: str, name: str) -> None:
    for key in row:
        if key not in known:
            close = difflib.get_close_matches(key, sorted(known), n=1)
            hint = f"did you mean '{close[0]}'?" if close else \
                f"the fields are {', '.join(sorted(known))}"
            raise CatalogError(source, name, key, f"unknown field; {hint}")


def _numbers(row, specs, source, name) -> dict[str, float]:
    values = {}
    for key, (required, positive, meaning) in specs.items():
        if key not in row:
            if required:
                raise CatalogError(source, name, key, f"missing; expected {meaning}")
            continue
        value = row[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            raise CatalogError(source, name, key,
                               f"got {value!r}, expected a finite number: {meaning}")
        if positive and value <= 0 or value < 0:
            bound = "> 0" if positive else ">= 0"
            raise CatalogError(source, name, key, f"got {value}, expected {bound}: {meaning}")
        values[key] = float(value)
    return values


def _provenance(row, source, name, numeric: set[str]) -> Provenance:
    texts = {}
    for key, meaning in _PROVENANCE.items():
        value = row.get(key)
        if not isinstance(value, str) or not value.strip():
            raise CatalogError(source, name, key, f"missing; expected {meaning} (text)")
        texts[key] = value.strip()
    verified = row.get("verified")
    if not isinstance(verified, bool):
        raise CatalogError(source, name, "verified",
                           "missing; expected true (every value read from the source) or false "
                           "(then list the others in 'unverified' and explain them in 'note')")
    unverified = row.get("unverified", [])
    if not isinstance(unverified, list) or not all(isinstance(u, str) for u in unverified):
        raise CatalogError(source, name, "unverified", "expected a list of field names")
    allowed = numeric | set(_PROVENANCE)
    for item in unverified:
        if item not in allowed:
            close = difflib.get_close_matches(item, sorted(allowed), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise CatalogError(source, name, "unverified", f"'{item}' is not a field{hint}")
    note = row.get("note", "")
    if not isinstance(note, str):
        raise CatalogError(source, name, "note", "expected text")
    if verified and unverified:
        raise CatalogError(source, name, "verified",
                           "is true but 'unverified' lists fields; set verified = false")
    if not verified and (not unverified or not note.strip()):
        raise CatalogError(source, name, "verified",
                           "is false: list the unverified fields in 'unverified' and say how "
                           "they were obtained in 'note'")
    return Provenance(maker=texts["maker"], series=texts["series"], source=texts["source"],
                      unverified=tuple(unverified), note=note.strip())


def _price(row, source, name) -> str | None:
    value = row.get("price_class")
    if value is not None and not isinstance(value, str):
        raise CatalogError(source, name, "price_class", "expected text, e.g. \"$$\"")
    return value


def _motor(name: str, row: Mapping[str, Any], source: str) -> CatalogMotor:
    _check_fields(row, set(_MOTOR_NUMBERS) | set(_PROVENANCE) | _COMMON | {"kind"}, source, name)
    kind = row.get("kind")
    if kind not in ("DC", "BLDC"):
        raise CatalogError(source, name, "kind", f"got {kind!r}, expected \"DC\" or \"BLDC\"")
    values = _numbers(row, _MOTOR_NUMBERS, source, name)
    if values["peak_current"] < values["continuous_current"]:
        raise CatalogError(source, name, "peak_current",
                           f"got {values['peak_current']} A, below continuous_current "
                           f"{values['continuous_current']} A")
    return CatalogMotor(name=name, kind=kind, **values,
                        provenance=_provenance(row, source, name, set(_MOTOR_NUMBERS)),
                        price_class=_price(row, source, name))


def _gearhead(name: str, row: Mapping[str, Any], source: str) -> Gearhead:
    _check_fields(row, set(_GEAR_NUMBERS) | set(_PROVENANCE) | _COMMON, source, name)
    values = _numbers(row, _GEAR_NUMBERS, source, name)
    if values["efficiency"] > 1.0:
        raise CatalogError(source, name, "efficiency",
                           f"got {values['efficiency']}, expected a value in (0, 1]")
    if values["ratio"] < 1.0:
        raise CatalogError(source, name, "ratio",
                           f"got {values['ratio']}, expected a reduction N >= 1")
    if values["peak_output_torque"] < values["rated_output_torque"]:
        raise CatalogError(source, name, "peak_output_torque",
                           f"got {values['peak_output_torque']} N m, below rated_output_torque "
                           f"{values['rated_output_torque']} N m")
    return Gearhead(name=name, **values,
                    provenance=_provenance(row, source, name, set(_GEAR_NUMBERS)),
                    price_class=_price(row, source, name))


def _amplifier(name: str, row: Mapping[str, Any], source: str) -> CatalogAmplifier:
    _check_fields(row, set(_AMP_NUMBERS) | set(_PROVENANCE) | _COMMON, source, name)
    values = _numbers(row, _AMP_NUMBERS, source, name)
    return CatalogAmplifier(name=name, **values,
                            provenance=_provenance(row, source, name, set(_AMP_NUMBERS)),
                            price_class=_price(row, source, name))


# -- the drive as a motor-table row -----------------------------------------------------------


def drive_motor(
    joint: str,
    motor: CatalogMotor,
    gearhead: Gearhead,
    amplifier: CatalogAmplifier,
    *,
    coulomb_friction: float | None = None,
    viscous_friction: float | None = None,
) -> Motor:
    """The motor-table row of one joint driven by ``motor`` through ``gearhead`` and fed by
    ``amplifier``.

    gear_ratio = N, gear_efficiency = η, rotor_inertia = J_m + J1 (the gearhead's inertia at its
    input adds to the rotor's, eq. 5), max_motor_speed = min(motor, gearhead input) [rad/s];
    the gearhead's output torque ratings become current bounds (module docstring). Friction is
    the joint's (the robot's), given by the caller, not the catalogue's.
    """
    torque_per_amp = motor.torque_constant * gearhead.ratio * gearhead.efficiency  # [N·m/A]
    return Motor(
        joint=joint,
        gear_ratio=gearhead.ratio,
        rotor_inertia=motor.rotor_inertia + gearhead.input_inertia,
        resistance=motor.resistance,
        inductance=motor.inductance,
        torque_constant=motor.torque_constant,
        peak_current=min(motor.peak_current, gearhead.peak_output_torque / torque_per_amp),
        continuous_current=min(motor.continuous_current,
                               gearhead.rated_output_torque / torque_per_amp),
        max_motor_speed=min(motor.max_speed, gearhead.max_input_speed),
        amplifier=Amplifier(
            max_current=amplifier.max_current,
            max_voltage=amplifier.max_voltage,
            nominal_voltage=motor.nominal_voltage,
            max_current_rate=amplifier.max_current_rate,
        ),
        coulomb_friction=coulomb_friction,
        viscous_friction=viscous_friction,
        gear_efficiency=gearhead.efficiency,
    )


def drive_mass(motor: CatalogMotor, gearhead: Gearhead) -> float:
    """The mass [kg] the drive adds: motor plus gearhead (the amplifier sits off the arm)."""
    return motor.mass + gearhead.mass
