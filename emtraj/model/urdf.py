"""Reading a URDF: its XML, Pinocchio's model of it, the planned joints and the gear ratios of its
``<transmission>`` tags.

Pinocchio is the one source of kinematics and dynamics; :mod:`emtraj.model.urdf_checks` checks the
text first, so that a malformed or physically invalid tag is refused with a message naming the link
or joint. Three things guard the build itself:

- the file is read bounded in size and parsed in one pass (expat, fed in pieces, re-scans a long
  comment at every piece: quadratic in its length);
- Pinocchio runs in a thread with a large stack: urdfdom and Pinocchio walk the kinematic tree
  recursively, and a chain of a few thousand fixed links overflows the default 8 MB stack (a
  segmentation fault with nothing printed);
- urdfdom's stderr is captured, and the model is refused when urdfdom said anything at all (it
  says nothing on a valid URDF): urdfdom skips what it cannot read and goes on, e.g. a ``nan`` in
  a link's ``<inertial><origin rpy>`` drops that link's mass from the model.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import sys
import tempfile
import threading
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import pinocchio as pin

from ..errors import RobotDescriptionError, UnsupportedJointError
from ..support.inputs import read_bytes
from .urdf_checks import decimal

_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_CONTINUOUS = {"JointModelRUBX", "JointModelRUBY", "JointModelRUBZ",
               "JointModelRevoluteUnboundedUnaligned"}
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}

#: The stack [bytes] of the thread that builds the model: urdfdom and Pinocchio recurse once per
#: tree level, about 2.5 kB a level; 8 MB (the main thread's usual stack) overflows near 4000.
BUILD_STACK_BYTES = 256 * 1024 * 1024


def read_urdf_xml(path: Path) -> ET.Element:
    """The ``<robot>`` element of the URDF file at ``path`` (at most
    :data:`~emtraj.support.inputs.MAX_INPUT_BYTES`, parsed in one pass).
    """
    data = read_bytes(path, "a URDF", lambda problem: RobotDescriptionError(f"{path}: {problem}"))
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise RobotDescriptionError(f"{path}: not well-formed XML ({exc})") from None
    if root.tag != "robot":
        raise RobotDescriptionError(f"{path}: the root element is <{root.tag}>, expected <robot>")
    return root


_SOURCE_LINE = re.compile(r"^\s*at line \d+ in \S+$")


def build_model(path: Path) -> pin.Model:
    """Pinocchio's model of the URDF at ``path``; a
    :class:`~emtraj.errors.RobotDescriptionError` quoting urdfdom if it complained at all.

    ``<mimic>`` joints are built as JointModelMimic (no coordinate of their own: they follow
    their leader, :mod:`emtraj.model.locking`).
    """
    result: dict[str, object] = {}

    def build() -> None:
        try:
            result["model"] = pin.buildModelFromUrdf(str(path), mimic=True)
        except (ValueError, RuntimeError) as exc:
            result["error"] = exc

    with _captured_stderr() as said:
        previous = threading.stack_size()
        threading.stack_size(BUILD_STACK_BYTES)
        try:
            worker = threading.Thread(target=build, name="emtraj-urdf", daemon=True)
            worker.start()
        finally:
            threading.stack_size(previous)
        worker.join()
    complaint = _urdfdom_message(said[0])
    if "error" in result or complaint:
        exc = result.get("error")
        reason = complaint or (str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
        raise RobotDescriptionError(f"{path}: Pinocchio's URDF parser (urdfdom) says: {reason}")
    model = result["model"]
    assert isinstance(model, pin.Model)
    return model


def _urdfdom_message(text: str) -> str:
    """Urdfdom's messages as one line, without its source-file lines."""
    lines = []
    for line in text.splitlines():
        line = line.strip()
        if not line or _SOURCE_LINE.match(line):
            continue
        for prefix in ("Error:", "Warning:"):
            line = line.removeprefix(prefix).strip()
        lines.append(line)
    return "; ".join(lines)


@contextlib.contextmanager
def _captured_stderr() -> Iterator[list[str]]:
    """Capture what C++ code prints on file descriptor 2 within the block.

    Yields a list that holds, once the block exits, the text that was captured.
    """
    sys.stderr.flush()
    saved = os.dup(2)
    captured: list[str] = []
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            captured.append(sink.read(1_000_000).decode(errors="replace"))


def planned_joints(model: pin.Model, path: Path) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Names and kinds (revolute, continuous, prismatic) of the movable joints, in Pinocchio's
    order; UnsupportedJointError for any other joint type. A mimic joint is not planned: it
    follows its leader.
    """
    names, kinds = [], []
    for jid in range(1, model.njoints):
        jtype = model.joints[jid].shortname()
        name = model.names[jid]
        if jtype == "JointModelMimic":
            continue
        if jtype in _REVOLUTE:
            kinds.append("revolute")
        elif jtype in _CONTINUOUS:
            kinds.append("continuous")
        elif jtype in _PRISMATIC:
            kinds.append("prismatic")
        else:
            raise UnsupportedJointError(name, jtype.removeprefix("JointModel"), str(path))
        names.append(name)
    if not names:
        raise RobotDescriptionError(f"{path}: the URDF has no movable joint to plan for")
    return tuple(names), tuple(kinds)


def positive_or_inf(value: float) -> float:
    """The value when positive and finite, else inf: a URDF's 0 means no limit."""
    return float(value) if value > 0 and math.isfinite(value) else math.inf


def urdf_gear_ratios(root: ET.Element, path: Path | str = "<URDF>") -> dict[str, float]:
    """Gear ratios from ``<transmission>`` tags: joint name -> ``<mechanicalReduction>`` [-].

    Both the ROS 1 layout (``<actuator><mechanicalReduction>``) and the older one with
    ``<mechanicalReduction>`` directly under ``<transmission>`` are read. A transmission that
    couples several joints (a differential) gives no per-joint ratio. A reduction that is not a
    finite number, or a joint driven by two transmissions, is an error naming both. (A negative
    reduction, which ROS uses for a reversed direction, is read as written: the motor table
    loader refuses it where it would become a gear ratio.)
    """
    ratios: dict[str, float] = {}
    owner: dict[str, str] = {}
    for index, transmission in enumerate(root.iter("transmission")):
        label = transmission.get("name") or f"#{index + 1}"
        joints = [j.get("name") for j in transmission.findall("joint")]
        reductions = (transmission.findall("actuator/mechanicalReduction")
                      + transmission.findall("mechanicalReduction"))
        if len(joints) != 1 or not joints[0]:
            continue
        joint = joints[0]
        if joint in owner:
            raise RobotDescriptionError(
                f"{path}: joint '{joint}' is driven by two <transmission>s ('{owner[joint]}' and "
                f"'{label}'); expected at most one per joint"
            )
        owner[joint] = label
        if not reductions:
            continue
        if len(reductions) > 1:
            raise RobotDescriptionError(
                f"{path}: <transmission name='{label}'> of joint '{joint}' has "
                f"{len(reductions)} <mechanicalReduction>s; expected one"
            )
        where = f"<transmission name='{label}'> of joint '{joint}': <mechanicalReduction>"
        ratios[joint] = decimal(reductions[0].text or "", where, path)
    return ratios
