"""Checking a URDF's text against what it means, before Pinocchio builds a model from it.

urdfdom, the parser inside Pinocchio, skips what it cannot read and goes on (a ``nan`` in a link's
``<inertial><origin rpy>`` drops that link's mass), and accepts what no body can be (a negative
principal inertia). emtraj would then certify a plan for another robot. :func:`check_urdf` reads
every number of the text itself, strictly (plain decimals, finite), and checks what it means:

- masses >= 0, and the inertia tensor of every link that moves physically valid (principal
  moments >= 0 satisfying the triangle inequality: realisable by a mass distribution); links
  welded to the fixed root move with nothing, and many real URDFs give them placeholder tensors;
- joint origins and axes finite, axes not zero; limits finite, lower <= upper, velocity and effort
  >= 0 (0 is the ROS placeholder for "no limit given"); damping and friction >= 0;
- every link and joint named, once; at most :data:`MAX_LINKS` links. Names are checked against
  sets, in time linear in the URDF's size.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..errors import RobotDescriptionError
from ..support.parsing import DECIMAL, LARGEST

#: The most links a URDF may have. Pinocchio's model building grows as the square of the number
#: of links (each fixed link is merged into its parent by a search over the frames built so far):
#: 10 000 take about 3-4 s, 40 000 take 80 s.
MAX_LINKS = 10_000


#: Relative tolerance of the inertia checks (URDFs print tensors rounded to a few digits).
INERTIA_TOLERANCE = 1e-9

URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
_MOVING = ("revolute", "continuous", "prismatic")
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def check_urdf(root: ET.Element, path: Path) -> None:
    """Check a parsed URDF (the ``<robot>`` element); raise
    :class:`~emtraj.errors.RobotDescriptionError` naming the file, link or joint, and the field.
    """
    links = root.findall("link")
    joints = root.findall("joint")
    if len(links) > MAX_LINKS:
        raise RobotDescriptionError(
            f"{path}: {len(links)} links, more than the {MAX_LINKS} emtraj loads (building "
            "Pinocchio's model takes time growing as the square of the number of links); merge "
            "fixed links into their parents"
        )
    link_names = _unique_names(links, "link", path)
    _unique_names(joints, "joint", path)
    for joint in joints:
        _check_joint(joint, link_names, path)
    moving = moving_links(joints)
    for link in links:
        _check_link(link, path, link.get("name") in moving)


def moving_links(joints: list[ET.Element]) -> set[str]:
    """The links downstream of at least one movable joint: those whose inertia enters the
    dynamics of a fixed-base robot (the others are welded to the fixed root). Linear time.
    """
    children: dict[str, list[tuple[str, bool]]] = {}
    for joint in joints:
        parent, child = joint.find("parent"), joint.find("child")
        if parent is not None and child is not None:
            children.setdefault(str(parent.get("link")), []).append(
                (str(child.get("link")), joint.get("type") != "fixed"))
    roots = set(children) - {c for kids in children.values() for c, _ in kids}
    moving: set[str] = set()
    stack = [(root, False) for root in roots]
    visited: set[str] = set()
    while stack:
        link, moves = stack.pop()
        if link in visited:
            continue
        visited.add(link)
        if moves:
            moving.add(link)
        stack.extend((child, moves or movable) for child, movable in children.get(link, ()))
    return moving


def _unique_names(elements: list[ET.Element], kind: str, path: Path) -> set[str]:
    names: set[str] = set()
    for element in elements:
        name = element.get("name")
        if not name:
            raise RobotDescriptionError(f"{path}: a <{kind}> has no name; give every <{kind}> "
                                        "a name")
        if name in names:
            raise RobotDescriptionError(f"{path}: two <{kind}>s are named '{name}'; names must "
                                        "be unique")
        names.add(name)
    return names


def _number(element: ET.Element | None, attribute: str, where: str, path: Path,
            *, required: bool = True, default: float | None = None) -> float | None:
    """One strictly parsed, finite number from an attribute."""
    text = element.get(attribute) if element is not None else None
    if text is None:
        if required:
            raise RobotDescriptionError(f"{path}: {where}: missing {attribute}=\"...\"; "
                                        "expected a finite number")
        return default
    return decimal(text, f"{where} {attribute}", path)


def decimal(text: str, where: str, path: Path | str) -> float:
    """A strictly parsed, finite number from a URDF text; ``where`` names the tag and field."""
    stripped = text.strip()
    if not DECIMAL.fullmatch(stripped):
        raise RobotDescriptionError(
            f"{path}: {where}=\"{text}\" is not a number; expected a finite decimal number"
        )
    value = float(stripped)
    if not abs(value) <= LARGEST:
        raise RobotDescriptionError(f"{path}: {where}=\"{text}\" is not a finite number of "
                                    f"magnitude at most {LARGEST:g}")
    return value + 0.0


def _vector(element: ET.Element | None, attribute: str, where: str, path: Path,
            default: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Three strictly parsed, finite numbers from an attribute such as ``xyz="0 0 1"``."""
    text = element.get(attribute) if element is not None else None
    if text is None:
        return np.array(default)
    parts = text.split()
    if len(parts) != 3:
        raise RobotDescriptionError(
            f"{path}: {where} {attribute}=\"{text}\": expected three numbers"
        )
    return np.array([decimal(p, f"{where} {attribute}", path) for p in parts])


def _check_origin(parent: ET.Element, where: str, path: Path) -> None:
    for origin in parent.findall("origin"):
        _vector(origin, "xyz", f"{where}: <origin>", path)
        _vector(origin, "rpy", f"{where}: <origin>", path)


