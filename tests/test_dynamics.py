"""emtraj.model.dynamics: the CasADi transcription of Pinocchio's RNEA against Pinocchio itself."""

from __future__ import annotations

import functools
import pathlib
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio
import pytest
from robots_erd import erd_urdf

from emtraj.errors import UnsupportedJointError
from emtraj.model.dynamics import (
    angles_to_configuration,
    configuration_from_angles,
    rnea_derivatives_function,
    rnea_function,
)

MIXED_URDF = pathlib.Path(__file__).parent / "data" / "mixed_joints.urdf"

# Both sides evaluate the same recursion in double precision, in different operation orders, so
# they differ by rounding only: a few eps times the size of the largest term (measured below 3e-15
# relative on every robot here).  1e-9 leaves six orders of magnitude for that, yet any modelling
# error -- a wrong axis sign, a transposed rotation, an inertia about the wrong point, a missing
# armature or gravity term -- shows at 1e-3 relative or more.
RNEA_RTOL = 1e-9
# Jacobians: CasADi differentiates the expression exactly (algorithmic differentiation) and
# Pinocchio evaluates its analytic derivative recursion; again rounding only, a little more of it.
JACOBIAN_RTOL = 1e-8

# Every fixed-base arm example-robot-data 6.0.0 ships whose URDF Pinocchio parses (ur3.urdf does
# not: its <robot> has no name).  baxter is a fixed-base two-armed tree.
ERD_ARMS = [
    "ur3_robot.urdf",
    "ur3_joint_limited_robot.urdf",
    "ur3_gripper.urdf",
    "ur5_robot.urdf",
    "ur5_joint_limited_robot.urdf",
    "ur5_gripper.urdf",
    "ur10_robot.urdf",
    "ur10_joint_limited_robot.urdf",
    "panda.urdf",
    "panda_collision.urdf",
    "double_pendulum.urdf",
    "double_pendulum_continuous.urdf",
    "double_pendulum_simple.urdf",
    "kinova.urdf",
    "z1.urdf",
    "xarm7.urdf",
    "so100.urdf",
    "so101.urdf",
    "talos_left_arm.urdf",
    "finger_edu.urdf",
    "TwoDofs.urdf",
    "baxter.urdf",
]
ALL_ROBOTS = [*ERD_ARMS, "mixed_joints.urdf"]


def _robot_id(filename: str) -> str:
    return filename.removesuffix(".urdf")


def _urdf_path(filename: str) -> pathlib.Path:
    return MIXED_URDF if filename == MIXED_URDF.name else erd_urdf(filename)


@dataclass
class Robot:
    """A parsed model with a random nonzero armature, and the CasADi functions built over it."""

    name: str
    model: pinocchio.Model
    rnea: ca.Function

    @functools.cached_property
    def derivatives(self) -> ca.Function:
        return rnea_derivatives_function(self.model)


def _seed(filename: str) -> int:
    """A seed that depends on the robot but not on Python's per-process string hashing."""
    return sum((k + 1) * ord(ch) for k, ch in enumerate(filename))


@functools.cache
def _robot(filename: str) -> Robot:
    """Built once per robot for the whole module (the CasADi build is the slow part)."""
    model = pinocchio.buildModelFromUrdf(str(_urdf_path(filename)))
    rng = np.random.default_rng(_seed(filename))
    model.armature = rng.uniform(0.01, 0.5, model.nv)
    return Robot(filename, model, rnea_function(model))


def _random_angles(model: pinocchio.Model, rng: np.random.Generator) -> np.ndarray:
    """theta [nv] within the position limits; within +-pi for continuous joints (nq = 2) and for
    joints without finite limits."""
    theta = np.empty(model.nv)
    for jmodel in model.joints[1:]:
        lo, hi = -np.pi, np.pi
        if jmodel.nq == 1:
            lower = model.lowerPositionLimit[jmodel.idx_q]
            upper = model.upperPositionLimit[jmodel.idx_q]
            if np.isfinite(lower) and np.isfinite(upper) and lower < upper:
                lo, hi = lower, upper
        theta[jmodel.idx_v] = rng.uniform(lo, hi)
    return theta


def _random_states(model, seed, count):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        theta = _random_angles(model, rng)
        yield theta, rng.standard_normal(model.nv), rng.standard_normal(model.nv)


def _relative_error(x, reference) -> float:
    return float(np.linalg.norm(x - reference) / max(1.0, np.linalg.norm(reference)))


# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("filename", ALL_ROBOTS, ids=_robot_id)
def test_rnea_matches_pinocchio(filename):
    robot = _robot(filename)
    model = robot.model
    assert np.all(model.armature > 0.0)
    data = model.createData()
    worst = 0.0
    for theta, v, a in _random_states(model, _seed(filename), 60):
        q = configuration_from_angles(model, theta)
        tau_pin = pinocchio.rnea(model, data, q, v, a)
        tau = np.asarray(robot.rnea(q, v, a)).ravel()
        worst = max(worst, _relative_error(tau, tau_pin))
    print(f"{_robot_id(filename)}: worst relative error {worst:.2e}")
    assert worst <= RNEA_RTOL


@pytest.mark.parametrize("filename", ALL_ROBOTS, ids=_robot_id)
def test_gravity_matches_pinocchio(filename):
    robot = _robot(filename)
    model = robot.model
    data = model.createData()
    zero = np.zeros(model.nv)
    for theta, _, _ in _random_states(model, _seed(filename) + 1, 10):
        q = configuration_from_angles(model, theta)
        gravity = pinocchio.computeGeneralizedGravity(model, data, q)
        tau = np.asarray(robot.rnea(q, zero, zero)).ravel()
        assert _relative_error(tau, gravity) <= RNEA_RTOL


