"""Locked and mimic joints: planning on Pinocchio's reduced model.

A *locked* joint is held at a fixed value for the whole move (a gripper kept open, a redundant
joint parked): emtraj plans on Pinocchio's reduced model (:func:`pinocchio.buildReducedModel`),
in which the locked joint's body is merged into its parent at the locked value. A locked joint
needs no motor; a motor-table row for it is ignored with a warning, so that one table serves the
robot with and without the lock. Locks come from ``--lock JOINT=VALUE,...`` on the command line,
``locked = { joint = value }`` in the motor table's ``[robot]`` section, or ``lock=`` of
:func:`emtraj.load_robot` (which wins, joint by joint, over the table's).

A *mimic* joint (URDF ``<mimic joint multiplier offset>``) follows its leader: its value is
``multiplier · q_leader + offset``. Pinocchio builds it as a JointModelMimic with no coordinate of
its own and :mod:`emtraj.model.dynamics` transcribes it, so the leader and its followers are
planned as one joint, driven by the leader's motor (the followers' torques add to the leader's,
times the multiplier), and the leader's range is narrowed so that every follower stays within its
own URDF limits. Locking the leader locks its followers with it, at their mimic values; a follower
cannot be locked on its own (it has no coordinate): lock its leader.

Because the locked value is baked into the reduced model's body placements and inertias, a new
locked value is a new rigid-body model: its per-point functions are compiled once and then found
in the compile cache (:mod:`emtraj.support.codegen`) like any other robot's.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import JointLockError

__all__ = ["LockedJoint", "MimicJoint", "lock_joints", "mimic_joints", "parse_locks"]


@dataclass(frozen=True)
class MimicJoint:
    """A URDF ``<mimic>`` joint: it moves ``multiplier · q_leader + offset``."""

    follower: str
    leader: str
    multiplier: float
    """m [-] (or [m/rad], [rad/m] between joint kinds)."""
    offset: float
    """o [rad or m]."""
    lower: float
    """The follower's own lower limit [rad or m] (-inf when the URDF gives none)."""
    upper: float
    """The follower's own upper limit [rad or m] (+inf when the URDF gives none)."""

    def value(self, leader_value: float) -> float:
        """The follower's value [rad or m] at the leader's ``leader_value``."""
        return self.multiplier * leader_value + self.offset

    def leader_range(self) -> tuple[float, float]:
        """The leader's values [rad or m] that keep the follower within its limits."""
        a = (self.lower - self.offset) / self.multiplier
        b = (self.upper - self.offset) / self.multiplier
        return (min(a, b), max(a, b))


@dataclass(frozen=True)
class LockedJoint:
    """A joint held still at ``value`` [rad or m]; ``mimics`` names the leader it follows."""

    joint: str
    value: float
    mimics: str | None = None


def parse_locks(text: str, where: str = "--lock") -> dict[str, float]:
    """``"j1=0.02,j2=30deg"`` -> ``{"j1": 0.02, "j2": 0.5236}``: radians or metres, or degrees
    with a ``deg`` suffix (as ``--start``); JointLockError naming ``where`` on bad text.
    """
    locks: dict[str, float] = {}
    for part in (p.strip() for p in text.split(",")):
        name, sep, number = part.partition("=")
        name, number = name.strip(), number.strip()
        if not sep or not name or not number:
            raise JointLockError(
                f"{where}: '{part}' is not JOINT=VALUE; give e.g. {where} "
                "panda_finger_joint1=0.02,panda_joint7=45deg"
            )
        if name in locks:
            raise JointLockError(f"{where}: joint '{name}' is given twice")
        degrees = number.lower().endswith("deg")
        try:
            value = float(number[:-3] if degrees else number)
        except ValueError:
            raise JointLockError(
                f"{where}: '{number}' for joint '{name}' is not a number (radians or metres, or "
                "degrees with a 'deg' suffix)"
            ) from None
        locks[name] = math.radians(value) if degrees else value
    return locks


def table_locks(section: Any, source: str) -> dict[str, float]:
    """The ``locked = { joint = value }`` of a motor table's ``[robot]`` section (values in rad
    or m, or strings with a ``deg`` suffix); JointLockError naming ``source`` on a bad entry.
    """
    if section is None:
        return {}
    where = f"{source}: [robot] locked"
    if not isinstance(section, Mapping):
        raise JointLockError(f"{where}: expected a table, e.g. locked = {{ joint = 0.02 }}")
    locks: dict[str, float] = {}
    for name, value in section.items():
        if isinstance(value, str):
            locks.update(parse_locks(f"{name}={value}", where))
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            locks[str(name)] = float(value)
        else:
            raise JointLockError(
                f"{where}: joint '{name}': {value!r} is not a number (rad or m, or \"30deg\")"
            )
    return locks


