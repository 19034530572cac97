"""Transcriptions of the optimal-control problem (:mod:`emtraj.ocp`) into NLPs.

* :mod:`~emtraj.transcription.spline`: the paper's spline NLP (section III, eq. 15);
* :mod:`~emtraj.transcription.mesh`: the jerk on a fine mesh of equal intervals (the reference);
* :mod:`~emtraj.transcription.structured`: exact derivatives through the grid's small blocks;
* :mod:`~emtraj.transcription.pointwise`: exact derivatives of a B-spline NLP point by point;
* :mod:`~emtraj.transcription.hull`: the motor-speed limit on a B-spline's derivative control
  points, where the audit found it exceeded between grid points;
* :mod:`~emtraj.transcription.carry`: multipliers carried from one NLP to a finer one.

A new transcription is a new module here that builds its NLP from an
:class:`~emtraj.ocp.OptimalControlProblem`.
"""

from .hull import HullBasis, SpeedHull
from .mesh import LiftedSamples, MeshRun, MeshTranscription, evaluate_piecewise
from .spline import RawResult, SplineTranscription, TrajectoryProblem
from .structured import structured_derivatives

__all__ = [
    "LiftedSamples",
    "MeshRun",
    "MeshTranscription",
    "HullBasis",
    "RawResult",
    "SpeedHull",
    "SplineTranscription",
    "TrajectoryProblem",
    "evaluate_piecewise",
    "structured_derivatives",
]
