"""Motor-sizing design studies: which motor, gearhead and amplifier per joint give the best
cycle over a set of tasks (issue 11).

The pieces, one module each: :mod:`.tasks` (the moves), :mod:`.candidates` (the drives to try),
:mod:`.screening` (necessary conditions checked before solving), :mod:`.evaluate` (what a worker
runs), :mod:`.study` (scheduling, streaming, resuming, and a worker or scheduler lost),
:mod:`.output` (the CSV file and its lock) and :mod:`.results` (ranking, Pareto front, summary,
plots).
"""

from .candidates import (
    Candidate,
    DriveChoice,
    VarySpec,
    base_candidate,
    catalog_candidates,
    chosen_joints,
    parse_vary,
    vary_candidates,
)
from .errors import StudyError, StudyIncompleteError
from .evaluate import Evaluation, StudySpec, TaskOutcome, evaluate, planner_for_drives
from .results import StudyResult, pareto_front, plot_operating_points
from .screening import potential_energy_change, screen
from .study import Study
from .tasks import DesignTask, load_tasks, tasks_from_dict

__all__ = [
    "Candidate",
    "DesignTask",
    "DriveChoice",
    "Evaluation",
    "Study",
    "StudyError",
    "StudyIncompleteError",
    "StudyResult",
    "StudySpec",
    "TaskOutcome",
    "VarySpec",
    "base_candidate",
    "catalog_candidates",
    "chosen_joints",
    "evaluate",
    "load_tasks",
    "pareto_front",
    "parse_vary",
    "planner_for_drives",
    "plot_operating_points",
    "potential_energy_change",
    "screen",
    "tasks_from_dict",
    "vary_candidates",
]
