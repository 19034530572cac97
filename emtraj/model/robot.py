"""A robot ready for planning: Pinocchio's model, the planned joints, their limits and motors.

:func:`load_robot` resolves a source (:mod:`emtraj.model.sources`), reads and checks the URDF
(:mod:`emtraj.model.urdf`) and completes the motor table from its transmissions; :class:`Robot`
holds the result and the CasADi functions of its dynamics (eq. 5) and electro-mechanics (eq. 7).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
import os
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin

from ..errors import MotorTableError, RobotDescriptionError, TaskError
from ..support.parsing import check_number
from ..support.progress import ProgressCallback, report, reporting
from . import dynamics
from .friction import DEFAULT_FRICTION, DEFAULT_SMOOTHING, FrictionModel
from .locking import LockedJoint, MimicJoint, lock_joints, mimic_joints
from .motors import (
    POSITIVE_RANGE,
    Motor,
    MotorParameters,
    MotorTable,
    load_motor_table,
    motor_current,
    motor_current_rate,
    motor_voltage,
)
from .sources import ERD_PREFIX, example_robot_data_urdfs, resolve_source, shipped_robot
from .urdf import build_model, planned_joints, positive_or_inf, read_urdf_xml, urdf_gear_ratios
from .urdf_checks import check_urdf

__all__ = [
    "DEFAULT_FRICTION_SMOOTHING", "ERD_PREFIX", "PLACEHOLDER_REDUCTION", "Robot",
    "example_robot_data_urdfs", "load_robot", "shipped_robot", "urdf_gear_ratios",
]

#: Default width ε [rad/s] of the *smooth* friction model tanh(q̇/ε)
#: (:data:`emtraj.model.friction.DEFAULT_SMOOTHING`); the default model is the exact one
#: (:mod:`emtraj.model.friction`).
DEFAULT_FRICTION_SMOOTHING = DEFAULT_SMOOTHING

#: A ``<mechanicalReduction>`` of exactly 1 is what ROS descriptions carry as a placeholder (the
#: UR and many other URDFs): it fills a missing gear ratio, but a table that gives another ratio
#: is not warned about it.
PLACEHOLDER_REDUCTION = 1.0


@dataclass(frozen=True, eq=False)
class Robot:
    """A robot ready for planning: Pinocchio model, planned joints, limits and motors.

    Every array is in the order of :attr:`joint_names`, one entry per planned degree of freedom
    (continuous joints are planned as angles [rad]).
    """

    name: str
    source: str
    """What the robot was loaded from (folder, URDF path or ``example-robot-data:NAME``)."""
    urdf_path: Path
    model: pin.Model
    """Pinocchio's model, with ``armature`` = J_m·N² of each motor (eq. 5)."""
    joint_names: tuple[str, ...]
    joint_kinds: tuple[str, ...]
    """``"revolute"``, ``"continuous"`` or ``"prismatic"`` per joint."""
    lower: np.ndarray
    """Lower joint position limit q_ [rad or m] (eq. 14a); -inf for continuous joints."""
    upper: np.ndarray
    """Upper joint position limit q̄ [rad or m] (eq. 14a); +inf for continuous joints."""
    velocity_limit: np.ndarray
    """URDF velocity limit [rad/s or m/s]; inf where the URDF gives none."""
    effort_limit: np.ndarray
    """URDF effort limit [N·m or N]; inf where the URDF gives none."""
    coulomb_friction: np.ndarray
    """F_c [N·m] per joint (eq. 2b), from the motor table or else the URDF."""
    viscous_friction: np.ndarray
    """F_v [N·m·s/rad] per joint (eq. 2b), from the motor table or else the URDF."""
    motors: MotorTable | None
    """The motor table, in joint order, or None for a robot loaded without one."""
    friction: FrictionModel = DEFAULT_FRICTION
    """How the Coulomb friction F_c·sign(q̇) of eq. (2b) is treated
    (:mod:`emtraj.model.friction`)."""

    @property
    def friction_smoothing(self) -> float:
        """ε [rad/s] of the smooth friction model tanh(q̇/ε) (used when it is selected)."""
        return self.friction.smoothing
    locked: tuple[LockedJoint, ...] = ()
    """The joints held still (not planned), with their values [rad or m]
    (:mod:`emtraj.model.locking`)."""
    mimics: tuple[MimicJoint, ...] = ()
    """The URDF ``<mimic>`` joints that follow a planned leader (planned with it, as one joint)."""

    @property
    def dof(self) -> int:
        """The number of planned joints."""
        return len(self.joint_names)

    @property
    def motor_parameters(self) -> MotorParameters:
        """The motor data as arrays in joint order; raises if the robot has no motor table."""
        return MotorParameters.from_motors(self.require_motors().motors)

    def require_motors(self) -> MotorTable:
        """The motor table, or MotorTableError when the robot was loaded without one."""
        if self.motors is None:
            raise MotorTableError(
                self.source, None, None,
                "this robot was loaded without a motor table; pass motors= or use a robot folder "
                "with motors.toml",
            )
        return self.motors

    def with_friction_smoothing(self, epsilon: float) -> Robot:
        """The same robot with the smooth friction model: sign(q̇) as tanh(q̇/ε), ε [rad/s] > 0."""
        return self.with_friction(smooth_friction(epsilon))

    def with_friction(self, friction: FrictionModel) -> Robot:
        """The same robot with another friction model (:class:`.friction.FrictionModel`)."""
        if not isinstance(friction, FrictionModel):
            raise TaskError(f"friction must be an emtraj.FrictionModel, got {friction!r}")
        return dataclasses.replace(self, friction=friction)

    def fingerprint(self) -> str:
        """SHA-256 of the URDF and motor table files, to tie saved solutions to their robot."""
        digest = hashlib.sha256(self.urdf_path.read_bytes())
        if self.motors is not None and Path(self.motors.source).is_file():
            digest.update(Path(self.motors.source).read_bytes())
        for lock in self.locked:  # a locked robot is another robot
            digest.update(f"\0lock {lock.joint}={lock.value!r}".encode())
        return digest.hexdigest()

    # -- dynamics -------------------------------------------------------------------------------

    @functools.cached_property
    def rnea(self) -> ca.Function:
        """Pinocchio's RNEA in CasADi, (q [nq], v [nv], a [nv]) -> τ [nv], armature included."""
        return dynamics.rnea_function(self.model)

    @functools.cached_property
    def rigid_torque_function(self) -> ca.Function:
        """Γ_r(q, q̇, q̈) [N·m] = (M(q) + J_m·N²) q̈ + C(q, q̇) + G(q) + F_v·q̇: eq. (5) without the
        Coulomb friction, as a CasADi function of joint angles.
        """
        n = self.dof
        q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
        config = dynamics.angles_to_configuration(self.model)(q)
        tau = self.rnea(config, qd, qdd) + self.viscous_friction * qd
        return ca.Function("rigid_torque", [q, qd, qdd], [tau], ["q", "qd", "qdd"], ["tau"])

    @functools.cached_property
    def rigid_torque_rate_function(self) -> ca.Function:
        """(q, q̇, q̈, q⃛) -> (Γ_r [N·m], dΓ_r/dt [N·m/s]): the Coulomb-free torque with the table's
        rotors (armature) and its rate (forward differentiation). The transcriptions sample
        :attr:`link_torque_rate_function` instead and add rotors and friction from the motor data
        (:func:`emtraj.model.signals.assemble_signals`).
        """
        n = self.dof
        q, qd, qdd, qddd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd", "qddd"))
        tau = self.rigid_torque_function(q, qd, qdd)
        rate = ca.jtimes(tau, ca.vertcat(q, qd, qdd), ca.vertcat(qd, qdd, qddd))
        return ca.Function(
            "rigid_torque_rate", [q, qd, qdd, qddd], [tau, rate],
            ["q", "qd", "qdd", "qddd"], ["tau", "tau_rate"],
        )

    @functools.cached_property
    def link_torque_rate_function(self) -> ca.Function:
        """(q, q̇, q̈, q⃛) -> (Γ_l [N·m], dΓ_l/dt [N·m/s]) with Γ_l = M(q) q̈ + C(q, q̇) + G(q) + F_v·q̇:
        eq. (5) without the rotors' reflected inertia and the Coulomb friction.

        What every transcription samples: the drive part, J_m·N²·q̈ (exactly what Pinocchio's
        armature adds) and its rate J_m·N²·q⃛, is linear in the kinematics and added with the
        motor data (NLP parameters) by :func:`emtraj.model.signals.assemble_signals`, so one NLP
        serves every gear ratio and rotor inertia.
        """
        n = self.dof
        model = pin.Model(self.model)
        for name in self.joint_names:
            model.armature[model.joints[model.getJointId(name)].idx_v] = 0.0
        rnea = dynamics.rnea_function(model)
        q, qd, qdd, qddd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd", "qddd"))
        config = dynamics.angles_to_configuration(model)(q)
        tau = rnea(config, qd, qdd) + self.viscous_friction * qd
        rate = ca.jtimes(tau, ca.vertcat(q, qd, qdd), ca.vertcat(qd, qdd, qddd))
        return ca.Function(
            "link_torque_rate", [q, qd, qdd, qddd], [tau, rate],
            ["q", "qd", "qdd", "qddd"], ["tau", "tau_rate"],
        )

    @functools.cached_property
    def joint_torque_function(self) -> ca.Function:
        """Γ(q, q̇, q̈) [N·m] of eqs. (2c) and (5) with the nominal Coulomb friction.

        Γ = (M(q) + J_m·N²) q̈ + C(q, q̇) + G(q) + F_c·s(q̇) + F_v·q̇, s = sign (0 at rest) under
        the exact model, tanh(q̇/ε) under the smooth one.
        """
        n = self.dof
        q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
        tau = self.rigid_torque_function(q, qd, qdd)
        if self.friction.exact:
            tau += self.coulomb_friction * ca.sign(qd)
        else:
            tau += self.coulomb_friction * ca.tanh(qd / self.friction.smoothing)
        return ca.Function("joint_torque", [q, qd, qdd], [tau], ["q", "qd", "qdd"], ["tau"])

    @functools.cached_property
    def joint_torque_rate_function(self) -> ca.Function:
        """(q, q̇, q̈, q⃛) -> (Γ [N·m], dΓ/dt [N·m/s]), dΓ/dt by forward differentiation of eq. (5)
        (the exact model's sign contributes nothing: its flips are excluded from the rate).
        """
        n = self.dof
        q, qd, qdd, qddd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd", "qddd"))
        tau = self.joint_torque_function(q, qd, qdd)
        rate = ca.jtimes(tau, ca.vertcat(q, qd, qdd), ca.vertcat(qd, qdd, qddd))
        return ca.Function(
            "joint_torque_rate", [q, qd, qdd, qddd], [tau, rate],
            ["q", "qd", "qdd", "qddd"], ["tau", "tau_rate"],
        )

    @functools.cached_property
    def electromechanics_function(self) -> ca.Function:
        """(q, q̇, q̈, q⃛, K, R, L, η) -> (Γ, I, dI/dt, U) at one instant, eqs. (5), (7a), (7b).

        The electrical data K [N·m/A], R [Ω], L [H] and η [-] are inputs; the gear ratios are the
        motor table's. The nominal signals of the robot's friction model (no envelope); the
        transcriptions sample :attr:`link_torque_rate_function` and add rotors and friction.
        """
        n = self.dof
        q, qd, qdd, qddd = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd", "qddd"))
        k, r, ell, eff = (ca.SX.sym(s, n) for s in ("K", "R", "L", "eta"))
        params = MotorParameters(
            gear_ratio=ca.DM(self.motor_parameters.gear_ratio),
            torque_constant=k, resistance=r, inductance=ell, gear_efficiency=eff,
            current_limit=None, voltage_limit=None, current_rate_limit=None,
            continuous_current=None, max_motor_speed=None,
        )
        tau, tau_rate = self.joint_torque_rate_function(q, qd, qdd, qddd)
        current = motor_current(params, tau)
        current_rate = motor_current_rate(params, tau_rate)
        voltage = motor_voltage(params, current, current_rate, qd)
        return ca.Function(
            "electromechanics", [q, qd, qdd, qddd, k, r, ell, eff],
            [tau, current, current_rate, voltage],
            ["q", "qd", "qdd", "qddd", "K", "R", "L", "eta"], ["tau", "I", "dI", "U"],
        )

    def joint_torque(self, q, qd, qdd) -> np.ndarray:
        """Γ [N·m] of eq. (5) at NumPy states ``(n_joints,)`` or ``(n_samples, n_joints)``."""
        single = np.ndim(q) == 1
        q, qd, qdd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
        out = np.asarray(self.joint_torque_function.map(q.shape[0])(q.T, qd.T, qdd.T)).T
        return out[0] if single else out

    def gravity_torque(self, q) -> np.ndarray:
        """G(q) [N·m], the joint torque that holds the robot still at q [rad or m]."""
        config = dynamics.configuration_from_angles(self.model, np.asarray(q, dtype=float))
        return pin.computeGeneralizedGravity(self.model, self.model.createData(), config)


