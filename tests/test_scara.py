"""The paper's direct-drive SCARA (Chettibi & Lemoine 2007, sec. IV) against eqs. (16), (17) and
Table 1: the URDF and motor table in robots/scara_irccyn must reproduce the identified model."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio
import pytest

from emtraj.model.motors import motor_current, motor_current_rate, motor_speed, motor_voltage

N_STATES = 50

# M(q) from CRBA against eq. (16): the URDF's link parameters were chosen so that the identified
# coefficients come out exactly (see the comment in robot.urdf); entries are at most ~4 kg m^2, so
# double-precision rounding leaves ~1e-15.  1e-12 still catches a coefficient off in its 4th digit.
MASS_MATRIX_ATOL = 1e-12
# Torques assembled from the same products in another order (RNEA vs. the closed form): rounding
# only, on torques of at most a few hundred N m at the velocities drawn here.
TORQUE_ATOL = 1e-10
# Voltage/current identities are a few multiplications: rounding only.
ELECTRICAL_RTOL = 1e-12
# c(q, qd) from central finite differences of M(q) with step FD_STEP: truncation ~ FD_STEP^2 * 0.3
# ~ 3e-13, rounding ~ eps * 4 / FD_STEP ~ 1e-9 per derivative, times qd^2 <= 2e3 here: ~ 2e-6.
FD_STEP = 1e-6
CORIOLIS_FD_ATOL = 1e-5
# The printed eq. (16) terms differ from the rigid-body ones by O(h qd^2) ~ 1 N m at the check
# state below; anything above 1e-3 N m is a real difference, not rounding.
PRINTED_DIFFERENCE_MIN = 1e-3


def _rng(offset: int) -> np.random.Generator:
    return np.random.default_rng(20070131 + offset)


def _random_states(rng: np.random.Generator, n: int = N_STATES):
    """(q, qd, qdd, qddd) with q within the joint range and qd within Table 1's speed bounds."""
    for _ in range(n):
        q = rng.uniform(-math.pi, math.pi, 2)
        qd = rng.uniform(-1.0, 1.0, 2) * np.array([7.0, 21.0])
        qdd = rng.uniform(-50.0, 50.0, 2)
        qddd = rng.uniform(-500.0, 500.0, 2)
        yield q, qd, qdd, qddd


def _mass_matrix(model: pinocchio.Model, q: np.ndarray) -> np.ndarray:
    """CRBA with the armature, symmetrised from the upper triangle CRBA is defined to fill."""
    upper = np.triu(pinocchio.crba(model, model.createData(), q))
    return upper + np.triu(upper, 1).T


def _eq16_mass_matrix(q2: float) -> np.ndarray:
    m11 = 3.78 + 0.272 * math.cos(q2) + 0.022 * math.sin(q2)
    m12 = 0.08 + 0.136 * math.cos(q2) + 0.011 * math.sin(q2)
    return np.array([[m11, m12], [m12, 0.08]])


def _h(q2: float) -> float:
    """h(q2) = 0.011 cos q2 - 0.136 sin q2 = dM12/dq2 = (1/2) dM11/dq2 [kg m^2]."""
    return 0.011 * math.cos(q2) - 0.136 * math.sin(q2)


# Christoffel symbols of the first kind of eq. (16)'s M(q), by hand.  M depends on q2 only, with
#   dM11/dq2 = -0.272 sin q2 + 0.022 cos q2 = 2h,   dM12/dq2 = h,   dM22/dq2 = 0,
# and c_i = sum_jk G_ijk qd_j qd_k, G_ijk = (1/2)(dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i):
#   G_111 = 0
#   G_112 = G_121 = (1/2)(dM11/dq2 + dM12/dq1 - dM12/dq1) = h
#   G_122 = (1/2)(dM12/dq2 + dM12/dq2 - dM22/dq1) = h
#   G_211 = (1/2)(dM21/dq1 + dM21/dq1 - dM11/dq2) = -h
#   G_212 = G_221 = (1/2)(dM21/dq2 + dM22/dq1 - dM12/dq2) = 0
#   G_222 = 0
# so c1 = h (2 qd1 qd2 + qd2^2) and c2 = -h qd1^2.
#
# The printed eq. (16) has h (2 qd2 qd1 + qd1^2) in Gamma_1 and +h qd1^2 in Gamma_2.  That is
# inconsistent with its own M(q): a rigid body's velocity terms are fixed by M(q) (they are the
# Christoffel terms above), and they must satisfy the power balance qd^T (c - (1/2) dM/dt qd) = 0
# (kinetic energy changes only by the work of the joint torques).  The printed terms fail it; the
# URDF, being a rigid body, cannot give them.  emtraj follows the URDF, i.e. the consistent terms.
def _coriolis_by_hand(q2: float, qd: np.ndarray) -> np.ndarray:
    h = _h(q2)
    return np.array([h * (2 * qd[0] * qd[1] + qd[1] ** 2), -h * qd[0] ** 2])


