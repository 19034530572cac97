"""Inverse dynamics of a fixed-base robot, as a CasADi expression.

``pip install pin`` ships no ``pinocchio.casadi``, so this module transcribes Pinocchio's
recursive Newton-Euler algorithm (RNEA) into CasADi SX over the :class:`pinocchio.Model` that
Pinocchio parsed from the URDF.  Every constant (joint placements, joint axes, inertias, armature,
gravity) is read from the model when the function is built and baked into the expression; change
the model and build again.

Conventions are Pinocchio's, so that the result can be checked against :func:`pinocchio.rnea`:

* A spatial motion vector is ``(v, w)``: linear velocity (m/s) of the point at the frame origin,
  then angular velocity (rad/s); a spatial acceleration has units m/s^2 and rad/s^2.  A spatial
  force is ``(f, n)``: force (N), then moment about the frame origin (N m).  Every 3-vector is a
  CasADi SX 3x1.
* An SE3 placement ``aMb = (R, p)`` maps coordinates in frame ``b`` to frame ``a``:
  ``x_a = R x_b + p`` (R a rotation matrix, p in m).
* Body ``i`` is the set of links rigidly attached after joint ``i`` (Pinocchio merges links joined
  by fixed URDF joints); its velocity, acceleration, inertia and force are expressed in the frame of
  joint ``i``.  ``model.jointPlacements[i]`` is the placement of joint ``i`` in its parent joint's
  frame at zero joint motion.

Supported joints have one degree of freedom: revolute about a coordinate axis (RX, RY, RZ) or any
unit axis (RevoluteUnaligned), the same unbounded -- URDF ``continuous`` -- with configuration
``(cos theta, sin theta)`` (RUBX, RUBY, RUBZ, RevoluteUnboundedUnaligned), and prismatic along a
coordinate axis (PX, PY, PZ) or any unit axis (PrismaticUnaligned).  A URDF ``<mimic>`` joint,
which Pinocchio builds as a JointModelMimic (``buildModelFromUrdf(path, mimic=True)``), follows its
leader: with multiplier m and offset o its configuration is m q_leader + o, its velocity m v_leader
and its acceleration m a_leader; it has no entry of its own in q, v or tau, and m times its axis
force or torque adds to the leader's tau (so tau is the generalized force conjugate to the
leader's coordinate).  The leader must be a bounded one-degree-of-freedom joint.  Anything else
raises :class:`emtraj.errors.UnsupportedJointError`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import pinocchio

from ..errors import UnsupportedJointError

__all__ = [
    "angles_to_configuration",
    "configuration_from_angles",
    "rnea_derivatives_function",
    "rnea_function",
]

# Entries of a constant rotation matrix or translation with a magnitude below this are set to
# exactly zero before they enter the expression.  URDF ``rpy`` angles of pi/2 leave entries such as
# 2.2e-16 in Pinocchio's placements; zeroing them changes tau by about 1e-16 relative and lets
# CasADi drop the multiplications by them (a smaller expression for arms built of right angles).
_SNAP = 1e-14

_MIMIC = "JointModelMimic"

# Joint shortname -> (kind, unbounded, axis or None when the axis is read from the joint).
_JOINT_TYPES: dict[str, tuple[str, bool, tuple[float, float, float] | None]] = {
    "JointModelRX": ("revolute", False, (1.0, 0.0, 0.0)),
    "JointModelRY": ("revolute", False, (0.0, 1.0, 0.0)),
    "JointModelRZ": ("revolute", False, (0.0, 0.0, 1.0)),
    "JointModelRevoluteUnaligned": ("revolute", False, None),
    "JointModelRUBX": ("revolute", True, (1.0, 0.0, 0.0)),
    "JointModelRUBY": ("revolute", True, (0.0, 1.0, 0.0)),
    "JointModelRUBZ": ("revolute", True, (0.0, 0.0, 1.0)),
    "JointModelRevoluteUnboundedUnaligned": ("revolute", True, None),
    "JointModelPX": ("prismatic", False, (1.0, 0.0, 0.0)),
    "JointModelPY": ("prismatic", False, (0.0, 1.0, 0.0)),
    "JointModelPZ": ("prismatic", False, (0.0, 0.0, 1.0)),
    "JointModelPrismaticUnaligned": ("prismatic", False, None),
}


@dataclass(frozen=True)
class _Joint:
    """One supported joint of the model with the body after it, all as plain numbers."""

    name: str
    parent: int  #: Pinocchio index of the parent joint (0: the fixed base)
    kind: str  #: "revolute" or "prismatic"
    unbounded: bool  #: True when the configuration is (cos theta, sin theta), nq = 2
    axis: np.ndarray  #: unit joint axis in the joint frame, (3,)
    idx_q: int
    idx_v: int
    rotation: np.ndarray  #: R of jointPlacements[i], (3, 3)
    translation: np.ndarray  #: p of jointPlacements[i], m, (3,)
    mass: float  #: kg
    com: np.ndarray  #: centre of mass in the joint frame, m, (3,)
    inertia: np.ndarray  #: rotational inertia about the centre of mass, kg m^2, (3, 3)
    armature: float  #: reflected rotor inertia, kg m^2 (revolute) or kg (prismatic)
    scaling: float = 1.0  #: mimic multiplier m: the joint moves m q_leader + offset
    offset: float = 0.0  #: mimic offset o [rad or m]; 0 for a joint that is not a mimic
    mimic: bool = False  #: True for a JointModelMimic (idx_q, idx_v are the leader's)


def _snap(x: np.ndarray) -> np.ndarray:
    x = np.array(x, dtype=float)
    x[np.abs(x) < _SNAP] = 0.0
    return x


def _joint_axis(jmodel) -> np.ndarray:
    """The axis of an unaligned joint: ``jmodel.axis`` where the binding has it (RevoluteUnaligned,
    PrismaticUnaligned); pinocchio 4.1 does not expose it on RevoluteUnboundedUnaligned, where it is
    read from the constant motion subspace S = (0, axis) instead.
    """
    inner = jmodel.extract()
    if hasattr(inner, "axis"):
        return np.array(inner.axis, dtype=float).reshape(3)
    jdata = jmodel.createData()
    q0 = np.zeros(jmodel.nq)
    q0[0] = 1.0  # (cos 0, sin 0) for unbounded joints
    jmodel.calc(jdata, q0)
    s = np.array(jdata.S, dtype=float).reshape(6)
    return s[3:] if np.linalg.norm(s[3:]) > 0.0 else s[:3]


def _joints(model: pinocchio.Model) -> list[_Joint]:
    """The joints of ``model`` in Pinocchio's order (parents first), index i-1 for joint i.

    Raises UnsupportedJointError on the first joint that is not one of the supported types (mimic
    joints included: a JointModelMimic has no degree of freedom of its own).
    """
    joints = []
    for i in range(1, model.njoints):
        jmodel = model.joints[i]
        shortname = jmodel.shortname()
        name = model.names[i]
        scaling, offset, mimic = 1.0, 0.0, shortname == _MIMIC
        if mimic:
            kind, axis, scaling, offset = _mimic_motion(model, i)
            unbounded = False
        elif shortname in _JOINT_TYPES:
            kind, unbounded, fixed_axis = _JOINT_TYPES[shortname]
            axis = _joint_axis(jmodel) if fixed_axis is None else np.array(fixed_axis)
        else:
            raise UnsupportedJointError(name, shortname)
        placement = model.jointPlacements[i]
        inertia = model.inertias[i]
        joints.append(
            _Joint(
                name=name,
                parent=int(model.parents[i]),
                kind=kind,
                unbounded=unbounded,
                axis=_snap(axis),
                idx_q=int(jmodel.idx_q),
                idx_v=int(jmodel.idx_v),
                rotation=_snap(placement.rotation),
                translation=_snap(placement.translation),
                mass=float(inertia.mass),
                com=np.array(inertia.lever, dtype=float),
                inertia=np.array(inertia.inertia, dtype=float),
                # a mimic joint's idx_v is its leader's: the armature is the leader's alone
                armature=0.0 if mimic else float(model.armature[jmodel.idx_v]),
                scaling=scaling,
                offset=offset,
                mimic=mimic,
            )
        )
    return joints


def _mimic_motion(model: pinocchio.Model, i: int) -> tuple[str, np.ndarray, float, float]:
    """(kind, unit axis, multiplier, offset) of the mimic joint ``i``.

    Pinocchio 4.1 does not expose the wrapped joint model; its motion subspace is that of the
    wrapped joint times the multiplier, S = m (0, axis) for a revolute and m (axis, 0) for a
    prismatic joint, so the axis is read from S at the leader's neutral configuration.
    """
    jmodel = model.joints[i]
    inner = jmodel.extract()
    scaling, offset = float(inner.scaling), float(inner.offset)
    leader = next(
        (int(model.mimicked_joints[k]) for k in range(len(model.mimicking_joints))
         if int(model.mimicking_joints[k]) == i), None,
    )
    if leader is None or model.joints[leader].nq != 1 or scaling == 0.0:
        raise UnsupportedJointError(
            model.names[i], "JointModelMimic of a joint that is not one bounded revolute or "
            "prismatic degree of freedom",
        )
    jdata = jmodel.createData()
    jmodel.calc(jdata, pinocchio.neutral(model))
    s = np.array(jdata.S, dtype=float).reshape(6) / scaling
    if np.linalg.norm(s[3:]) > 0.0:
        return "revolute", s[3:], scaling, offset
    return "prismatic", s[:3], scaling, offset


# --------------------------------------------------------------------------------------------------
# Spatial algebra on 3-vectors (SX 3x1).  R may be a numeric (3, 3) array or an SX 3x3.


def _rot(R, x: ca.SX) -> ca.SX:
    """R x."""
    return ca.mtimes(ca.DM(R) if isinstance(R, np.ndarray) else R, x)


def _rot_t(R, x: ca.SX) -> ca.SX:
    """R^T x."""
    return ca.mtimes((ca.DM(R) if isinstance(R, np.ndarray) else R).T, x)


def _motion_act_inv(R: Any, p: Any, v: Any, w: Any) -> tuple[Any, Any]:
    """Motion (v, w) in frame a -> frame b, for aMb = (R, p): w_b = R^T w, v_b = R^T (v - p x w).
    ``p`` None means no translation.
    """
    if p is not None:
        v = v - ca.cross(ca.DM(p) if isinstance(p, np.ndarray) else p, w)
    return _rot_t(R, v), _rot_t(R, w)


def _force_act(R: Any, p: Any, f: Any, n: Any) -> tuple[Any, Any]:
    """Force (f, n) in frame b -> frame a, for aMb = (R, p): f_a = R f, n_a = R n + p x f_a.
    ``p`` None means no translation.
    """
    f_a = _rot(R, f)
    n_a = _rot(R, n)
    if p is not None:
        n_a = n_a + ca.cross(ca.DM(p) if isinstance(p, np.ndarray) else p, f_a)
    return f_a, n_a


def _body_force(joint: _Joint, v, w, a, alpha) -> tuple[ca.SX, ca.SX]:
    """Net spatial force (f in N, n in N m about the joint-frame origin) on the body moving with
    spatial velocity (v, w) and spatial acceleration (a, alpha): Newton and Euler at the centre of
    mass c, f = m a_c, n = Ic alpha + w x (Ic w) + c x f, with the classical acceleration of the
    centre of mass a_c = a + w x v + alpha x c + w x (w x c) (m/s^2).

    This equals Featherstone's I a + v x* (I v) with the spatial inertia I, in fewer operations.
    """
    c = ca.DM(joint.com)
    Ic = ca.DM(joint.inertia)
    a_c = a + ca.cross(w, v) + ca.cross(alpha, c) + ca.cross(w, ca.cross(w, c))
    f = joint.mass * a_c
    n = ca.mtimes(Ic, alpha) + ca.cross(w, ca.mtimes(Ic, w)) + ca.cross(c, f)
    return f, n


def _axis_rotation(axis: np.ndarray, c, s) -> ca.SX:
    """Rotation by the angle with cosine c and sine s about the unit ``axis`` (Rodrigues):
    R = a a^T + c (I - a a^T) + s [a]x.  For a coordinate axis the constant zeros and ones make
    CasADi reduce it to the usual 2x2 block.
    """
    a = axis.reshape(3, 1)
    aat = a @ a.T
    skew = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return ca.DM(aat) + c * ca.DM(np.eye(3) - aat) + s * ca.DM(skew)


# --------------------------------------------------------------------------------------------------


def rnea_function(model: pinocchio.Model) -> ca.Function:
    """Pinocchio's RNEA in CasADi SX.

    Returns the Function 'rnea' with inputs ``q`` [nq] (Pinocchio's configuration vector: rad for
    revolute, m for prismatic, (cos, sin) for continuous joints), ``v`` [nv] (rad/s or m/s),
    ``a`` [nv] (rad/s^2 or m/s^2), and output ``tau`` [nv] (N m or N): the joint torques and
    forces that give acceleration ``a`` at state (q, v), including ``model.armature * a`` and
    ``model.gravity``, not friction or damping.  The model's parameters are baked in when the
    function is built.

    Raises UnsupportedJointError for a joint that is not a one-degree-of-freedom revolute,
    continuous or prismatic joint.
    """
    joints = _joints(model)
    q = ca.SX.sym("q", model.nq)
    v = ca.SX.sym("v", model.nv)
    a = ca.SX.sym("a", model.nv)
    zero = ca.SX.zeros(3, 1)

    # Per body, indexed like Pinocchio's joints (0: the fixed base), all in the body's joint frame:
    #   vel     spatial velocity (v m/s, w rad/s);
    #   acc     spatial acceleration minus gravity (a m/s^2, alpha rad/s^2): the base "accelerates"
    #           at -g, so gravity reaches every body through the recursion (Featherstone's trick,
    #           as in Pinocchio);
    #   motion  the joint's own motion M_J(q) = (R_J, p_J), after its constant placement;
    #   force   spatial force (f N, n N m) the body's joint transmits to it.
    gravity = np.array(model.gravity.linear, dtype=float)
    vel: list[tuple[Any, Any]] = [(zero, zero)]
    acc: list[tuple[Any, Any]] = [(ca.SX(-gravity), zero)]
    motion: list[Any] = [None]
    force: list[Any] = [None]

    # Forward pass, from the base out: velocity and acceleration, then the body's net force.
    for joint in joints:
        axis: Any = ca.DM(joint.axis)
        qd, qdd = joint.scaling * v[joint.idx_v], joint.scaling * a[joint.idx_v]
        q_i: Any = q[joint.idx_q]
        if joint.mimic:
            q_i = joint.scaling * q_i + joint.offset
        # Into the joint's placement frame, through the constant jointPlacements[i]...
        v_i, w_i = _motion_act_inv(joint.rotation, joint.translation, *vel[joint.parent])
        a_i, al_i = _motion_act_inv(joint.rotation, joint.translation, *acc[joint.parent])
        # ...then through the joint's own motion M_J(q); add S qd, S qdd and the bias
        # (v_i, w_i) x S qd.
        if joint.kind == "revolute":  # S = (0, axis)
            if joint.unbounded:
                cos_q, sin_q = q[joint.idx_q], q[joint.idx_q + 1]
            else:
                cos_q, sin_q = ca.cos(q_i), ca.sin(q_i)
            R_J: Any = _axis_rotation(joint.axis, cos_q, sin_q)
            p_J: Any = None
            v_i, w_i = _motion_act_inv(R_J, p_J, v_i, w_i)
            a_i, al_i = _motion_act_inv(R_J, p_J, a_i, al_i)
            w_J = axis * qd
            w_i = w_i + w_J
            a_i = a_i + ca.cross(v_i, w_J)
            al_i = al_i + axis * qdd + ca.cross(w_i, w_J)
        else:  # prismatic, S = (axis, 0)
            R_J, p_J = np.eye(3), axis * q_i
            v_i, w_i = _motion_act_inv(R_J, p_J, v_i, w_i)
            a_i, al_i = _motion_act_inv(R_J, p_J, a_i, al_i)
            v_J = axis * qd
            v_i = v_i + v_J
            a_i = a_i + axis * qdd + ca.cross(w_i, v_J)
        vel.append((v_i, w_i))
        acc.append((a_i, al_i))
        motion.append((R_J, p_J))
        force.append(_body_force(joint, v_i, w_i, a_i, al_i))

    # Backward pass, from the leaves in: joint i carries the force of body i and of every body
    # beyond it; its projection on the joint axis (S^T f) plus the armature's torque is tau_i, and
    # the force passes to the parent body, through M_J(q) and then the constant placement.
    tau: list[Any] = [ca.SX(0.0)] * model.nv
    for i in range(len(joints), 0, -1):
        joint = joints[i - 1]
        f_i, n_i = force[i]
        tau_i: Any = ca.dot(ca.DM(joint.axis), n_i if joint.kind == "revolute" else f_i)
        if joint.armature != 0.0:
            tau_i = tau_i + joint.armature * a[joint.idx_v]
        if joint.mimic:  # the follower's torque acts on the leader's coordinate, times m
            tau[joint.idx_v] = tau[joint.idx_v] + joint.scaling * tau_i
        else:
            tau[joint.idx_v] = tau[joint.idx_v] + tau_i
        if joint.parent > 0:
            rotation, translation = motion[i]
            f_p, n_p = _force_act(rotation, translation, f_i, n_i)
            f_p, n_p = _force_act(joint.rotation, joint.translation, f_p, n_p)
            f_parent, n_parent = force[joint.parent]
            force[joint.parent] = (f_parent + f_p, n_parent + n_p)

    return ca.Function(
        "rnea", [q, v, a], [ca.vertcat(*tau)], ["q", "v", "a"], ["tau"], {"cse": True}
    )


def angles_to_configuration(model: pinocchio.Model) -> ca.Function:
    """Function 'configuration': input ``theta`` [nv], one coordinate per degree of freedom (rad for
    revolute and continuous joints, m for prismatic), output ``q`` [nq], Pinocchio's configuration
    vector.  Continuous joints (nq = 2) map to (cos theta, sin theta); the others are the identity.

    Raises UnsupportedJointError like :func:`rnea_function`.
    """
    joints = _joints(model)
    theta = ca.SX.sym("theta", model.nv)
    q = [ca.SX(0.0)] * model.nq
    for joint in joints:
        if joint.mimic:  # no coordinate of its own
            continue
        t = theta[joint.idx_v]
        if joint.unbounded:
            q[joint.idx_q], q[joint.idx_q + 1] = ca.cos(t), ca.sin(t)
        else:
            q[joint.idx_q] = t
    return ca.Function("configuration", [theta], [ca.vertcat(*q)], ["theta"], ["q"])


def configuration_from_angles(model: pinocchio.Model, theta: np.ndarray) -> np.ndarray:
    """Numeric :func:`angles_to_configuration`: ``theta`` shape (nv,) -> q shape (nq,).

    Raises UnsupportedJointError like :func:`rnea_function`.
    """
    theta = np.asarray(theta, dtype=float).reshape(model.nv)
    q = np.zeros(model.nq)
    for i in range(1, model.njoints):
        jmodel = model.joints[i]
        if jmodel.shortname() == _MIMIC:  # no coordinate of its own
            continue
        if jmodel.shortname() not in _JOINT_TYPES:
            raise UnsupportedJointError(model.names[i], jmodel.shortname())
        t = theta[jmodel.idx_v]
        if jmodel.nq == 2:  # unbounded revolute
            q[jmodel.idx_q], q[jmodel.idx_q + 1] = np.cos(t), np.sin(t)
        else:
            q[jmodel.idx_q] = t
    return q


def rnea_derivatives_function(model: pinocchio.Model) -> ca.Function:
    """Function 'rnea_derivatives': inputs ``theta`` [nv] (joint coordinates as for
    :func:`angles_to_configuration`; equal to q when no joint is continuous), ``v`` [nv],
    ``a`` [nv]; outputs ``dtau_dtheta``, ``dtau_dv``, ``dtau_da``, each [nv x nv], the Jacobians of
    tau(configuration(theta), v, a) (units of tau over units of the coordinate).

    For a continuous joint d/dtheta equals Pinocchio's derivative in the tangent space, so the three
    outputs compare with :func:`pinocchio.computeRNEADerivatives`.
    """
    rnea = rnea_function(model)
    configuration = angles_to_configuration(model)
    theta = ca.SX.sym("theta", model.nv)
    v = ca.SX.sym("v", model.nv)
    a = ca.SX.sym("a", model.nv)
    tau = rnea(configuration(theta), v, a)
    return ca.Function(
        "rnea_derivatives",
        [theta, v, a],
        [ca.jacobian(tau, theta), ca.jacobian(tau, v), ca.jacobian(tau, a)],
        ["theta", "v", "a"],
        ["dtau_dtheta", "dtau_dv", "dtau_da"],
        {"cse": True},
    )
