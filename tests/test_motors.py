"""emtraj.model.motors: the Motor properties, MotorParameters, the motor table, and the electrical
model
of eqs. (3), (7) and (11) on NumPy arrays and on CasADi expressions."""

from __future__ import annotations

import dataclasses
import pathlib

import casadi as ca
import numpy as np
import pytest

from emtraj.errors import MotorTableError
from emtraj.model.motors import (
    Amplifier,
    Motor,
    MotorParameters,
    MotorTable,
    load_motor_table,
    motor_current,
    motor_current_rate,
    motor_speed,
    motor_table_from_dict,
    motor_voltage,
)
from emtraj.model.robot import load_robot

SCARA_DIR = pathlib.Path(__file__).resolve().parent.parent / "robots" / "scara_irccyn"

# The electrical model is a few multiplications and one division per entry: NumPy and CasADi
# round the same operations alike, to within a couple of ulps.
ARITHMETIC_RTOL = 1e-14


def _motor(joint="j", *, peak=10.0, amp_current=8.0, nominal=48.0, amp_voltage=36.0, **kw):
    fields = dict(
        joint=joint, gear_ratio=50.0, rotor_inertia=2e-5, resistance=1.1, inductance=3e-4,
        torque_constant=0.06, peak_current=peak, continuous_current=3.0, max_motor_speed=600.0,
        amplifier=Amplifier(
            max_current=amp_current, max_voltage=amp_voltage, nominal_voltage=nominal,
            max_current_rate=2e4,
        ),
        gear_efficiency=0.9,
    )
    fields.update(kw)
    return Motor(**fields)


# Three motors with distinct numbers in every field, so that an ordering mistake shows.
MOTORS = (
    _motor("a", peak=10.0, amp_current=8.0, nominal=48.0, amp_voltage=36.0),
    _motor("b", peak=4.0, amp_current=6.0, nominal=24.0, amp_voltage=30.0, gear_ratio=100.0,
           torque_constant=0.03, resistance=2.5, inductance=1e-3, gear_efficiency=0.75),
    _motor("c", peak=12.0, amp_current=12.0, nominal=40.0, amp_voltage=40.0, gear_ratio=1.0,
           torque_constant=1.447, resistance=1.63, inductance=0.002, gear_efficiency=1.0),
)


# -- Motor ---------------------------------------------------------------------------------------


def test_current_limit_is_the_smaller_of_motor_and_amplifier():
    assert _motor(peak=10.0, amp_current=8.0).current_limit == 8.0, "amplifier smaller"
    assert _motor(peak=5.0, amp_current=8.0).current_limit == 5.0, "motor smaller"
    assert _motor(peak=8.0, amp_current=8.0).current_limit == 8.0, "equal"


def test_voltage_limit_is_the_smaller_of_nominal_and_amplifier():
    assert _motor(nominal=48.0, amp_voltage=36.0).voltage_limit == 36.0, "amplifier smaller"
    assert _motor(nominal=24.0, amp_voltage=36.0).voltage_limit == 24.0, "nominal smaller"


def test_derived_joint_quantities():
    motor = _motor(peak=10.0, amp_current=8.0)  # N = 50, J_m = 2e-5, K = 0.06, eta = 0.9
    case = "N=50 J_m=2e-5 K=0.06 eta=0.9"
    assert motor.reflected_inertia == pytest.approx(2e-5 * 50**2, rel=1e-15), case
    assert motor.joint_speed_limit == pytest.approx(600.0 / 50, rel=1e-15), case
    assert motor.continuous_joint_torque == pytest.approx(0.06 * 3.0 * 50 * 0.9, rel=1e-15), case
    assert motor.peak_joint_torque == pytest.approx(0.06 * 8.0 * 50 * 0.9, rel=1e-15), case


# -- MotorParameters -------------------------------------------------------------------------------