def _coriolis_as_printed(q2: float, qd: np.ndarray) -> np.ndarray:
    h = _h(q2)
    return np.array([h * (2 * qd[1] * qd[0] + qd[0] ** 2), h * qd[0] ** 2])


def _coriolis_by_finite_differences(model: pinocchio.Model, q, qd) -> np.ndarray:
    """c_i = sum_jk (dM_ij/dq_k - (1/2) dM_jk/dq_i) qd_j qd_k, dM/dq_k by central differences."""
    n = len(q)
    dM = np.empty((n, n, n))  # dM[:, :, k] = dM/dq_k
    for k in range(n):
        step = np.zeros(n)
        step[k] = FD_STEP
        ahead, behind = _mass_matrix(model, q + step), _mass_matrix(model, q - step)
        dM[:, :, k] = (ahead - behind) / (2 * FD_STEP)
    return np.einsum("ijk,j,k->i", dM, qd, qd) - 0.5 * np.einsum("jki,j,k->i", dM, qd, qd)


def _rigid_body_torque(model, q, qd, qdd) -> np.ndarray:
    return np.asarray(pinocchio.rnea(model, model.createData(), q, qd, qdd))


# -- eq. (16): inertia, friction, velocity terms, gravity --------------------------------------


def test_mass_matrix_is_eq16(scara):
    model = scara.model
    assert np.array_equal(model.armature, np.zeros(2)), f"scara: armature {model.armature} != 0"
    rng = _rng(1)
    for q1, q2 in rng.uniform(-math.pi, math.pi, (N_STATES, 2)):
        mass = _mass_matrix(model, np.array([q1, q2]))
        expected = _eq16_mass_matrix(q2)
        np.testing.assert_allclose(
            mass, expected, rtol=0, atol=MASS_MATRIX_ATOL,
            err_msg=f"scara: M(q) at q = ({q1}, {q2}) is not eq. (16)",
        )
        # q1 must not matter: the same q2 with another q1 gives the same matrix.
        other = _mass_matrix(model, np.array([q1 + 1.234, q2]))
        np.testing.assert_allclose(
            other, mass, rtol=0, atol=MASS_MATRIX_ATOL,
            err_msg=f"scara: M(q) depends on q1 at q2 = {q2}",
        )


def test_friction_is_eq16(scara):
    assert scara.coulomb_friction.tolist() == [0.62, 0.17], f"scara: F_c {scara.coulomb_friction}"
    assert scara.viscous_friction.tolist() == [0.07, 0.013], f"scara: F_v {scara.viscous_friction}"
    # The default (exact) friction model is eq. (16)'s F_c sign(qd) + F_v qd.
    for q, qd, qdd, _ in _random_states(_rng(2)):
        friction = scara.joint_torque(q, qd, qdd) - _rigid_body_torque(scara.model, q, qd, qdd)
        expected = np.array([
            0.07 * qd[0] + 0.62 * np.sign(qd[0]),
            0.013 * qd[1] + 0.17 * np.sign(qd[1]),
        ])
        np.testing.assert_allclose(
            friction, expected, rtol=0, atol=TORQUE_ATOL,
            err_msg=f"scara: friction torque at qd = {qd} is not eq. (16)",
        )


def test_gravity_is_zero(scara):
    """Both axes are vertical: G(q) = 0 (the paper: 'Here, gravity is null')."""
    for q in _rng(3).uniform(-math.pi, math.pi, (10, 2)):
        gravity = pinocchio.computeGeneralizedGravity(scara.model, scara.model.createData(), q)
        np.testing.assert_allclose(gravity, 0.0, atol=TORQUE_ATOL, err_msg=f"scara: G({q})")
        np.testing.assert_allclose(
            scara.gravity_torque(q), 0.0, atol=TORQUE_ATOL, err_msg=f"scara: gravity_torque({q})"
        )


