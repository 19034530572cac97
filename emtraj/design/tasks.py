"""The moves of a design study: named start/goal pairs with weights, read from ``tasks.toml``.

::

    [tasks.task1]                 # one table per move; the name is used in the output columns
    start = [0.0, "-45deg"]       # joint values of the planned joints, in the robot's joint order:
    goal = ["120deg", "45deg"]    #   radians (or metres), or text with a 'deg' suffix
    weight = 1.0                  # optional (default 1): the cycle time is sum(weight * T_f)

A top-level ``joints = ["joint1", "joint2"]`` is optional; when given it must equal the robot's
joint order, so that a file is not silently applied to another robot.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..model.robot import Robot
from ..support.parsing import parse_float
from .errors import StudyError


@dataclass(frozen=True)
class DesignTask:
    """One move of the study."""

    name: str
    start: tuple[float, ...]
    """[rad or m] per planned joint, in the robot's joint order."""
    goal: tuple[float, ...]
    weight: float = 1.0
    """w [-]: the move counts w·T_f [s] in the cycle time."""


def load_tasks(path: str | Path, robot: Robot) -> tuple[DesignTask, ...]:
    """Read and check a tasks file against the robot (shape and joint limits, eq. 14a)."""
    source = str(path)
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise StudyError(f"{source}: cannot read the tasks file ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{source}: not valid TOML ({exc})") from None
    return tasks_from_dict(data, robot, source)


def tasks_from_dict(data: Mapping[str, Any], robot: Robot,
                    source: str = "<tasks>") -> tuple[DesignTask, ...]:
    """Validate tasks already parsed into ``{"tasks": {name: {start, goal, weight}}}``."""
    unknown = set(data) - {"tasks", "joints"}
    if unknown:
        raise StudyError(f"{source}: unknown key '{sorted(unknown)[0]}'; expected [tasks.<name>] "
                         "tables and optionally joints = [...]")
    if "joints" in data and list(data["joints"]) != list(robot.joint_names):
        raise StudyError(f"{source}: joints = {list(data['joints'])} but {robot.name} plans "
                         f"{list(robot.joint_names)}, in that order")
    table = data.get("tasks")
    if not isinstance(table, Mapping) or not table:
        raise StudyError(f"{source}: no tasks; expected at least one [tasks.<name>] table with "
                         "start and goal")
    tasks = []
    for name, row in table.items():
        if not isinstance(row, Mapping):
            raise StudyError(f"{source}: task '{name}': expected a table with start and goal")
        extra = set(row) - {"start", "goal", "weight"}
        if extra:
            raise StudyError(f"{source}: task '{name}': unknown field '{sorted(extra)[0]}'; the "
                             "fields are start, goal, weight")
        ends = [_joint_values(row.get(key), key, name, robot, source) for key in ("start", "goal")]
        weight = row.get("weight", 1.0)
        if isinstance(weight, bool) or not isinstance(weight, (int, float)) \
                or not math.isfinite(weight) or weight <= 0:
            raise StudyError(f"{source}: task '{name}': weight {weight!r}, expected a number > 0")
        if np.allclose(ends[0], ends[1], rtol=0.0, atol=1e-12):
            raise StudyError(f"{source}: task '{name}': start and goal are the same")
        tasks.append(DesignTask(name=str(name), start=ends[0], goal=ends[1], weight=float(weight)))
    return tuple(tasks)


def check_tasks(tasks: Sequence[DesignTask], robot: Robot, source: str = "<tasks>") -> None:
    """Shape and joint limits (eq. 14a) of tasks built in Python."""
    if not tasks:
        raise StudyError(f"{source}: no tasks given")
    names = [t.name for t in tasks]
    if len(set(names)) != len(names):
        raise StudyError(f"{source}: task names must be unique, got {names}")
    for task in tasks:
        for key in ("start", "goal"):
            _joint_values(list(getattr(task, key)), key, task.name, robot, source)
        if not task.weight > 0:
            raise StudyError(f"{source}: task '{task.name}': weight {task.weight}, expected > 0")


def _joint_values(value: Any, key: str, task: str, robot: Robot, source: str):
    where = f"{source}: task '{task}': {key}"
    if not isinstance(value, (list, tuple)):
        raise StudyError(f"{where}: missing; expected a list of {robot.dof} joint values")
    if len(value) != robot.dof:
        raise StudyError(f"{where} has {len(value)} values; {robot.name} has {robot.dof} joints "
                         f"({', '.join(robot.joint_names)})")
    out = []
    for joint, raw, low, high in zip(robot.joint_names, value, robot.lower, robot.upper,
                                     strict=True):
        number = _angle(raw, f"{where}: joint '{joint}'")
        if not low <= number <= high:
            raise StudyError(f"{where}: joint '{joint}' at {number:.6g} is outside its limits "
                             f"[{low:.6g}, {high:.6g}] (eq. 14a)")
        out.append(number)
    return tuple(out)


def _angle(raw: Any, where: str) -> float:
    if isinstance(raw, str) and raw.strip().lower().endswith("deg"):
        return math.radians(parse_float(raw.strip()[:-3], f"{where}: '{raw}'", StudyError,
                                        unit="deg"))
    if isinstance(raw, bool) or not isinstance(raw, (int, float)) or not math.isfinite(raw):
        raise StudyError(f"{where}: got {raw!r}, expected radians (or metres) or 'NNdeg'")
    return float(raw)
