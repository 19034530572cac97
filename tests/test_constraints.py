"""The constraint families of eq. (14), each at hand-made samples: at its limits, past them, the
RMS of a constant current, continuous joints without stops.

Every expected ratio is worked out by hand from the definitions in the paper (eqs. 8–10, 14).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from emtraj.constraints import (
    DEFAULT_CONSTRAINTS,
    CurrentRate,
    JointPosition,
    MotorSpeed,
    PeakCurrent,
    RMSCurrent,
    Samples,
    Voltage,
)
from emtraj.model.motors import MotorParameters
from emtraj.model.signals import Signals
from emtraj.splines.grids import trapezoid_weights

#: The ratios are a handful of divisions of exact binary fractions: 1e-12 is rounding only.
TOL = 1e-12

#: Two joints: a revolute one with stops [-1, 3] rad and a continuous one (no stops).
LOWER = np.array([-1.0, -np.inf])
UPPER = np.array([3.0, np.inf])

MOTORS = MotorParameters(
    gear_ratio=np.array([10.0, 4.0]),
    torque_constant=np.array([0.5, 0.25]),
    resistance=np.array([1.0, 2.0]),
    inductance=np.array([1e-3, 2e-3]),
    gear_efficiency=np.array([1.0, 1.0]),
    current_limit=np.array([2.0, 4.0]),
    voltage_limit=np.array([24.0, 48.0]),
    current_rate_limit=np.array([1000.0, 500.0]),
    continuous_current=np.array([1.0, 2.0]),
    max_motor_speed=np.array([100.0, 40.0]),
    rotor_inertia=np.array([1e-5, 2e-5]),
)


def samples(**signals: np.ndarray) -> Samples:
    """Samples on three times 0, 0.5, 1 s; every signal not given is zero."""
    t = np.array([0.0, 0.5, 1.0])
    zero = np.zeros((3, 2))
    values = {name: np.asarray(signals.get(name, zero), dtype=float)
              for name in ("q", "qd", "qdd", "qddd", "torque", "current", "current_rate",
                           "voltage")}
    return Samples(signals=Signals(t=t, **values), duration=1.0, weights=trapezoid_weights(t),
                   lower=LOWER, upper=UPPER, motors=MOTORS)


def column(values: list[float]) -> np.ndarray:
    """Joint 1 takes ``values`` over time, joint 2 the same values times 2."""
    v = np.array(values, dtype=float)
    return np.column_stack([v, 2 * v])


def test_position_is_plus_minus_one_at_the_stops_and_continuous_joints_are_left_out():
    s = samples(q=np.array([[-1.0, 5.0], [1.0, -7.0], [3.0, 100.0]]))
    c = JointPosition()
    ratio = np.asarray(c.ratio(s))
    assert ratio.shape == (3, 2)
    np.testing.assert_allclose(ratio[:, 0], [-1.0, 0.0, 1.0], atol=TOL)
    assert c.applies_to(s).tolist() == [True, False]
    past = np.asarray(c.ratio(samples(q=np.array([[3.2, 0.0], [-1.4, 0.0], [0.0, 0.0]]))))
    np.testing.assert_allclose(past[:, 0], [1.1, -1.2, -0.5], atol=TOL)


def test_motor_speed_ratio_reads_the_gear_ratio():
    # |N q̇| / q̇_m: joint 1 at q̇ = 10 rad/s is 10·10/100 = 1 (the limit), joint 2 at q̇ = 20
    # rad/s is 4·20/40 = 2 (twice past it)
    ratio = np.asarray(MotorSpeed().ratio(samples(qd=column([10.0, -5.0, 0.0]))))
    np.testing.assert_allclose(ratio[:, 0], [1.0, -0.5, 0.0], atol=TOL)
    np.testing.assert_allclose(ratio[:, 1], [2.0, -1.0, 0.0], atol=TOL)


def test_peak_current_voltage_and_current_rate_at_and_past_their_limits():
    s = samples(current=column([2.0, -3.0, 0.5]), voltage=column([24.0, -30.0, 12.0]),
                current_rate=column([1000.0, -1500.0, 0.0]))
    np.testing.assert_allclose(np.asarray(PeakCurrent().ratio(s)),
                               [[1.0, 1.0], [-1.5, -1.5], [0.25, 0.25]], atol=TOL)
    np.testing.assert_allclose(np.asarray(Voltage().ratio(s)),
                               [[1.0, 1.0], [-1.25, -1.25], [0.5, 0.5]], atol=TOL)
    np.testing.assert_allclose(np.asarray(CurrentRate().ratio(s)),
                               [[1.0, 4.0], [-1.5, -6.0], [0.0, 0.0]], atol=TOL)


def test_rms_of_a_constant_current_is_that_current_over_the_continuous_one():
    # sqrt((1/T) ∫ I² dt) of a constant I is |I|: 1.5 A / 1 A and 3 A / 2 A
    ratio = np.asarray(RMSCurrent().ratio(samples(current=column([-1.5, -1.5, -1.5]))))
    assert ratio.shape == (1, 2)
    np.testing.assert_allclose(ratio, [[1.5, 1.5]], atol=TOL)
    # 2 A at t = 0 and 0.5 s, 0 A at 1 s: the trapezoid weights on 0, 0.5, 1 s are 1/4, 1/2,
    # 1/4, so mean I² = 4·1/4 + 4·1/2 = 3 A², RMS = sqrt(3) A; over Ī_c = 1 A and 2·sqrt(3) A
    # over Ī_c = 2 A
    half = np.asarray(RMSCurrent().ratio(samples(current=column([2.0, 2.0, 0.0]))))
    np.testing.assert_allclose(half, [[np.sqrt(3.0), np.sqrt(3.0)]], atol=TOL)


def test_every_family_names_itself_for_reports_and_figures():
    names = [c.name for c in DEFAULT_CONSTRAINTS]
    assert names == ["position", "motor_speed", "current", "voltage", "current_rate",
                     "rms_current"]
    for c in DEFAULT_CONSTRAINTS:
        assert c.equation.startswith("14") and c.label and c.formula and c.description
        assert c.title == f"{c.label} ({c.equation})"


@pytest.mark.parametrize("constraint", DEFAULT_CONSTRAINTS, ids=lambda c: c.name)
def test_symbolic_and_numeric_ratios_agree(constraint):
    """The same method serves the NLP (CasADi) and the audit (NumPy)."""
    rng = np.random.default_rng(7)
    values = {name: rng.normal(size=(3, 2)) for name in
              ("q", "qd", "qdd", "qddd", "torque", "current", "current_rate", "voltage")}
    numeric = samples(**values)
    symbolic = Samples(
        signals=Signals(t=numeric.signals.t, **{k: ca.MX(ca.DM(v)) for k, v in values.items()}),
        duration=1.0, weights=numeric.weights, lower=LOWER, upper=UPPER,
        motors=MotorParameters(**{f: ca.DM(getattr(MOTORS, f)) for f in MOTORS.names()}),
    )
    expected = np.asarray(constraint.ratio(numeric))
    got = np.asarray(ca.evalf(constraint.ratio(symbolic)))
    applies = constraint.applies_to(numeric)
    np.testing.assert_allclose(got[:, applies], expected[:, applies], atol=TOL)