def test_velocity_terms_are_the_christoffel_terms_of_eq16_inertia(scara):
    model = scara.model
    for q, qd, _, _ in _random_states(_rng(4)):
        rnea = _rigid_body_torque(model, q, qd, np.zeros(2))
        np.testing.assert_allclose(
            rnea, _coriolis_by_hand(q[1], qd), rtol=0, atol=TORQUE_ATOL,
            err_msg=f"scara: RNEA(q={q}, qd={qd}, 0) is not the hand-derived Christoffel terms",
        )
        np.testing.assert_allclose(
            _coriolis_by_finite_differences(model, q, qd), rnea, rtol=0, atol=CORIOLIS_FD_ATOL,
            err_msg=f"scara: RNEA(q={q}, qd={qd}, 0) is not the finite-difference c(q, qd)",
        )


def test_printed_eq16_velocity_terms_are_not_what_the_urdf_gives(scara):
    q = np.array([0.3, 0.8])
    qd = np.array([2.0, -5.0])  # qd1^2 != qd2^2 and h(0.8) != 0: the two versions differ
    rnea = _rigid_body_torque(scara.model, q, qd, np.zeros(2))
    printed = _coriolis_as_printed(q[1], qd)
    assert np.all(np.abs(rnea - printed) > PRINTED_DIFFERENCE_MIN), (
        f"scara: URDF velocity terms {rnea} match the printed eq. (16) {printed}"
    )
    # Why the printed ones cannot come from a rigid body: they break qd^T (c - dM/dt qd / 2) = 0.
    mass_rate = np.array([[2.0, 1.0], [1.0, 0.0]]) * _h(q[1]) * qd[1]  # dM/dt = dM/dq2 * qd2
    half_power = 0.5 * qd @ mass_rate @ qd
    assert abs(qd @ rnea - half_power) < TORQUE_ATOL * 100, (
        f"scara: URDF terms violate the power balance: {qd @ rnea} != {half_power}"
    )
    assert abs(qd @ printed - half_power) > PRINTED_DIFFERENCE_MIN, (
        f"scara: printed terms satisfy the power balance: {qd @ printed} == {half_power}"
    )


# -- eq. (17) and Table 1 ----------------------------------------------------------------------


def test_motor_equations_are_eq17(scara):
    params = scara.motor_parameters
    for q, qd, qdd, qddd in _random_states(_rng(5)):
        tau, tau_rate = (np.asarray(x).ravel() for x in scara.joint_torque_rate_function(
            q, qd, qdd, qddd))
        current = motor_current(params, tau)
        current_rate = motor_current_rate(params, tau_rate)
        voltage = motor_voltage(params, current, current_rate, qd)
        case = f"scara: q={q}, qd={qd}, qdd={qdd}, qddd={qddd}"
        np.testing.assert_allclose(
            current, tau / np.array([1.447, 1.135]), rtol=ELECTRICAL_RTOL,
            err_msg=f"{case}: I != Gamma / K",
        )
        np.testing.assert_allclose(
            current_rate, tau_rate / np.array([1.447, 1.135]), rtol=ELECTRICAL_RTOL,
            err_msg=f"{case}: dI/dt != (dGamma/dt) / K",
        )
        np.testing.assert_array_equal(motor_speed(params, qd), qd, err_msg=f"{case}: direct drive")
        expected = np.array([
            0.002 * current_rate[0] + 1.63 * current[0] + 1.447 * qd[0],
            0.006 * current_rate[1] + 2.8 * current[1] + 1.135 * qd[1],
        ])
        np.testing.assert_allclose(
            voltage, expected, rtol=ELECTRICAL_RTOL, atol=1e-12, err_msg=f"{case}: U != eq. (17)"
        )


def test_table1_bounds(scara):
    params = scara.motor_parameters
    expected = {
        "current_limit": [11.84, 6.12],
        "voltage_limit": [40.0, 17.18],
        "current_rate_limit": [1e4, 1e4],
        "continuous_current": [12.6, 9.4],
        "max_motor_speed": [7.0, 21.0],
        "gear_ratio": [1.0, 1.0],
    }
    for name, value in expected.items():
        assert getattr(params, name).tolist() == value, f"scara: Table 1 {name}"
    assert scara.lower.tolist() == [-math.pi, -math.pi], f"scara: lower {scara.lower}"
    assert scara.upper.tolist() == [math.pi, math.pi], f"scara: upper {scara.upper}"
    assert scara.velocity_limit.tolist() == [7.0, 21.0], "scara: URDF velocity limits"
    assert scara.joint_kinds == ("revolute", "revolute"), f"scara: kinds {scara.joint_kinds}"


