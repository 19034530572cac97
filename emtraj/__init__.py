"""emtraj: optimal point-to-point trajectories for any URDF robot under electro-mechanical
constraints (Chettibi & Lemoine, 2007).

>>> import emtraj
>>> robot = emtraj.load_robot("robots/scara_irccyn")
>>> solution = emtraj.plan(robot, [0, -0.785], [2.094, 0.785], mu=1.0)   # doctest: +SKIP
>>> solution.duration, solution.audit.feasible                            # doctest: +SKIP
"""

from .audit.binding import BindingSpan
from .audit.dense import Audit, FrictionFlip, LimitCheck, audit_trajectory
from .constraints import DEFAULT_CONSTRAINTS, Constraint
from .design import Study, StudyError
from .drives.catalog import (
    Catalog,
    CatalogAmplifier,
    CatalogError,
    CatalogMotor,
    Gearhead,
    drive_motor,
    load_catalog,
)
from .drives.drafting import DraftError, MotorDraft, draft_motor_table
from .drives.sizing import JointSizing, SizingReport, SizingWarning, sizing_report
from .errors import (
    EmtrajError,
    InfeasibleTrajectoryError,
    JointLockError,
    MotorTableError,
    RobotDescriptionError,
    SolutionFileError,
    SolverOptionError,
    SplineError,
    StaticHoldError,
    TaskError,
    TrajectoryFileError,
    UnsupportedJointError,
)
from .io import load_solution
from .io.external import AuditedTrajectory, SampledTrajectory, audit_csv, read_sampled_trajectory
from .model.friction import FrictionModel
from .model.locking import LockedJoint, MimicJoint
from .model.motors import Amplifier, Motor, MotorParameters, MotorTable, load_motor_table
from .model.robot import Robot, load_robot
from .model.signals import Signals, TrajectorySamples, evaluate_signals
from .ocp import OptimalControlProblem, Task
from .planning.adaptive import AdaptiveOptions
from .planning.baseline import (
    ConstantLimits,
    JerkLimitedProfile,
    constant_limits,
    jerk_limited_profile,
)
from .planning.gap import OptimalityGap, OptimalityGapError, optimality_gap
from .planning.planner import FamilyRun, Planner, StartingGuess, plan
from .planning.solution import Solution, SolverStats
from .reference.refinement import ReferenceSolution, reference_solution
from .simulation import DesiredTrajectory, SimulationResult, read_trajectory_csv, simulate
from .splines.bspline import BSplineFamily
from .splines.polynomial import CubicSpline, QuinticSpline, Spline, make_spline
from .support.interrupt import Interrupted
from .support.progress import Stage, StderrReporter
from .transcription import MeshTranscription, SplineTranscription, TrajectoryProblem
from .version import __version__

__all__ = [
    "DEFAULT_CONSTRAINTS",
    "AdaptiveOptions",
    "Amplifier",
    "Audit",
    "AuditedTrajectory",
    "BSplineFamily",
    "BindingSpan",
    "Constraint",
    "ConstantLimits",
    "Catalog",
    "CatalogAmplifier",
    "CatalogError",
    "CatalogMotor",
    "CubicSpline",
    "DesiredTrajectory",
    "DraftError",
    "EmtrajError",
    "FamilyRun",
    "Gearhead",
    "FrictionFlip",
    "FrictionModel",
    "InfeasibleTrajectoryError",
    "JerkLimitedProfile",
    "Interrupted",
    "JointSizing",
    "JointLockError",
    "LimitCheck",
    "LockedJoint",
    "MimicJoint",
    "Motor",
    "MotorDraft",
    "MotorParameters",
    "MotorTable",
    "MotorTableError",
    "MeshTranscription",
    "OptimalControlProblem",
    "OptimalityGap",
    "OptimalityGapError",
    "Planner",
    "QuinticSpline",
    "ReferenceSolution",
    "Robot",
    "RobotDescriptionError",
    "SampledTrajectory",
    "Signals",
    "SimulationResult",
    "SizingReport",
    "SizingWarning",
    "Solution",
    "SolutionFileError",
    "SolverOptionError",
    "SolverStats",
    "Spline",
    "SplineError",
    "SplineTranscription",
    "Stage",
    "StartingGuess",
    "StaticHoldError",
    "StderrReporter",
    "Study",
    "StudyError",
    "Task",
    "TaskError",
    "TrajectoryFileError",
    "TrajectoryProblem",
    "TrajectorySamples",
    "UnsupportedJointError",
    "__version__",
    "audit_csv",
    "audit_trajectory",
    "constant_limits",
    "evaluate_signals",
    "drive_motor",
    "load_catalog",
    "draft_motor_table",
    "load_motor_table",
    "jerk_limited_profile",
    "load_solution",
    "load_robot",
    "make_spline",
    "optimality_gap",
    "plan",
    "read_sampled_trajectory",
    "read_trajectory_csv",
    "reference_solution",
    "simulate",
    "sizing_report",
]
