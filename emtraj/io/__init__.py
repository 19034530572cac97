"""Saving a planned trajectory: samples as CSV for a controller
(:mod:`~emtraj.io.csv_samples`), the plan itself as JSON
(:mod:`~emtraj.io.json_solution`), both written atomically (:mod:`emtraj.support.files`).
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