def test_motor_parameters_follow_the_order_of_the_motors():
    for order in ((0, 1, 2), (2, 0, 1)):
        motors = tuple(MOTORS[i] for i in order)
        params = MotorParameters.from_motors(motors)
        case = f"order {[m.joint for m in motors]}"
        expected = {
            "gear_ratio": [m.gear_ratio for m in motors],
            "torque_constant": [m.torque_constant for m in motors],
            "resistance": [m.resistance for m in motors],
            "inductance": [m.inductance for m in motors],
            "gear_efficiency": [m.gear_efficiency for m in motors],
            "current_limit": [m.current_limit for m in motors],
            "voltage_limit": [m.voltage_limit for m in motors],
            "current_rate_limit": [m.amplifier.max_current_rate for m in motors],
            "continuous_current": [m.continuous_current for m in motors],
            "max_motor_speed": [m.max_motor_speed for m in motors],
            "rotor_inertia": [m.rotor_inertia for m in motors],
        }
        assert params.names() == tuple(expected), case
        for name, values in expected.items():
            array = getattr(params, name)
            assert isinstance(array, np.ndarray) and array.shape == (3,), f"{case}: {name}"
            assert array.tolist() == values, f"{case}: {name}"


def test_robot_motor_parameters_are_in_urdf_joint_order(tmp_path):
    """A table listing joint2 before joint1 still gives arrays in the URDF's joint order."""
    text = (SCARA_DIR / "motors.toml").read_text()
    first, second = text.index("[joints.joint1]"), text.index("[joints.joint2]")
    swapped = text[:first] + text[second:] + "\n" + text[first:second]
    path = tmp_path / "motors.toml"
    path.write_text(swapped)
    assert load_motor_table(path).joints == ("joint2", "joint1"), "swapped table order"
    robot = load_robot(SCARA_DIR / "robot.urdf", motors=path)
    assert robot.motors.joints == ("joint1", "joint2"), "robot motor order"
    params = robot.motor_parameters
    assert params.torque_constant.tolist() == [1.447, 1.135], "swapped table: K"
    assert params.current_limit.tolist() == [11.84, 6.12], "swapped table: I_bar"


# -- the electrical model ------------------------------------------------------------------------


def _by_hand(motors, torque, torque_rate, velocity):
    """I = Gamma / (N eta K), dI/dt likewise, qd_m = N qd, U = L dI/dt + R I + K N qd."""
    n, eta, k = (np.array([getattr(m, f) for m in motors])
                 for f in ("gear_ratio", "gear_efficiency", "torque_constant"))
    r, ell = (np.array([getattr(m, f) for m in motors]) for f in ("resistance", "inductance"))
    current = torque / (n * eta * k)
    rate = torque_rate / (n * eta * k)
    speed = n * velocity
    return current, rate, speed, ell * rate + r * current + k * speed


def _evaluate(params, torque, torque_rate, velocity):
    current = motor_current(params, torque)
    rate = motor_current_rate(params, torque_rate)
    return current, rate, motor_speed(params, velocity), motor_voltage(params, current, rate,
                                                                       velocity)


@pytest.mark.parametrize("shape", [(3,), (7, 3), (2, 5, 3)], ids=str)
def test_electrical_model_on_numpy_arrays(shape):
    rng = np.random.default_rng(17)
    torque, rate, velocity = (rng.normal(scale=s, size=shape) for s in (20.0, 500.0, 3.0))
    params = MotorParameters.from_motors(MOTORS)
    got = _evaluate(params, torque, rate, velocity)
    expected = _by_hand(MOTORS, torque, rate, velocity)
    for name, g, e in zip(("I", "dI/dt", "qd_m", "U"), got, expected, strict=True):
        assert np.shape(g) == shape, f"{shape}: {name} shape {np.shape(g)}"
        np.testing.assert_allclose(g, e, rtol=ARITHMETIC_RTOL, err_msg=f"{shape}: {name}")


