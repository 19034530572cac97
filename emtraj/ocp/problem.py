"""The optimal-control problem of section III, stated once (eqs. 5, 7, 12–14).

    minimise    J = μ T_f + (1 − μ) ∫₀ᵀ Σ (U I / (Ū Ī))² dt                     (12)
    over        T_f and the joint motion q(t), t ∈ [0, T_f]
    subject to  q(0) = start, q(T_f) = goal, q̇ = q̈ = 0 at both ends             (13)
                every constraint object (eq. 14) within its bounds at all t,
                with Γ from the dynamics (5) and I, dI/dt, U from the motors (7).

:class:`OptimalControlProblem` holds what every transcription shares: the robot, the constraint
objects, the bounds on T_f, the task validation, the parameter layout and the sampled signals
the constraints and the cost read. A transcription (:mod:`emtraj.transcription`) decides how
q(t) becomes NLP variables; a strategy (:mod:`emtraj.planning.planner`,
:mod:`emtraj.reference.refinement`) how the NLPs are solved.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..constraints import DEFAULT_CONSTRAINTS, Constraint, Samples
from ..model.motors import MotorParameters
from ..model.robot import Robot
from ..model.signals import Signals
from .parameters import ParameterLayout
from .task import DURATION_BOUNDS, Task, check_duration_bounds, check_motors, check_task


@dataclass(frozen=True, eq=False)
class OptimalControlProblem:
    """The continuous problem for one robot and set of constraint objects."""

    robot: Robot
    constraints: tuple[Constraint, ...] = DEFAULT_CONSTRAINTS
    duration_bounds: tuple[float, float] = DURATION_BOUNDS
    """Bounds on the transfer time T_f [s]."""

    def __post_init__(self) -> None:
        """Check the robot has motors and the bounds on T_f are sound."""
        self.robot.require_motors()
        object.__setattr__(self, "constraints", tuple(self.constraints))
        object.__setattr__(self, "duration_bounds", check_duration_bounds(self.duration_bounds))

    @classmethod
    def of(
        cls, robot: Robot, constraints: Sequence[Constraint] | None = None,
        duration_bounds: tuple[float, float] = DURATION_BOUNDS,
    ) -> OptimalControlProblem:
        """The problem with the default constraints of eq. (14) when ``constraints`` is None."""
        return cls(robot, tuple(DEFAULT_CONSTRAINTS if constraints is None else constraints),
                   duration_bounds)

    @property
    def dof(self) -> int:
        """The number of planned joints."""
        return self.robot.dof

    def motors(self, motors: MotorParameters | None = None) -> MotorParameters:
        """The motor data to plan with (see :func:`~emtraj.ocp.task.check_motors`)."""
        return check_motors(self.robot, motors)

    def task(self, start: Any, goal: Any, mu: Any, motors: MotorParameters) -> Task:
        """A validated task (see :func:`~emtraj.ocp.task.check_task`)."""
        return check_task(self.robot, start, goal, mu, motors)

    def layout(self, ends_as_parameters: bool = True) -> ParameterLayout:
        """The parameter vector of a transcription."""
        return ParameterLayout(self.dof, self.robot.motor_parameters, ends_as_parameters)

    def samples(
        self, signals: Signals, duration: Any, weights: Any, motors: Any
    ) -> Samples:
        """What the constraint objects and the cost read at a grid: the signals, the quadrature
        weights over normalised time, the joint limits and the motor data.
        """
        return Samples(
            signals=signals, duration=duration, weights=weights,
            lower=np.asarray(self.robot.lower), upper=np.asarray(self.robot.upper), motors=motors,
        )


class OnProblem:
    """What every transcription and strategy of one :class:`OptimalControlProblem` reads from it
    (the class sets ``self.ocp``).
    """

    ocp: OptimalControlProblem

    @property
    def robot(self) -> Robot:
        """The robot of the problem."""
        return self.ocp.robot

    @property
    def constraints(self) -> tuple[Constraint, ...]:
        """The constraint objects of the problem (every plan keeps them)."""
        return self.ocp.constraints

    @property
    def duration_bounds(self) -> tuple[float, float]:
        """Bounds on T_f [s]."""
        return self.ocp.duration_bounds
