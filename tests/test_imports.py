"""The layering holds: every import statement of the package goes down the table of
:mod:`emtraj.layers` (or stays in its own subpackage), every module imports on its own in a fresh
interpreter (no module relies on another having been imported first, no import cycle armed by an
in-function import), and the imports are sorted as ruff's isort rules want them (so a sorter
cannot break them)."""

from __future__ import annotations

import ast
import pkgutil
import re
import shutil
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import pytest

import emtraj
from emtraj.layers import ALLOWED_UPWARD, BASE_MODULES, LAYERS, layout_table, rank

ROOT = Path(__file__).resolve().parent.parent
MODULES = sorted(
    m.name for m in pkgutil.walk_packages(emtraj.__path__, prefix="emtraj.")
    if not m.name.startswith("emtraj.robots") and not m.name.endswith(".__main__")
)


def test_the_module_list_is_complete():
    assert {"emtraj.ocp.task", "emtraj.transcription.spline", "emtraj.model.signals",
            "emtraj.splines.grids", "emtraj.support.files", "emtraj.audit.dense"} <= set(MODULES)


def imported_modules(path: Path, module: str, top: Path) -> list[tuple[int, str]]:
    """(line, absolute module) of every emtraj import in a source file, wherever it stands (in a
    function, under ``TYPE_CHECKING``); ``from X import name`` counts as importing ``X.name``
    when that is a module or package (looked up below ``top``, the folder holding ``emtraj/``)."""
    is_package = path.name == "__init__.py"
    here = module.split(".") if is_package else module.split(".")[:-1]
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target != "emtraj" and not target.startswith("emtraj."):
                continue
            for alias in node.names:
                sub = top.joinpath(*f"{target}.{alias.name}".split("."))
                named = sub.is_dir() or sub.with_suffix(".py").is_file()
                found.append((node.lineno, f"{target}.{alias.name}" if named else target))
        elif isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names if a.name.startswith("emtraj")]
    return found


def upward_imports(package_root: Path) -> list[str]:
    """Every import in the tree ``package_root`` (a copy of ``emtraj/``) that goes to a layer
    above its own or to a peer of its layer, or to a subpackage that no layer lists."""
    problems = []
    for path in sorted(package_root.rglob("*.py")):
        parts = path.relative_to(package_root.parent).with_suffix("").parts
        module = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        if module == "emtraj":
            continue  # the façade imports everything
        source = module.split(".")[1]
        for line, target in imported_modules(path, module, package_root.parent):
            if target == "emtraj":
                problems.append(f"{module}:{line} imports the package façade 'emtraj'")
                continue
            dest = target.split(".")[1]
            if dest == source or (module, target) in ALLOWED_UPWARD:
                continue
            try:
                below = rank(dest) < rank(source)
            except KeyError as unknown:
                problems.append(f"{module}:{line}: {unknown} is in no layer of emtraj.layers")
                continue
            if not below:
                problems.append(f"{module}:{line} imports {target}, which is not below it")
    return problems


def test_every_import_goes_down_the_layers():
    assert upward_imports(ROOT / "emtraj") == []


def test_an_upward_import_fails_the_layer_check(tmp_path):
    copy = tmp_path / "emtraj"
    shutil.copytree(ROOT / "emtraj", copy, ignore=shutil.ignore_patterns("__pycache__"))
    robot = copy / "model" / "robot.py"
    robot.write_text(robot.read_text(encoding="utf-8")
                     + "\n\ndef _late():\n    from ..planning.planner import Planner\n",
                     encoding="utf-8")
    signals = copy / "model" / "signals.py"
    text = signals.read_text(encoding="utf-8")
    signals.write_text(text.replace("from __future__ import annotations\n",
                                    "from __future__ import annotations\n\nfrom typing import "
                                    "TYPE_CHECKING\n\nif TYPE_CHECKING:\n    from "
                                    "..io.plots import plot_solution\n", 1), encoding="utf-8")
    assert upward_imports(ROOT / "emtraj") == []
    problems = upward_imports(copy)
    assert any(p.startswith("emtraj.model.robot:") and "emtraj.planning.planner" in p
               for p in problems), problems
    assert any(p.startswith("emtraj.model.signals:") and "emtraj.io.plots" in p
               for p in problems), problems
    assert len(problems) == 2, problems


