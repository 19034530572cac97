"""The JSON keys of a plan's facts: one spelling for the solution file
(:mod:`emtraj.io.json_solution`) and the ``--summary-json`` of ``emtraj plan`` and
``emtraj audit``.

A quantity with a unit carries it as a suffix (SI units); a ratio to a limit, μ, a name or a
flag has none. ``cost`` J and ``energy`` E of eq. (12) are in seconds but keep their plain names
(J weighs the transfer time against the energy term).

- ``spline``, ``segments``, ``mu``: the spline family's kind (``quintic``, ``cubic``,
  ``bspline``), its segments and μ of eq. (12) (``trajectory``; summary);
- ``duration_s``: T_f, the transfer time [s] (``trajectory``; summary);
- ``feasible``: the dense audit's verdict (``audit``; summary);
- ``cost``, ``energy``: J of eq. (12) and its energy term [s] (``trajectory``, ``audit``;
  summary);
- ``solve_s``, ``build_s``: wall time of the solver runs and of building the NLPs [s]
  (``stats``; summary);
- a limit check (``audit.checks``; the summary's ``worst_ratio``): ``constraint`` (the limit's
  name, e.g. ``current``), ``equation``, ``joint``, ``ratio`` (the worst ratio to the limit),
  ``time_s`` (when it occurs [s]), ``over_the_move``, ``tolerance``;
- a binding span (``binding``; summary): ``constraint``, ``joint``, ``t_start_s`` and
  ``t_end_s`` (first and last active time [s]), ``multiplier`` and ``total`` (the largest and the
  summed multiplier |λ| [s per unit of ratio]);
- a friction flip (``audit.friction_flips``; the summary's ``friction_flips``): ``joint``,
  ``time_s`` [s], ``delta_current_A`` (the current step ΔI [A]), ``flip_time_s`` (the shortest
  time the drive makes it in [s]), ``voltage_headroom_V`` (Ū − |U| at the reversal [V]; the file
  only).

The summary's spellings were kept; solution files of format 3 and older spell the suffixed
keys without their unit and the spline's kind ``spline_kind`` (:data:`LEGACY`: ``spline_kind``,
``duration``, ``time``, ``t_start``, ``t_end``, ``delta_current``, ``flip_time``,
``voltage_headroom``; ``solve_time`` and ``build_time`` in ``stats``), and
:func:`emtraj.io.load_solution` reads both spellings.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

__all__ = [
    "BINDING_KEYS", "BUILD", "CHECK_KEYS", "CONSTRAINT", "COST", "DELTA_CURRENT", "DURATION",
    "ENERGY", "FEASIBLE", "FLIP_KEYS", "FLIP_TIME", "JOINT", "LEGACY", "MU", "MULTIPLIER",
    "RATIO", "SEGMENTS", "SOLVE", "SPLINE", "STATS_KEYS", "TIME", "TOTAL", "T_END", "T_START",
    "VOLTAGE_HEADROOM",
]

SPLINE = "spline"
SEGMENTS = "segments"
MU = "mu"
DURATION = "duration_s"
FEASIBLE = "feasible"
COST = "cost"
ENERGY = "energy"
SOLVE = "solve_s"
BUILD = "build_s"
CONSTRAINT = "constraint"
JOINT = "joint"
RATIO = "ratio"
TIME = "time_s"
T_START = "t_start_s"
T_END = "t_end_s"
MULTIPLIER = "multiplier"
TOTAL = "total"
DELTA_CURRENT = "delta_current_A"
FLIP_TIME = "flip_time_s"
VOLTAGE_HEADROOM = "voltage_headroom_V"

#: :class:`~emtraj.audit.binding.BindingSpan` field -> key.
BINDING_KEYS: Mapping[str, str] = MappingProxyType({
    "constraint": CONSTRAINT, "joint": JOINT, "t_start": T_START, "t_end": T_END,
    "multiplier": MULTIPLIER, "total": TOTAL,
})

#: :class:`~emtraj.audit.dense.FrictionFlip` field -> key.
FLIP_KEYS: Mapping[str, str] = MappingProxyType({
    "joint": JOINT, "time": TIME, "delta_current": DELTA_CURRENT, "flip_time": FLIP_TIME,
    "voltage_headroom": VOLTAGE_HEADROOM,
})

#: :class:`~emtraj.audit.dense.LimitCheck` field -> key.
CHECK_KEYS: Mapping[str, str] = MappingProxyType({
    "constraint": CONSTRAINT, "equation": "equation", "joint": JOINT, "ratio": RATIO,
    "time": TIME, "over_the_move": "over_the_move", "tolerance": "tolerance",
})

#: :class:`~emtraj.planning.solution.SolverStats` fields whose key is not the field's name.
STATS_KEYS: Mapping[str, str] = MappingProxyType({"solve_time": SOLVE, "build_time": BUILD})

#: Key -> its spelling in solution files of format 3 and older.
LEGACY: Mapping[str, str] = MappingProxyType({
    SPLINE: "spline_kind", DURATION: "duration", TIME: "time", T_START: "t_start", T_END: "t_end",
    DELTA_CURRENT: "delta_current", FLIP_TIME: "flip_time",
    VOLTAGE_HEADROOM: "voltage_headroom", SOLVE: "solve_time", BUILD: "build_time",
})
