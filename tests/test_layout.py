"""The house: small modules and classes, one stage per folder, imports only downwards and
never in a circle (function-level imports included)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tests.conftest import REPO

PACKAGE = REPO / "derive"
# Each stage imports only from stages of a lower or equal rank; the earlier public paths
# (derive/robot.py, ...) and the package's face are the top and import the stages.
STAGE_RANKS = {"_version": 0, "model": 1, "symbolic": 2, "codegen": 3, "output": 4,
               "compiled": 5, "studies": 6, "check": 7, "cli": 8}
TOP = 9


def module_name(path: Path) -> str:
    parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}


def imported_modules(name: str) -> set[str]:
    """The derive modules ``name`` imports anywhere in its file (``from derive.x import y``
    counts as ``derive.x.y`` where that is a module)."""
    found = set()
    for node in ast.walk(ast.parse(MODULES[name].read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("derive"):
            for alias in node.names:
                submodule = f"{node.module}.{alias.name}"
                found.add(submodule if submodule in MODULES else node.module)
        elif isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name.startswith("derive")}
    return found - {name}


def rank(name: str) -> int:
    parts = name.split(".")
    return STAGE_RANKS.get(parts[1], TOP) if len(parts) > 1 else TOP


@pytest.mark.parametrize("path", [*MODULES.values(), *sorted((REPO / "benchmarks").glob("*.py"))],
                         ids=lambda path: path.relative_to(REPO).as_posix())
def test_no_module_over_600_lines_and_no_class_over_200(path):
    text = path.read_text()
    assert len(text.splitlines()) <= 600
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.ClassDef):
            assert node.end_lineno - node.lineno + 1 <= 200, node.name


def test_every_stage_imports_only_its_own_or_lower_stages():
    upward = [f"{name} imports {imported}" for name in MODULES for imported in imported_modules(name)
              if rank(imported) > rank(name)]
    assert upward == []


def test_no_import_circle():
    needs = {name: imported_modules(name) & set(MODULES) for name in MODULES}
    # A package's __init__ re-exporting its own modules is not a circle of theirs.
    for name in needs:
        needs[name] -= {parent for parent in needs if name.startswith(parent + ".")}
    done: set[str] = set()
    while len(done) < len(needs):
        ready = {name for name, imported in needs.items() if name not in done and imported <= done}
        assert ready, f"import circle among {sorted(set(needs) - done)}"
        done |= ready
