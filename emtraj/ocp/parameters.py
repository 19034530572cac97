"""The NLP parameters: which motor data a built NLP takes as inputs, and how a task and motor
data are packed into the parameter vector.

Building an NLP is the slow part; its parameters let one NLP serve every task (start, goal, μ)
and every drive of a sizing study: the electrical data and limits, and the gear ratio N and
rotor inertia J_m too. The NLP samples the links' dynamics without the rotors
(:attr:`~emtraj.Robot.link_torque_rate_function`); the reflected inertia J_m·N² enters the joint
torque linearly in q̈ (eq. 5, exactly what Pinocchio's armature adds) and N the motor speed,
current and back-EMF (eqs. 3, 7), all through :func:`~emtraj.model.signals.assemble_signals`, so a
gearbox changes a parameter, not the NLP.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..model.motors import MotorParameters
from .task import Task

#: The motor fields that are NLP parameters, in the order of the parameter vector.
PARAMETER_FIELDS = (
    "torque_constant",
    "resistance",
    "inductance",
    "gear_efficiency",
    "current_limit",
    "voltage_limit",
    "current_rate_limit",
    "continuous_current",
    "max_motor_speed",
    "gear_ratio",
    "rotor_inertia",
)

#: The motor parameters the electro-mechanical model reads (in the order of
#: :attr:`emtraj.Robot.electromechanics_function`'s inputs K, R, L, η).
ELECTRICAL_FIELDS = ("torque_constant", "resistance", "inductance", "gear_efficiency")


@dataclass(frozen=True, eq=False)
class ParameterSymbols:
    """The symbolic parameters of one NLP."""

    vector: ca.MX
    """Every parameter, in the order :meth:`ParameterLayout.pack` fills."""
    start: ca.MX | None
    """q(0) [rad or m] (eq. 13), or None when a transcription fixes it by bounds."""
    goal: ca.MX | None
    """q(T_f) [rad or m] (eq. 13), or None when a transcription fixes it by bounds."""
    mu: ca.MX
    """μ of eq. (12)."""
    motors: MotorParameters
    """The motor data: symbols for the :data:`PARAMETER_FIELDS`, constants for the rest."""

    def electrical(self, points: int) -> list[ca.MX]:
        """K, R, L, η repeated over ``points`` grid points, (n_joints, points) each."""
        return [ca.repmat(getattr(self.motors, f), 1, points) for f in ELECTRICAL_FIELDS]


@dataclass(frozen=True)
class ParameterLayout:
    """The parameter vector of an NLP: [start, goal,] μ, then every parameter motor field.

    ``ends_as_parameters`` says whether the start and goal are parameters (the spline NLP) or
    fixed by variable bounds (the fine-mesh reference).
    """

    dof: int
    fixed: MotorParameters
    """The motor data whose fields not in ``fields`` are constants of the NLP (none by default:
    every field is a parameter)."""
    ends_as_parameters: bool = True
    fields: tuple[str, ...] = PARAMETER_FIELDS

    def symbols(self) -> ParameterSymbols:
        """Fresh CasADi symbols of this layout."""
        n = self.dof
        ends = [ca.MX.sym("start", n), ca.MX.sym("goal", n)] if self.ends_as_parameters else []
        mu = ca.MX.sym("mu")
        motor_p = ca.MX.sym("motors", len(self.fields) * n)
        symbolic = {name: motor_p[i * n:(i + 1) * n] for i, name in enumerate(self.fields)}
        constants = {
            f.name: ca.DM(np.asarray(getattr(self.fixed, f.name), dtype=float))
            for f in dataclasses.fields(MotorParameters) if f.name not in symbolic
        }
        return ParameterSymbols(
            vector=ca.vertcat(*ends, mu, motor_p),
            start=ends[0] if ends else None,
            goal=ends[1] if ends else None,
            mu=mu,
            motors=MotorParameters(**symbolic, **constants),
        )

    def pack(self, task: Task, motors: MotorParameters, mu: float | None = None) -> np.ndarray:
        """The parameter vector of ``task`` and ``motors`` (μ replaced by ``mu`` when given; a
        motor field left None is :attr:`fixed`'s).
        """
        motors = motors.completed(self.fixed)
        ends = [np.asarray(task.start, float), np.asarray(task.goal, float)]
        return np.concatenate(
            (ends if self.ends_as_parameters else [])
            + [[float(task.mu if mu is None else mu)]]
            + [np.broadcast_to(np.asarray(getattr(motors, f), float), (self.dof,))
               for f in self.fields]
        )