def _check_link(link: ET.Element, path: Path, moves: bool) -> None:
    name = link.get("name")
    inertials = link.findall("inertial")
    if len(inertials) > 1:
        raise RobotDescriptionError(f"{path}: link '{name}': {len(inertials)} <inertial> "
                                    "elements; expected at most one")
    if not inertials:
        return
    inertial = inertials[0]
    where = f"link '{name}': <inertial>"
    _check_origin(inertial, where, path)
    mass = _number(inertial.find("mass"), "value", f"{where}<mass>", path)
    assert mass is not None
    if mass < 0:
        raise RobotDescriptionError(f"{path}: {where}<mass value=\"{mass:g}\">: expected a mass "
                                    ">= 0 kg")
    element = inertial.find("inertia")
    if element is None:
        raise RobotDescriptionError(f"{path}: {where}: no <inertia ixx ixy ixz iyy iyz izz>; "
                                    "expected the inertia tensor [kg m^2] at the centre of mass")
    v = {k: _number(element, k, f"{where}<inertia>", path) for k in _INERTIA_KEYS}
    tensor = np.array([[v["ixx"], v["ixy"], v["ixz"]],
                       [v["ixy"], v["iyy"], v["iyz"]],
                       [v["ixz"], v["iyz"], v["izz"]]], dtype=float)
    if moves:  # a link welded to the fixed root adds nothing to the dynamics
        check_inertia(tensor, f"{path}: {where}<inertia>")


def check_inertia(tensor: np.ndarray, where: str) -> None:
    """A rotational inertia [kg·m²] a body can have: symmetric positive (semi-)definite, its
    principal moments satisfying the triangle inequality I_a + I_b >= I_c. A zero moment is
    accepted only as the triangle inequality allows it (a point mass, a thin rod), within
    :data:`INERTIA_TOLERANCE` of the largest entry.
    """
    scale = float(np.max(np.abs(tensor)))
    if scale == 0.0:
        return
    moments = np.linalg.eigvalsh(tensor)
    tolerance = INERTIA_TOLERANCE * scale
    shown = ", ".join(f"{m:.6g}" for m in moments)
    if moments[0] < -tolerance:
        raise RobotDescriptionError(
            f"{where}: principal moments ({shown}) kg m^2 are not all >= 0: the tensor is not "
            "positive definite; check the signs of ixx, iyy, izz and the size of ixy, ixz, iyz"
        )
    if moments[0] + moments[1] < moments[2] - tolerance:
        raise RobotDescriptionError(
            f"{where}: principal moments ({shown}) kg m^2 break the triangle inequality "
            f"({moments[0]:.6g} + {moments[1]:.6g} < {moments[2]:.6g}): no mass distribution has "
            "this inertia"
        )


def _check_joint(joint: ET.Element, links: set[str], path: Path) -> None:
    name = joint.get("name")
    kind = joint.get("type")
    where = f"joint '{name}'"
    if kind not in URDF_JOINT_TYPES:
        raise RobotDescriptionError(
            f"{path}: {where}: type '{kind}' is not a URDF joint type; expected one of "
            + ", ".join(URDF_JOINT_TYPES)
        )
    for role in ("parent", "child"):
        element = joint.find(role)
        link = element.get("link") if element is not None else None
        if link is None:
            raise RobotDescriptionError(f"{path}: {where}: no <{role} link=\"...\">")
        if link not in links:
            raise RobotDescriptionError(f"{path}: {where}: <{role} link='{link}'> names no "
                                        "<link>")
    _check_origin(joint, where, path)
    axis = joint.find("axis")
    if axis is not None:
        direction = _vector(axis, "xyz", f"{where}: <axis>", path, default=(1.0, 0.0, 0.0))
        if kind in _MOVING and not np.linalg.norm(direction) > 0:
            raise RobotDescriptionError(
                f"{path}: {where}: <axis xyz> gives no direction to move in; expected three "
                "numbers, not all zero"
            )
    limit = joint.find("limit")
    if kind in ("revolute", "prismatic") and limit is None:
        raise RobotDescriptionError(
            f"{path}: {where}: a {kind} joint needs <limit lower upper velocity effort>"
        )
    if limit is not None:
        lw = f"{where}: <limit>"
        lower = _number(limit, "lower", lw, path, required=False, default=0.0)
        upper = _number(limit, "upper", lw, path, required=False, default=0.0)
        assert lower is not None and upper is not None
        if kind in ("revolute", "prismatic") and not lower <= upper:
            raise RobotDescriptionError(f"{path}: {lw} lower={lower:g} > upper={upper:g}; "
                                        "expected lower <= upper")
        for attribute in ("velocity", "effort"):
            value = _number(limit, attribute, lw, path, required=kind in ("revolute",
                                                                           "prismatic"))
            if value is not None and value < 0:
                raise RobotDescriptionError(
                    f"{path}: {lw} {attribute}=\"{limit.get(attribute)}\": expected a "
                    f"{attribute} limit > 0 (or 0, the ROS placeholder for none given)"
                )
    dynamics = joint.find("dynamics")
    if dynamics is not None:
        for attribute in ("damping", "friction"):
            value = _number(dynamics, attribute, f"{where}: <dynamics>", path, required=False)
            if value is not None and value < 0:
                raise RobotDescriptionError(f"{path}: {where}: <dynamics {attribute}="
                                            f"\"{value:g}\">: expected >= 0")
    mimic = joint.find("mimic")
    if mimic is not None:
        _number(mimic, "multiplier", f"{where}: <mimic>", path, required=False)
        _number(mimic, "offset", f"{where}: <mimic>", path, required=False)
    for tag, attributes in (("calibration", ("rising", "falling")),
                            ("safety_controller", ("soft_lower_limit", "soft_upper_limit",
                                                   "k_position", "k_velocity"))):
        found = joint.find(tag)
        for attribute in attributes:
            _number(found, attribute, f"{where}: <{tag}>", path, required=False)


