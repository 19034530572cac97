"""The technological constraints of eq. (14), one family per module.

Adding a constraint is a new module with a :class:`~emtraj.constraints.base.Constraint`
subclass, added to :data:`DEFAULT_CONSTRAINTS` (or passed to the planner).
"""

from .base import Constraint, Samples
from .current import PeakCurrent
from .current_rate import CurrentRate
from .motor_speed import MotorSpeed
from .position import JointPosition
from .rms_current import RMSCurrent
from .voltage import Voltage

#: Eq. (14a–f), in the paper's order.
DEFAULT_CONSTRAINTS: tuple[Constraint, ...] = (
    JointPosition(),
    MotorSpeed(),
    PeakCurrent(),
    Voltage(),
    CurrentRate(),
    RMSCurrent(),
)

__all__ = [
    "Constraint",
    "Samples",
    "JointPosition",
    "MotorSpeed",
    "PeakCurrent",
    "Voltage",
    "CurrentRate",
    "RMSCurrent",
    "DEFAULT_CONSTRAINTS",
]