def mimic_joints(model: pin.Model, tree: ET.Element) -> tuple[MimicJoint, ...]:
    """The mimic joints of a model built with ``mimic=True``, with their URDF limits."""
    limits: dict[str, tuple[float, float]] = {}
    for joint in tree.iter("joint"):
        limit = joint.find("limit")
        lower = _attribute(limit, "lower", -math.inf)
        upper = _attribute(limit, "upper", math.inf)
        if joint.get("type") == "continuous" or not lower < upper:
            lower, upper = -math.inf, math.inf
        limits[joint.get("name", "")] = (lower, upper)
    found = []
    for k in range(len(model.mimicking_joints)):
        follower, leader = int(model.mimicking_joints[k]), int(model.mimicked_joints[k])
        inner = model.joints[follower].extract()
        name = model.names[follower]
        lower, upper = limits.get(name, (-math.inf, math.inf))
        found.append(MimicJoint(
            follower=name, leader=model.names[leader], multiplier=float(inner.scaling),
            offset=float(inner.offset), lower=lower, upper=upper,
        ))
    return tuple(found)


def lock_joints(
    model: pin.Model, planned: Sequence[str], locks: Mapping[str, float],
    mimics: Sequence[MimicJoint], where: str | Mapping[str, str],
) -> tuple[pin.Model, tuple[LockedJoint, ...]]:
    """Pinocchio's reduced model with the joints of ``locks`` (name -> value [rad or m]) fixed,
    their mimic followers with them; and every joint locked, followers included.

    ``planned`` are the model's planned joints (no mimic follower), ``where`` names the source of
    the locks for messages (one text, or one per joint). JointLockError, naming the joint, for
    a joint the robot lacks, a follower named on its own, a value outside the joint's limits
    (or that puts a follower outside its own), or a lock of every planned joint.
    """
    if not locks:
        return model, ()
    sources = {n: where for n in locks} if isinstance(where, str) else dict(where)
    followers = {m.follower: m for m in mimics}
    for name, value in locks.items():
        where = sources.get(name, "lock=")
        if name in followers:
            leader = followers[name].leader
            raise JointLockError(
                f"{where}: joint '{name}' mimics '{leader}' and has no coordinate of its own; "
                f"lock '{leader}' instead (its followers are locked with it)"
            )
        if name not in planned:
            raise JointLockError(
                f"{where}: the robot has no movable joint '{name}'; its joints are "
                + ", ".join(planned)
            )
        if not math.isfinite(value):
            raise JointLockError(f"{where}: joint '{name}': {value} is not a finite number")
        jmodel = model.joints[model.getJointId(name)]
        if jmodel.nq == 1:
            lower = float(model.lowerPositionLimit[jmodel.idx_q])
            upper = float(model.upperPositionLimit[jmodel.idx_q])
            if not lower <= value <= upper:
                raise JointLockError(
                    f"{where}: joint '{name}': {value:g} is outside its limits "
                    f"[{lower:g}, {upper:g}] (rad or m)"
                )
    if all(name in locks for name in planned):
        named = " and ".join(sorted(set(sources.values())))
        raise JointLockError(
            f"{named}: every movable joint ({', '.join(planned)}) is locked; leave at least one "
            "joint free to plan for"
        )
    locked = [LockedJoint(name, float(value)) for name, value in locks.items()]
    for mimic in mimics:
        if mimic.leader in locks:
            value = mimic.value(locks[mimic.leader])
            if not mimic.lower - 1e-12 <= value <= mimic.upper + 1e-12:
                raise JointLockError(
                    f"{sources.get(mimic.leader, 'lock=')}: joint '{mimic.leader}' at "
                    f"{locks[mimic.leader]:g} puts its mimic "
                    f"joint '{mimic.follower}' at {value:g}, outside the follower's limits "
                    f"[{mimic.lower:g}, {mimic.upper:g}]"
                )
            locked.append(LockedJoint(mimic.follower, value, mimics=mimic.leader))
    reference = pin.neutral(model)
    for name, value in locks.items():
        jmodel = model.joints[model.getJointId(name)]
        if jmodel.nq == 2:  # continuous: (cos, sin)
            reference[jmodel.idx_q:jmodel.idx_q + 2] = (math.cos(value), math.sin(value))
        else:
            reference[jmodel.idx_q] = value
    ids = sorted(model.getJointId(j.joint) for j in locked)
    reduced = pin.buildReducedModel(model, ids, np.asarray(reference, dtype=float))
    reduced.name = model.name
    return reduced, tuple(locked)


def _attribute(element: ET.Element | None, name: str, default: float) -> float:
    if element is None or element.get(name) is None:
        return default
    try:
        return float(element.get(name, ""))
    except ValueError:
        return default
