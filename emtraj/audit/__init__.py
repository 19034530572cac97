"""The certificate of a trajectory: every limit of eq. (14) re-checked after the solve.

The dense audit (:mod:`.dense`), the peaks between its samples refined on the analytic
trajectory (:mod:`.peaks`), and the limits that set a plan, from the NLP's multipliers
(:mod:`.binding`).
"""

from .dense import Audit, FrictionFlip, LimitCheck, audit_trajectory

__all__ = ["Audit", "FrictionFlip", "LimitCheck", "audit_trajectory"]