def load_robot(
    source: str | os.PathLike,
    motors: str | os.PathLike | MotorTable | None = None,
    *,
    friction: FrictionModel | None = None,
    friction_smoothing: float | None = None,
    lock: Mapping[str, float] | None = None,
    lock_source: str = "lock=",
    progress: ProgressCallback | None = None,
) -> Robot:
    """Load a robot from a folder, a URDF path or ``example-robot-data:NAME``.

    ``motors`` overrides the folder's ``motors.toml``: a path to a motor table or a
    :class:`~emtraj.model.motors.MotorTable`. Without a motor table the robot can be inspected and
    its dynamics evaluated, but not planned for under electro-mechanical limits.

    The friction model is ``friction`` when given, else the smooth model tanh(q̇/ε) when
    ``friction_smoothing`` = ε [rad/s] is given, else the motor table's ``[friction]`` section,
    else the exact model (:mod:`emtraj.model.friction`).

    ``lock`` holds joints still at values [rad or m] (``{"panda_finger_joint1": 0.02}``), over
    and above the table's ``[robot] locked`` (``lock`` wins joint by joint): the robot is
    Pinocchio's reduced model, locked joints need no motor, and a table row for one is ignored
    with a warning (:mod:`emtraj.model.locking`). URDF ``<mimic>`` joints follow their leader.
    ``lock_source`` names where ``lock`` came from in messages (the command line: ``--lock``).
    ``progress`` is told of each stage (:mod:`emtraj.support.progress`).

    Raises:
        RobotDescriptionError: The URDF cannot be read or planned for.
        MotorTableError: The motor table is bad or does not match the URDF.
        JointLockError: A lock names a joint the robot lacks, a value outside its limits, a mimic
            follower, or every joint.
    """
    if friction is not None and friction_smoothing is not None:
        raise TaskError("give friction= or friction_smoothing=, not both")
    if friction is not None and not isinstance(friction, FrictionModel):
        raise TaskError(f"friction must be an emtraj.FrictionModel, got {friction!r}")
    chosen = friction if friction_smoothing is None else smooth_friction(friction_smoothing)
    with reporting(progress):
        return _load_robot(source, motors, chosen, lock or {}, lock_source)