@pytest.mark.parametrize(
    "filename", ["ur5_robot.urdf", "panda.urdf", "mixed_joints.urdf", "kinova.urdf"], ids=_robot_id
)
def test_jacobians_match_pinocchio_derivatives(filename):
    robot = _robot(filename)
    model = robot.model
    data = model.createData()
    for theta, v, a in _random_states(model, _seed(filename) + 2, 10):
        q = configuration_from_angles(model, theta)
        # dtau_dq is in the tangent space; for the supported joints, continuous ones included, a
        # tangent step of the joint is a step of its angle theta.
        pin_dq, pin_dv, pin_da = (
            np.array(m) for m in pinocchio.computeRNEADerivatives(model, data, q, v, a)
        )
        d_theta, d_v, d_a = (np.array(m) for m in robot.derivatives(theta, v, a))
        assert _relative_error(d_theta, pin_dq) <= JACOBIAN_RTOL
        assert _relative_error(d_v, pin_dv) <= JACOBIAN_RTOL
        assert _relative_error(d_a, pin_da) <= JACOBIAN_RTOL


def test_mixed_urdf_exercises_every_supported_joint_type():
    """The hand-written URDF is what the other tests claim it is, as Pinocchio parses it."""
    model = _robot("mixed_joints.urdf").model
    types = {model.names[i]: model.joints[i].shortname() for i in range(1, model.njoints)}
    assert types == {
        "rail": "JointModelPX",
        "turntable": "JointModelRUBZ",
        "shoulder": "JointModelRevoluteUnaligned",
        "finger": "JointModelRY",
        "telescope": "JointModelPrismaticUnaligned",
        "wrist": "JointModelRevoluteUnaligned",
        "spinner": "JointModelRevoluteUnboundedUnaligned",
        "lift": "JointModelPZ",
        "roll": "JointModelRX",
    }
    parents = list(model.parents[1:])
    assert any(parents.count(p) > 1 for p in set(parents) if p > 0), "no branch"
    assert (model.nq, model.nv) == (11, 9)
    assert np.any(model.friction > 0) and np.any(model.damping > 0)


@pytest.mark.parametrize(
    "filename",
    ["double_pendulum_continuous.urdf", "kinova.urdf", "mixed_joints.urdf"],
    ids=_robot_id,
)
def test_configuration_map(filename):
    model = _robot(filename).model
    configuration = angles_to_configuration(model)
    assert configuration.name() == "configuration"
    rng = np.random.default_rng(7)
    for _ in range(5):
        theta = _random_angles(model, rng)
        q = configuration_from_angles(model, theta)
        assert q.shape == (model.nq,)
        np.testing.assert_allclose(np.asarray(configuration(theta)).ravel(), q, rtol=0, atol=1e-15)
        # A valid Pinocchio configuration: unit (cos, sin) pairs, theta recovered by the difference
        # from the neutral configuration.
        np.testing.assert_allclose(pinocchio.normalize(model, q), q, atol=1e-15)
        np.testing.assert_allclose(
            pinocchio.difference(model, pinocchio.neutral(model), q), theta, atol=1e-12
        )


def test_function_signatures():
    robot = _robot("mixed_joints.urdf")
    model = robot.model
    assert robot.rnea.name() == "rnea"
    assert robot.rnea.name_in() == ["q", "v", "a"] and robot.rnea.name_out() == ["tau"]
    assert [robot.rnea.size1_in(k) for k in range(3)] == [model.nq, model.nv, model.nv]
    assert robot.rnea.size1_out(0) == model.nv
    derivatives = robot.derivatives
    assert derivatives.name() == "rnea_derivatives"
    assert derivatives.name_out() == ["dtau_dtheta", "dtau_dv", "dtau_da"]
    assert all(derivatives.size_out(k) == (model.nv, model.nv) for k in range(3))


# --------------------------------------------------------------------------------------------------
# Unsupported joints


def _assert_refused(model: pinocchio.Model, joint: str, joint_type: str) -> None:
    for build in (rnea_function, angles_to_configuration, rnea_derivatives_function):
        with pytest.raises(UnsupportedJointError) as excinfo:
            build(model)
        assert excinfo.value.joint == joint
        assert excinfo.value.joint_type == joint_type
        assert f"'{joint}'" in str(excinfo.value)
    with pytest.raises(UnsupportedJointError):
        configuration_from_angles(model, np.zeros(model.nv))


def test_free_flyer_is_refused():
    model = pinocchio.buildModelFromUrdf(
        str(erd_urdf("ur5_robot.urdf")), pinocchio.JointModelFreeFlyer()
    )
    _assert_refused(model, "root_joint", "JointModelFreeFlyer")


def test_spherical_joint_is_refused():
    model = pinocchio.Model()
    joint = model.addJoint(0, pinocchio.JointModelRZ(), pinocchio.SE3.Identity(), "base_yaw")
    model.appendBodyToJoint(joint, pinocchio.Inertia.Random(), pinocchio.SE3.Identity())
    placement = pinocchio.SE3(np.eye(3), np.array([0.0, 0.0, 0.3]))
    joint = model.addJoint(joint, pinocchio.JointModelSpherical(), placement, "ball")
    model.appendBodyToJoint(joint, pinocchio.Inertia.Random(), pinocchio.SE3.Identity())
    _assert_refused(model, "ball", "JointModelSpherical")


def test_planar_urdf_joint_is_refused():
    urdf = MIXED_URDF.read_text().replace(
        '<joint name="roll" type="revolute">', '<joint name="roll" type="planar">'
    )
    model = pinocchio.buildModelFromXML(urdf)
    _assert_refused(model, "roll", "JointModelPlanar")