def test_urdf_inertia_tensors_are_physical(scara):
    root = ET.parse(scara.urdf_path).getroot()
    checked = []
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        name = link.get("name")
        mass = float(inertial.find("mass").get("value"))
        i = {k: float(v) for k, v in inertial.find("inertia").attrib.items()}
        tensor = np.array([
            [i["ixx"], i["ixy"], i["ixz"]],
            [i["ixy"], i["iyy"], i["iyz"]],
            [i["ixz"], i["iyz"], i["izz"]],
        ])
        principal = np.linalg.eigvalsh(tensor)
        assert mass > 0, f"scara: link {name}: mass {mass}"
        assert np.all(principal > 0), f"scara: link {name}: inertia not positive definite"
        a, b, c = principal
        assert a + b >= c and b + c >= a and a + c >= b, (
            f"scara: link {name}: principal moments {principal} break the triangle inequality"
        )
        checked.append(name)
    assert checked == ["base_link", "link1", "link2"], f"scara: links with inertia {checked}"


# -- dI/dt ---------------------------------------------------------------------------------------

# Time step of the central difference of Gamma(t): truncation ~ TIME_STEP^2/6 * d3Gamma/dt3, which
# the tanh(qd/eps) friction makes large where a velocity reverses (~F_c (qdd/eps)^3 ~ 4e6 N m/s^3
# on this trajectory): ~6e-7 N m/s measured; rounding ~ eps_machine * 10 N m / TIME_STEP ~ 2e-9.
# A wrong derivative (a missing M(q) qddd or dM/dt qdd term) is off by 1 to 100 N m/s.
TIME_STEP = 1e-6
TORQUE_RATE_ATOL = 1e-5  # N m/s, against rates up to ~70 N m/s


def _trajectory(t: float):
    """q(t) = A sin(w t + phi) + c t^3 and its first three derivatives; velocities reverse."""
    amplitude, omega, phase = np.array([1.2, 0.9]), np.array([2.0, 3.5]), np.array([0.3, -1.0])
    cubic = np.array([0.05, -0.08])
    s, c = np.sin(omega * t + phase), np.cos(omega * t + phase)
    q = amplitude * s + cubic * t**3
    qd = amplitude * omega * c + 3 * cubic * t**2
    qdd = -amplitude * omega**2 * s + 6 * cubic * t
    qddd = -amplitude * omega**3 * c + 6 * cubic
    return q, qd, qdd, qddd


def test_torque_rate_is_the_time_derivative_of_torque(scara):
    # the smooth friction model: its dGamma/dt includes the tanh term (the exact model's flips
    # are excluded from the rate, tests/test_friction.py)
    scara = scara.with_friction_smoothing(0.05)
    params = scara.motor_parameters
    largest = 0.0
    for t in np.linspace(0.0, 3.0, 301):
        _, rate = scara.joint_torque_rate_function(*_trajectory(t))
        rate = np.asarray(rate).ravel()
        ahead = scara.joint_torque(*_trajectory(t + TIME_STEP)[:3])
        behind = scara.joint_torque(*_trajectory(t - TIME_STEP)[:3])
        finite_difference = (ahead - behind) / (2 * TIME_STEP)
        np.testing.assert_allclose(
            rate, finite_difference, rtol=0, atol=TORQUE_RATE_ATOL,
            err_msg=f"scara: dGamma/dt at t = {t} s is not the time derivative of Gamma",
        )
        np.testing.assert_allclose(
            motor_current_rate(params, rate), finite_difference / params.torque_constant,
            rtol=0, atol=TORQUE_RATE_ATOL, err_msg=f"scara: dI/dt at t = {t} s",
        )
        largest = max(largest, float(np.max(np.abs(rate))))
    # The trajectory must exercise the friction's steep part (qd through zero) and real dynamics.
    assert largest > 10.0, f"scara: the test trajectory is too gentle (max |dGamma/dt| {largest})"


@pytest.mark.parametrize("epsilon", [0.01, 0.2])
def test_friction_smoothing_is_used(scara, epsilon):
    robot = scara.with_friction_smoothing(epsilon)
    qd = np.array([epsilon, -2 * epsilon])
    friction = robot.joint_torque(np.zeros(2), qd, np.zeros(2)) - _rigid_body_torque(
        robot.model, np.zeros(2), qd, np.zeros(2))
    expected = np.array([
        0.07 * qd[0] + 0.62 * math.tanh(1.0), 0.013 * qd[1] - 0.17 * math.tanh(2.0)
    ])
    np.testing.assert_allclose(
        friction, expected, rtol=0, atol=TORQUE_ATOL, err_msg=f"scara: eps = {epsilon}"
    )