def _load_robot(
    source: str | os.PathLike,
    motors: str | os.PathLike | MotorTable | None,
    chosen: FrictionModel | None,
    lock: Mapping[str, float],
    lock_source: str,
) -> Robot:
    source_text = os.fspath(source)
    urdf_path, folder_table = resolve_source(source_text)
    if motors is None:
        table = folder_table
    elif isinstance(motors, MotorTable):
        table = motors
    else:
        table = load_motor_table(os.fspath(motors))

    report("urdf", f"reading {urdf_path.name}")
    tree = read_urdf_xml(urdf_path)
    check_urdf(tree, urdf_path)
    model = build_model(urdf_path)
    model, names, kinds, locked, mimics = _lock(model, tree, urdf_path, table, lock,
                                                lock_source)
    lower, upper = _position_limits(model, names, kinds, mimics, urdf_path)
    idx_v = [model.joints[model.getJointId(n)].idx_v for n in names]
    velocity = np.array([positive_or_inf(model.velocityLimit[i]) for i in idx_v])
    effort = np.array([positive_or_inf(model.effortLimit[i]) for i in idx_v])
    coulomb = np.array([model.friction[i] for i in idx_v], dtype=float)
    viscous = np.array([model.damping[i] for i in idx_v], dtype=float)
    if table is not None:
        # called here, not in a helper: its warnings' stacklevel is load_robot's caller
        table = complete_motor_table(table, names, tree, urdf_path, _unplanned(locked, mimics))
        _apply_motors(table, model, idx_v, coulomb, viscous)

    for array in (lower, upper, velocity, effort, coulomb, viscous):
        array.setflags(write=False)
    return Robot(
        name=model.name or urdf_path.stem,
        source=source_text,
        urdf_path=urdf_path,
        model=model,
        joint_names=names,
        joint_kinds=kinds,
        lower=lower,
        upper=upper,
        velocity_limit=velocity,
        effort_limit=effort,
        coulomb_friction=coulomb,
        viscous_friction=viscous,
        motors=table,
        friction=chosen or (table.friction if table is not None else None) or DEFAULT_FRICTION,
        locked=locked,
        mimics=mimics,
    )


