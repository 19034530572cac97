"""Starting guesses of a plan: deterministic shapes of the free control points and a T_f.

The paper notes its result depends on the starting guess (sec. IV); emtraj tries the
:data:`DEFAULT_STARTS` and keeps the best plan that passes the audit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..model.robot import Robot
from ..ocp import Task
from ..splines.polynomial import Spline

if TYPE_CHECKING:
    from .solution import Solution

__all__ = ["DEFAULT_STARTS", "StartingGuess", "starting_guess"]


@dataclass(frozen=True)
class StartingGuess:
    """A deterministic starting point: a shape for the free control points and a transfer time."""

    shape: str
    """``"minimum_jerk"``, ``"linear"``, ``"perturbed"``, or ``"given"``: :attr:`duration` and
    :attr:`control_points` (e.g. a solved neighbour's in a sizing study)."""
    duration_factor: float
    """Multiplies the planner's kinematic estimate of the transfer time (the given duration for
    the ``"given"`` shape)."""
    duration: float | None = None
    """T_f [s] of a ``"given"`` guess."""
    control_points: tuple[tuple[float, ...], ...] = ()
    """A ``"given"`` guess's control points, one row per waypoint from start to goal
    [rad or m], at the :attr:`fractions` of normalised time; a spline with other waypoints
    takes them interpolated joint by joint."""
    fractions: tuple[float, ...] = ()
    """The normalised times in [0, 1] of :attr:`control_points`."""

    @classmethod
    def from_solution(cls, solution: Solution) -> StartingGuess:
        """A ``"given"`` guess: the transfer time and control points of a plan."""
        points = np.asarray(solution.waypoints, dtype=float)
        return cls("given", 1.0, duration=float(solution.duration),
                   control_points=tuple(tuple(float(v) for v in row) for row in points),
                   fractions=tuple(float(f) for f in solution.spline.waypoint_fractions))


#: The starting guesses a plan tries.
DEFAULT_STARTS = (
    StartingGuess("minimum_jerk", 1.0),
    StartingGuess("minimum_jerk", 2.0),
    StartingGuess("linear", 1.4),
    StartingGuess("perturbed", 1.2),
)


def starting_guess(robot: Robot, spline: Spline, task: Task, estimate: Callable[[], float],
                   start: StartingGuess, index: int) -> tuple[float, np.ndarray]:
    """T_f [s] and the free control points (n_free, n_joints) [rad or m] of one starting
    guess for a spline family; ``estimate()`` is the kinematic estimate of T_f [s] (``index``
    seeds the ``"perturbed"`` shape).
    """
    fractions = spline.waypoint_fractions[1:-1]
    if start.shape == "given" and start.duration is not None and start.control_points:
        given = np.asarray(start.control_points, dtype=float)
        at = np.asarray(start.fractions, dtype=float)
        free = np.column_stack([np.interp(fractions, at, given[:, j])
                                for j in range(given.shape[1])]).reshape(-1, given.shape[1])
        free = np.clip(free, robot.lower, robot.upper)
        return start.duration_factor * start.duration, free
    if start.shape == "linear":
        s = fractions
    else:  # the minimum-jerk profile 10s³ − 15s⁴ + 6s⁵, rest-to-rest like eq. (13)
        s = 10 * fractions**3 - 15 * fractions**4 + 6 * fractions**5
    free = task.start + np.outer(s, task.goal - task.start)
    if start.shape == "perturbed":
        rng = np.random.default_rng(index)
        scale = 0.05 * np.maximum(np.abs(task.goal - task.start), 1e-2)
        free = free + rng.normal(size=free.shape) * scale
    free = np.clip(free, robot.lower, robot.upper)
    return start.duration_factor * estimate(), free
