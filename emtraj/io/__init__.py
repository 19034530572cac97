"""Files in and out: a plan's samples as CSV for a controller (:mod:`.csv_samples`), the plan
itself as JSON (:mod:`.json_solution`, its keys in :mod:`.keys`, its numbers checked by
:mod:`.solution_checks`), both written atomically (:mod:`emtraj.support.files`); trajectories
planned elsewhere, read (:mod:`.sampled`) and audited (:mod:`.external`); and the figures
(:mod:`.plots`).
"""

from ..support.files import atomic_write, atomic_write_text
from .csv_samples import CSV_ENVELOPE, CSV_QUANTITIES, csv_header, write_csv
from .json_solution import FORMAT_NAME, FORMAT_VERSION, load_solution, solution_to_dict, write_json

__all__ = [
    "CSV_ENVELOPE",
    "CSV_QUANTITIES",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "atomic_write",
    "atomic_write_text",
    "csv_header",
    "load_solution",
    "solution_to_dict",
    "write_csv",
    "write_json",
]