def _lock(
    model: pin.Model, tree: ET.Element, urdf_path: Path, table: MotorTable | None,
    lock: Mapping[str, float], lock_source: str,
) -> tuple[pin.Model, tuple[str, ...], tuple[str, ...], tuple[LockedJoint, ...],
           tuple[MimicJoint, ...]]:
    """The model with the joints the table's ``[robot] locked`` and ``lock`` hold (``lock``
    last), the planned joints' names and kinds, the joints locked, and the mimics still moving.
    """
    names, kinds = planned_joints(model, urdf_path)
    mimics = mimic_joints(model, tree)
    locks = dict(table.locked) if table is not None else {}
    where = {name: f"{table.source}: [robot] locked" for name in locks} if table else {}
    locks.update(lock)
    where.update({name: lock_source for name in lock})
    model, locked = lock_joints(model, names, locks, mimics, where)
    if locked:
        kept = [i for i, name in enumerate(names) if name not in locks]
        names, kinds = tuple(names[i] for i in kept), tuple(kinds[i] for i in kept)
        report("urdf", "locked " + ", ".join(f"{j.joint} = {j.value:g}" for j in locked))
    held = {j.joint for j in locked}
    mimics = tuple(m for m in mimics if m.follower not in held)
    return model, names, kinds, locked, mimics


