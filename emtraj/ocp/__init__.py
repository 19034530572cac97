"""The optimal-control problem, stated once for every transcription (eqs. 5, 7, 12–14).

* :mod:`~emtraj.ocp.task`: the task and its validation, the first guess of T_f;
* :mod:`~emtraj.ocp.parameters`: which data are NLP parameters, and their packing;
* :mod:`~emtraj.ocp.cost`: the integrand and objective of eq. (12);
* :mod:`~emtraj.ocp.rows`: the constraint rows from the constraint objects;
* :mod:`~emtraj.ocp.options`: solver options, with defaults a caller overrides;
* :mod:`~emtraj.ocp.problem`: :class:`OptimalControlProblem`, holding them together.
"""

from .cost import electrical_energy, electrical_integrand, objective
from .options import merged
from .parameters import ELECTRICAL_FIELDS, PARAMETER_FIELDS, ParameterLayout, ParameterSymbols
from .problem import OnProblem, OptimalControlProblem
from .rows import RowBlock, RowBuilder, local_tightening, tightened
from .task import (
    DURATION_BOUNDS,
    Task,
    check_motors,
    check_static_hold,
    check_task,
    estimate_duration,
)

__all__ = [
    "DURATION_BOUNDS",
    "ELECTRICAL_FIELDS",
    "PARAMETER_FIELDS",
    "OnProblem",
    "OptimalControlProblem",
    "ParameterLayout",
    "ParameterSymbols",
    "RowBlock",
    "RowBuilder",
    "Task",
    "check_motors",
    "check_static_hold",
    "check_task",
    "electrical_energy",
    "electrical_integrand",
    "estimate_duration",
    "merged",
    "objective",
    "local_tightening",
    "tightened",
]
