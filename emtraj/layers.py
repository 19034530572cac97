"""The layers of emtraj, bottom to top: the table of contents of the package.

Each subpackage imports only the packages of the layers below its own (and itself); the modules
at the top of the package (``errors``, ``version``, this one) are below every layer, and
``emtraj/__init__.py`` is the façade above them all. ``tests/test_imports.py`` enforces the
table on every import statement (type-only ones and those inside functions included) and checks
the README's layout section against :func:`layout_table`.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ALLOWED_UPWARD", "BASE_MODULES", "LAYERS", "Layer", "layout_table", "rank"]


@dataclass(frozen=True)
class Layer:
    """One layer: its subpackages and what it is for."""

    packages: tuple[str, ...]
    """Subpackages of ``emtraj`` in this layer (peers of a layer may not import each other)."""
    summary: str
    """What the layer is, in one line (the README's layout table)."""


#: Modules directly under ``emtraj/`` that every layer may import.
BASE_MODULES = ("errors", "version", "layers")

#: The layers, bottom to top.
LAYERS: tuple[Layer, ...] = (
    Layer(("support",), "parsing, bounded inputs, atomic outputs, Ctrl-C, progress, threads, "
          "C compile cache, memory estimates, the clock"),
    Layer(("model",), "URDF, locked and mimic joints, CasADi inverse dynamics, motors and "
          "amplifiers, friction, signals (eqs. 2–11)"),
    Layer(("drives",), "datasheet catalogues, motor-table sizing and drafting"),
    Layer(("splines",), "the paper's splines (eq. 15), clamped B-splines, time grids"),
    Layer(("constraints",), "the limits of eq. (14), one ratio each for the NLP and the audit"),
    Layer(("ocp",), "the optimal-control problem (eqs. 12–14), stated once"),
    Layer(("transcription", "audit"), "the problem as an NLP (splines, fine mesh); the dense "
          "audit and the binding limits"),
    Layer(("reference",), "the fine-mesh reference: mesh refinement and its warm starts"),
    Layer(("planning",), "the planner, its strategies (segment search, adaptive B-spline, "
          "constant-limit baseline), the plan and its optimality gap"),
    Layer(("io",), "JSON and CSV files, trajectories planned elsewhere, figures"),
    Layer(("simulation",), "computed-torque execution of a plan (sec. V)"),
    Layer(("design",), "motor-sizing studies over candidate drives"),
    Layer(("cli",), "the ``emtraj`` command, one module per command"),
)

#: Imports that go up a layer on purpose, (importing module, imported module): documented
#: façades whose import runs only when the method is called.
ALLOWED_UPWARD: frozenset[tuple[str, str]] = frozenset({
    # Solution.to_csv / to_json / plot: a plan saves and draws itself (io sits above planning).
    ("emtraj.planning.solution", "emtraj.io"),
    ("emtraj.planning.solution", "emtraj.io.plots"),
    # InfeasibleTrajectoryError carries the Audit that failed (an annotation only).
    ("emtraj.errors", "emtraj.audit.dense"),
})


def rank(package: str) -> int:
    """The layer index of a subpackage of ``emtraj`` (0 is the bottom); -1 for the base modules.

    Raises:
        KeyError: ``package`` is in no layer.
    """
    if package in BASE_MODULES:
        return -1
    for index, layer in enumerate(LAYERS):
        if package in layer.packages:
            return index
    raise KeyError(package)


def layout_table() -> str:
    """The README's layout section: one Markdown row per layer, top first."""
    rows = ["| layer | packages | what it holds |", "|---|---|---|"]
    for index in reversed(range(len(LAYERS))):
        layer = LAYERS[index]
        packages = ", ".join(f"`{name}/`" for name in layer.packages)
        rows.append(f"| {index + 1} | {packages} | {layer.summary} |")
    rows.append("| 0 | `errors.py`, `version.py`, `layers.py` | the package error, the version, "
                "this table |")
    return "\n".join(rows)
