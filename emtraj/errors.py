"""The errors emtraj raises.

Every error is an :class:`EmtrajError`; its message names the file, joint and field at fault and
says what was expected, so that the command line can print it as one line and exit non-zero.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # for the annotation only: the audit module imports this one
    from .audit.dense import Audit


class EmtrajError(Exception):
    """Base class of every error emtraj raises on purpose."""

    #: Exit status the command line uses for this error (2: bad input or usage).
    exit_code = 2


class RobotDescriptionError(EmtrajError):
    """The URDF cannot be read, or describes a robot emtraj cannot plan for."""


class UnsupportedJointError(RobotDescriptionError):
    """A joint type that emtraj does not plan for (free-flyer, spherical, planar, ...)."""

    def __init__(self, joint: str, joint_type: str, source: str = ""):
        """The message for ``joint`` of URDF type ``joint_type`` in ``source``."""
        self.joint = joint
        self.joint_type = joint_type
        where = f"{source}: " if source else ""
        super().__init__(
            f"{where}joint '{joint}' is of type {joint_type}, which emtraj does not plan for; "
            "emtraj plans fixed-base chains and trees of revolute, continuous and prismatic joints "
            "(make the joint fixed, or remove the floating base)"
        )


class MotorTableError(EmtrajError):
    """The motor and amplifier table is missing a field, has a bad value, or names a bad joint."""

    def __init__(self, source: str, joint: str | None, field: str | None, problem: str):
        """The message from the file, joint and field at fault and the problem."""
        self.source = source
        self.joint = joint
        self.field = field
        where = source
        if joint is not None:
            where += f": joint '{joint}'"
        if field is not None:
            where += f": field '{field}'"
        super().__init__(f"{where}: {problem}")


class TaskError(EmtrajError, ValueError):
    """A planning request that cannot be met as asked (start or goal out of range, bad option).

    Also a :class:`ValueError`, as the bad value of an argument is.
    """


class SplineError(EmtrajError, ValueError):
    """A spline family or evaluation asked for with bad arguments (segments, knots, times)."""


class SolverOptionError(TaskError):
    """Solver options that emtraj cannot pass on (an unknown solver or derivative mode)."""


class StaticHoldError(TaskError):
    """The motors cannot hold the robot still at a configuration against gravity."""

    def __init__(self, where: str, joint: str, current: float, limit: float, limit_name: str):
        """The message for a joint needing ``current`` [A] against a ``limit`` [A]."""
        self.joint = joint
        self.current = current
        self.limit = limit
        super().__init__(
            f"the motors cannot hold the robot still at the {where}: joint '{joint}' needs "
            f"{abs(current):.3f} A against gravity, more than its {limit_name} of {limit:.3f} A "
            f"(by {abs(current) - limit:.3f} A); choose another {where} configuration or a "
            "stronger motor or larger gear ratio"
        )


class InfeasibleTrajectoryError(EmtrajError):
    """No trajectory was found that satisfies every constraint on the dense audit grid.

    Attributes:
        best_audit: The dense audit of the best plan found (lowest J among the converged
            solver runs), or None when no run converged.
        statuses: The solver's return status of every run, in the order they ran (every start,
            every refinement, every segment count searched).
    """

    exit_code = 1

    def __init__(
        self, message: str, *, best_audit: Audit | None = None, statuses: Sequence[str] = ()
    ):
        """The message, the best audit found and every run's status."""
        super().__init__(message)
        self.best_audit = best_audit
        self.statuses = tuple(statuses)


class SolutionFileError(EmtrajError):
    """A saved solution file cannot be read, or does not match the robot it is used with."""


class TrajectoryFileError(EmtrajError):
    """A sampled trajectory file (a CSV of ``t`` and ``<joint>.q`` columns) that cannot be read:
    unreadable, not text, a missing or unknown column, a row of the wrong length, a cell that is
    not a number. The message names the file, row and column.
    """


class JointLockError(TaskError):
    """A joint lock that cannot be applied: an unknown joint, a value outside its limits, a mimic
    joint named without its leader, or every joint locked.
    """