def test_a_peer_import_and_an_unlisted_subpackage_fail_the_layer_check(tmp_path):
    copy = tmp_path / "emtraj"
    shutil.copytree(ROOT / "emtraj", copy, ignore=shutil.ignore_patterns("__pycache__"))
    (copy / "gadgets").mkdir()
    (copy / "gadgets" / "__init__.py").write_text("from ..model import robot\n")
    dense = copy / "audit" / "dense.py"
    dense.write_text(dense.read_text(encoding="utf-8") + "\nfrom ..transcription import spline\n")
    problems = upward_imports(copy)
    assert any("emtraj.gadgets" in p and "no layer" in p for p in problems), problems
    assert any(p.startswith("emtraj.audit.dense:") and "emtraj.transcription.spline" in p
               for p in problems), problems


def test_every_subpackage_is_in_a_layer_and_the_top_level_is_short():
    on_disk = {p.name for p in (ROOT / "emtraj").iterdir()
               if p.is_dir() and (p / "__init__.py").is_file()}
    assert on_disk == {name for layer in LAYERS for name in layer.packages}
    assert {p.stem for p in (ROOT / "emtraj").glob("*.py")} - {"__init__"} == set(BASE_MODULES)


def test_the_readme_layout_is_the_layer_table():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    block = re.search(r"<!-- layers: start -->\n(.*?)\n<!-- layers: end -->", readme, re.S)
    assert block is not None, "README.md has no <!-- layers: start --> ... end --> section"
    assert block.group(1).strip() == layout_table()


#: Imports ``emtraj.<module>`` for every module named on the command line, each time with every
#: emtraj module forgotten and the package ``emtraj`` an empty shell (its __init__, which imports
#: everything, not run): each module then gets exactly what its own imports bring, in their
#: order. Third-party modules stay imported (only emtraj's layering is under test).
ISOLATED_IMPORTS = """
import importlib, sys, types
failures = []
for name in sys.argv[1:]:
    for loaded in [m for m in sys.modules if m == "emtraj" or m.startswith("emtraj.")]:
        del sys.modules[loaded]
    shell = types.ModuleType("emtraj")
    shell.__path__ = [sys.argv[0]]
    sys.modules["emtraj"] = shell
    try:
        importlib.import_module(name)
    except Exception as exc:
        failures.append(f"{name}: {type(exc).__name__}: {exc}")
print("\\n".join(failures))
sys.exit(1 if failures else 0)
"""


def test_every_module_imports_on_its_own_without_the_package_init():
    done = subprocess.run(
        [sys.executable, "-c", ISOLATED_IMPORTS.replace("sys.argv[0]", repr(str(ROOT / "emtraj"))),
         *MODULES],
        capture_output=True, text=True, cwd=ROOT.parent,
    )
    assert done.returncode == 0, done.stdout + done.stderr[-2000:]


@pytest.mark.parametrize("module", ["emtraj", "emtraj.cli", "emtraj.io.plots"])
def test_the_entry_points_import_in_a_fresh_interpreter(module):
    done = subprocess.run([sys.executable, "-c", f"import {module}"], capture_output=True,
                          text=True, cwd=ROOT.parent)
    assert done.returncode == 0, f"import {module} failed:\n{done.stderr[-2000:]}"


def test_imports_are_sorted():
    ruff = shutil.which("ruff")
    if ruff is None:
        pytest.skip("ruff is not installed")
    done = subprocess.run([ruff, "check", "--select", "I", "--no-cache", str(ROOT / "emtraj")],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr


def test_the_version_has_one_source():
    assert emtraj.__version__ == version("emtraj")