def test_electrical_model_on_casadi_columns():
    """SX column vectors (as inside the NLP) give the numbers NumPy gives."""
    params = MotorParameters.from_motors(MOTORS)
    torque, rate, velocity = (ca.SX.sym(s, 3) for s in ("tau", "tau_rate", "qd"))
    outputs = _evaluate(params, torque, rate, velocity)
    assert all(isinstance(x, ca.SX) and x.shape == (3, 1) for x in outputs), "SX outputs"
    function = ca.Function("electrical", [torque, rate, velocity], list(outputs))
    rng = np.random.default_rng(18)
    for _ in range(10):
        values = [rng.normal(scale=s, size=3) for s in (20.0, 500.0, 3.0)]
        symbolic = [np.asarray(x).ravel() for x in function(*values)]
        numeric = _evaluate(params, *values)
        for name, s, n in zip(("I", "dI/dt", "qd_m", "U"), symbolic, numeric, strict=True):
            np.testing.assert_allclose(s, n, rtol=ARITHMETIC_RTOL, err_msg=f"CasADi {name}")


def test_electrical_model_with_symbolic_motor_parameters():
    """MotorParameters may hold CasADi symbols (motor-sizing studies): same numbers again."""
    numeric = MotorParameters.from_motors(MOTORS)
    symbols = {name: ca.SX.sym(name, 3) for name in numeric.names()}
    params = MotorParameters(**symbols)
    torque, rate, velocity = (ca.SX.sym(s, 3) for s in ("tau", "tau_rate", "qd"))
    voltage = _evaluate(params, torque, rate, velocity)[3]
    function = ca.Function("voltage", [torque, rate, velocity, *symbols.values()], [voltage])
    values = [np.array([3.0, -1.0, 0.5]), np.array([200.0, 50.0, -80.0]),
              np.array([1.0, -2.0, 3.0])]
    got = np.asarray(function(*values, *(getattr(numeric, n) for n in numeric.names()))).ravel()
    np.testing.assert_allclose(
        got, _evaluate(numeric, *values)[3], rtol=ARITHMETIC_RTOL, err_msg="symbolic parameters"
    )


# -- the motor table -----------------------------------------------------------------------------


def _row(**extra):
    row = {
        "resistance": 1.0, "inductance": 0.0, "torque_constant": 0.5, "peak_current": 4.0,
        "continuous_current": 2.0, "max_motor_speed": 100,
        "amplifier": {"max_current": 5, "max_voltage": 24, "nominal_voltage": 24,
                      "max_current_rate": 1e4},
    }
    row.update(extra)
    return row


def test_table_defaults():
    table = motor_table_from_dict({"joints": {"j": _row()}}, source="defaults")
    motor = table["j"]
    case = "table without optional fields"
    assert motor.gear_ratio is None, f"{case}: gear_ratio is left to the URDF"
    assert motor.rotor_inertia == 0.0 and motor.gear_efficiency == 1.0, case
    assert motor.coulomb_friction is None and motor.viscous_friction is None, case
    assert motor.inductance == 0.0, f"{case}: L = 0 is allowed"
    assert isinstance(motor.max_motor_speed, float), f"{case}: integers are read as floats"
    assert motor.current_limit == 4.0 and motor.voltage_limit == 24.0, case


def test_table_lookup():
    table = motor_table_from_dict({"joints": {"x": _row(), "y": _row(resistance=2.0)}})
    assert isinstance(table, MotorTable) and table.joints == ("x", "y"), "joints in table order"
    assert "y" in table and "z" not in table, "membership"
    assert table["y"].resistance == 2.0, "lookup by joint"
    with pytest.raises(KeyError):
        table["z"]
    assert table.source == "<motor table>", "default source"


def test_unreadable_table(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(MotorTableError, match="cannot read the motor table") as excinfo:
        load_motor_table(missing)
    assert str(excinfo.value).startswith(f"{missing}: "), str(excinfo.value)


def test_scara_table_reads_as_written():
    table = load_motor_table(SCARA_DIR / "motors.toml")
    joint1 = table["joint1"]
    expected = dict(gear_ratio=1.0, rotor_inertia=0.0, coulomb_friction=0.62,
                    viscous_friction=0.07, resistance=1.63, inductance=0.002,
                    torque_constant=1.447, peak_current=11.84, continuous_current=12.6,
                    max_motor_speed=7.0, gear_efficiency=1.0)
    for name, value in expected.items():
        assert getattr(joint1, name) == value, f"scara joint1: {name}"
    assert dataclasses.astuple(joint1.amplifier) == (11.84, 40.0, 40.0, 1e4), "scara joint1 amp"
