"""Shared fixtures: the seed's reference numbers, the committed generated modules, oracles."""

from __future__ import annotations

import ast
import importlib
import json
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"
# The seed's printed step-15 numbers, copied from ../shared/reference/seed_step15.json.
SEED_STEP15 = DATA / "seed_step15.json"
# Two 1 m links without inertial data: the robot of the tests whose checks do not depend on it.
TWO_LINKS = DATA / "robots" / "two_links.toml"


def committed_module(robot: str, target: str = "numpy") -> ModuleType:
    """Import ``generated/<robot>/kinematics_<target>.py`` exactly as committed."""
    return importlib.import_module(f"generated.{robot}.kinematics_{target}")


def imported_modules(path: Path) -> set[str]:
    """Top-level names of every module a Python file imports."""
    imported = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            imported |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            imported.add((node.module or "").split(".")[0])
    return imported


@pytest.fixture(scope="session")
def seed_step15() -> dict:
    return json.loads(SEED_STEP15.read_text())


@pytest.fixture(scope="session")
def hsr() -> ModuleType:
    return committed_module("denso_hsr")


@pytest.fixture(scope="session")
def compiled_cache(tmp_path_factory) -> Path:
    """One compiled cache for the test process (as a user's is): a robot's library is built
    by the first test that needs it and loaded, hash-checked, by the others."""
    return tmp_path_factory.mktemp("derive-cache")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)
