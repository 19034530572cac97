"""The drive catalogue: the shipped files, unit conversions, the drive row, and every bad input."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from emtraj.drives.catalog import (
    DIRECT_DRIVE,
    SHIPPED_CATALOG,
    CatalogError,
    drive_mass,
    drive_motor,
    load_catalog,
)
from emtraj.model.motors import MotorTable
from emtraj.model.robot import load_robot

RPM = 2 * math.pi / 60  # rad/s per rpm
SCARA_DIR = Path(__file__).resolve().parent.parent / "robots" / "scara_irccyn"


@pytest.fixture(scope="module")
def catalog():
    return load_catalog()


def test_shipped_catalogue_sizes_and_provenance(catalog):
    assert len(catalog.motors) >= 20, len(catalog.motors)
    assert len(catalog.gearheads) - 1 >= 10, len(catalog.gearheads)  # minus the built-in direct
    assert catalog.amplifiers
    for table in (catalog.motors, catalog.gearheads, catalog.amplifiers):
        for name, entry in table.items():
            if name == DIRECT_DRIVE:
                continue
            p = entry.provenance
            assert p.maker and p.series and p.source, name
            if not p.verified:
                assert p.note, f"{name}: unverified fields without a note"


def test_unit_conversions_against_the_datasheet_figures(catalog):
    re65 = catalog.motor("maxon RE 65 48V (353297)")
    # maxon: 5500 rpm, 1340 g cm^2, 123 mNm/A, 0.161 mH, 2100 g
    assert re65.max_speed == pytest.approx(5500 * RPM, rel=1e-5)
    assert re65.rotor_inertia == pytest.approx(1340e-7, rel=1e-12)
    assert re65.torque_constant == pytest.approx(123e-3)
    assert re65.inductance == pytest.approx(0.161e-3)
    assert re65.mass == pytest.approx(2.1)
    gear = catalog.gearhead("Beckhoff AG2400-TP010 MF i=7")
    assert gear.input_inertia == pytest.approx(0.48e-4)   # 0.48 kg cm^2
    assert gear.max_input_speed == pytest.approx(7500 * RPM, rel=1e-5)
    magmotor = catalog.motor("Magmotor C33-I-200FX")
    assert magmotor.torque_constant == pytest.approx(31.4 * 7.0615518e-3, rel=1e-4)  # oz-in/A


def test_drive_row_and_its_armature_in_pinocchio(catalog, tmp_path):
    motor = catalog.motor("maxon RE 65 48V (353297)")
    gear = catalog.gearhead("Beckhoff AG2400-TP010 MF i=10")
    amp = catalog.amplifier("IRCCyN SCARA axis 1 (Table 1)")
    row = drive_motor("joint1", motor, gear, amp, coulomb_friction=0.62, viscous_friction=0.07)
    assert row.gear_ratio == 10.0 and row.gear_efficiency == 0.97
    assert row.rotor_inertia == pytest.approx(motor.rotor_inertia + gear.input_inertia)
    # T2B / (N eta K) = 126 / (10 * 0.97 * 0.123) = 105.6 A < 131 A: the gearhead caps I_p.
    assert row.peak_current == pytest.approx(126.0 / (10 * 0.97 * 0.123))
    assert row.continuous_current == pytest.approx(6.8)  # T2N bound 67.9 A is above I_c
    assert row.max_motor_speed == pytest.approx(min(motor.max_speed, gear.max_input_speed))
    assert row.current_limit == pytest.approx(11.84)  # the amplifier's 11.84 A is smaller still
    assert row.amplifier.nominal_voltage == 48.0 and row.voltage_limit == 40.0
    assert drive_mass(motor, gear) == pytest.approx(2.1 + 3.8)
    base = load_robot(SCARA_DIR)
    table = MotorTable("test", (row, base.motors["joint2"]))
    robot = load_robot(SCARA_DIR, motors=table)
    # Pinocchio's armature is J_m N^2 (eq. 5): here (J_rotor + J_gear) * 100.
    v = robot.model.joints[robot.model.getJointId("joint1")].idx_v
    assert robot.model.armature[v] == pytest.approx((1.34e-4 + 0.40e-4) * 100)


def test_direct_drive_is_built_in(catalog):
    direct = catalog.gearhead(DIRECT_DRIVE)
    assert direct.ratio == 1.0 and direct.efficiency == 1.0 and direct.mass == 0.0
    assert math.isinf(direct.peak_output_torque)


def _copy(tmp_path: Path) -> Path:
    folder = tmp_path / "cat"
    shutil.copytree(SHIPPED_CATALOG, folder, ignore=shutil.ignore_patterns("*.md"))
    return folder


def _edit(folder: Path, file: str, old: str, new: str) -> None:
    path = folder / file
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))


BAD_CASES = [
    # file, old text, new text, expected fragments of the one-line message
    ("motors.toml", "resistance = 0.365            # terminal resistance 0.365 ohm\n", "",
     ["motors.toml", "maxon RE 65 48V (353297)", "'resistance'", "missing"]),
    ("motors.toml", "resistance = 0.365 ", "resistance = -0.365 ",
     ["maxon RE 65", "'resistance'", "expected > 0"]),
    ("motors.toml", "torque_constant = 0.123 ", "torque_konstant = 0.123 ",
     ["'torque_konstant'", "unknown field", "did you mean 'torque_constant'"]),
    ("motors.toml", 'kind = "DC"', 'kind = "AC"', ["'kind'", "DC", "BLDC"]),
    ("motors.toml", "mass = 2.1  ", 'mass = "heavy"  ', ["'mass'", "finite number"]),
    ("gearheads.toml", "efficiency = 0.97\ninput_inertia = 7.8e-5",
     "efficiency = 1.7\ninput_inertia = 7.8e-5", ["gearheads.toml", "i=4", "'efficiency'",
                                                   "(0, 1]"]),
    ("gearheads.toml", "ratio = 4.0", "ratio = 0.5", ["'ratio'", "N >= 1"]),
    ("gearheads.toml", "peak_output_torque = 172.0", "peak_output_torque = 17.0",
     ["'peak_output_torque'", "below rated_output_torque"]),
    ("amplifiers.toml", "max_voltage = 40.0", "max_voltage = 0.0",
     ["amplifiers.toml", "axis 1", "'max_voltage'", "> 0"]),
    ("amplifiers.toml", 'note = "not a product: the illustrative amplifier of the shipped UR5 '
     'table"', "", ["Generic 48 V", "'verified'", "note"]),
    ("amplifiers.toml", 'max_current_rate = 1.0e4\nverified = true',
     'max_current_rate = 1.0e4\nverified = true\nunverified = ["max_current"]',
     ["axis 1", "'verified'", "set verified = false"]),
    ("motors.toml", 'unverified = ["peak_current", "series"]',
     'unverified = ["peak_curent", "series"]', ["'unverified'", "did you mean 'peak_current'"]),
    ("motors.toml", "[motors.", "[motors.\n", ["motors.toml", "not valid TOML"]),
]


@pytest.mark.parametrize("file,old,new,fragments", BAD_CASES,
                         ids=[f"{c[0]}:{c[3][-1]}" for c in BAD_CASES])
def test_bad_entries_give_one_clear_message(tmp_path, file, old, new, fragments):
    folder = _copy(tmp_path)
    _edit(folder, file, old, new)
    with pytest.raises(CatalogError) as info:
        load_catalog(folder)
    message = str(info.value)
    assert "\n" not in message
    for fragment in fragments:
        assert fragment in message, (fragment, message)


def test_missing_files_and_folder(tmp_path):
    folder = _copy(tmp_path)
    (folder / "motors.toml").unlink()
    with pytest.raises(CatalogError, match="motors.toml: missing"):
        load_catalog(folder)
    with pytest.raises(CatalogError, match="not a folder"):
        load_catalog(tmp_path / "nowhere")
    folder = _copy(tmp_path / "b")
    (folder / "gearheads.toml").unlink()   # optional: direct drive only
    assert list(load_catalog(folder).gearheads) == [DIRECT_DRIVE]


def test_lookup_suggests_a_name(catalog):
    with pytest.raises(CatalogError, match="did you mean 'FAULHABER 3564 K 024 B'"):
        catalog.motor("FAULHABER 3564 K 024")
    assert np.isfinite(catalog.gearhead(DIRECT_DRIVE).ratio)