def _position_limits(
    model: pin.Model, names: tuple[str, ...], kinds: tuple[str, ...],
    mimics: tuple[MimicJoint, ...], urdf_path: Path,
) -> tuple[np.ndarray, np.ndarray]:
    """The planned joints' position limits (±inf for a continuous joint), a mimic's leader's
    narrowed to keep the follower within its own; RobotDescriptionError for an empty range.
    """
    lower, upper = np.full(len(names), -np.inf), np.full(len(names), np.inf)
    for i, (name, kind) in enumerate(zip(names, kinds, strict=True)):
        jid = model.getJointId(name)
        iq = model.joints[jid].idx_q
        if kind != "continuous":
            lower[i], upper[i] = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
            if not lower[i] < upper[i]:
                raise RobotDescriptionError(
                    f"{urdf_path}: joint '{name}': <limit lower upper> gives "
                    f"[{lower[i]}, {upper[i]}]"
                    ", expected lower < upper"
                )
    for mimic in mimics:  # the leader's range keeps every follower within its own limits
        i = names.index(mimic.leader)
        low, high = mimic.leader_range()
        lower[i], upper[i] = max(lower[i], low), min(upper[i], high)
        if not lower[i] < upper[i]:
            raise RobotDescriptionError(
                f"{urdf_path}: mimic joint '{mimic.follower}' (multiplier {mimic.multiplier:g}, "
                f"offset {mimic.offset:g}) leaves its leader '{mimic.leader}' no range within "
                "both joints' <limit lower upper>"
            )
    return lower, upper


def _unplanned(locked: tuple[LockedJoint, ...],
               mimics: tuple[MimicJoint, ...]) -> dict[str, str]:
    """Why each joint with a motor row may not be planned: locked, or a mimic follower."""
    unplanned = {j.joint: (f"locked at {j.value:g}" if j.mimics is None
                           else f"locked with its leader '{j.mimics}' at {j.value:g}")
                 for j in locked}
    unplanned.update({m.follower: f"a mimic of '{m.leader}', driven by its motor"
                      for m in mimics})
    return unplanned


def _apply_motors(table: MotorTable, model: pin.Model, idx_v: list[int], coulomb: np.ndarray,
                  viscous: np.ndarray) -> None:
    """The completed table's reflected inertias as the model's armature, and its friction,
    where given, written into ``coulomb`` and ``viscous`` (in place).
    """
    for i, motor in enumerate(table.motors):
        model.armature[idx_v[i]] = motor.reflected_inertia
        if motor.coulomb_friction is not None:
            coulomb[i] = motor.coulomb_friction
        if motor.viscous_friction is not None:
            viscous[i] = motor.viscous_friction


def smooth_friction(epsilon: float) -> FrictionModel:
    """The smooth friction model tanh(q̇/ε), ε [rad/s] > 0 (a TaskError otherwise)."""
    epsilon = check_number(epsilon, "friction smoothing ε", TaskError, low=0.0, low_open=True,
                           unit="rad/s", expected="a width")
    return FrictionModel("smooth", smoothing=epsilon)


def complete_motor_table(
    table: MotorTable, names: tuple[str, ...], tree: ET.Element, urdf_path: Path,
    unplanned: Mapping[str, str] | None = None,
) -> MotorTable:
    """Check the table against the URDF, fill gear ratios from transmissions, order by joint.

    ``unplanned`` maps the joints that are not planned (locked joints, mimic followers) to why;
    their rows are ignored with a warning.
    """
    unplanned = unplanned or {}
    for joint in table.joints:
        if joint in unplanned:
            warnings.warn(
                f"{table.source}: joint '{joint}' is {unplanned[joint]}, not planned; its motor "
                "row is not used",
                stacklevel=4,
            )
        elif joint not in names:
            raise MotorTableError(
                table.source, joint, None,
                f"{urdf_path} has no such movable joint; its joints are {', '.join(names)}",
            )
    transmissions = urdf_gear_ratios(tree, urdf_path)
    ordered = []
    for name in names:
        if name not in table:
            raise MotorTableError(
                table.source, name, None,
                "the URDF joint has no motor entry; add a [joints." + name + "] section",
            )
        motor: Motor = table[name]
        from_urdf = transmissions.get(name)
        if motor.gear_ratio is None:
            if from_urdf is None:
                raise MotorTableError(
                    table.source, name, "gear_ratio",
                    "missing, and the URDF has no <transmission> for this joint; give gear_ratio "
                    "(1.0 for a direct drive)",
                )
            low, high = POSITIVE_RANGE
            if not low <= from_urdf <= high:
                raise MotorTableError(
                    str(urdf_path), name, "mechanicalReduction",
                    f"got {from_urdf:g}, expected a gear ratio in [{low:g}, {high:g}] (or give "
                    "gear_ratio in the motor table)",
                )
            motor = dataclasses.replace(motor, gear_ratio=from_urdf)
        elif (
            from_urdf is not None
            and from_urdf != PLACEHOLDER_REDUCTION
            and not math.isclose(from_urdf, motor.gear_ratio, rel_tol=1e-9)
        ):
            warnings.warn(
                f"{table.source}: joint '{name}': gear_ratio {motor.gear_ratio} differs from the "
                f"URDF <transmission> mechanicalReduction {from_urdf}; using the table's "
                f"{motor.gear_ratio}",
                stacklevel=4,
            )
        ordered.append(motor)
    return dataclasses.replace(table, motors=tuple(ordered))
