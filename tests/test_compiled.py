"""``derive.compiled.functions.compiled_functions``: the NumPy module's API on compiled C, cached by
content. Its single calls, its batches (every mapped size and the single-call remainder) and
``out=`` agree with the committed NumPy modules; the cache is reused, keyed by the robot
file's content, and placed by ``DERIVE_CACHE_DIR`` / ``XDG_CACHE_HOME``. Skipped only where
no C compiler exists, never when CI=true."""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import derive.compiled.functions
from derive.compiled.functions import MAP_SIZES, cache_folder, compiled_functions
from derive.model.robot import load_robot
from tests.conftest import TWO_LINKS, committed_module
from tests.oracles import ToolboxOracle

HAVE_COMPILER = bool(shutil.which("cc") or shutil.which("gcc"))
pytestmark = pytest.mark.skipif(
    not HAVE_COMPILER and os.environ.get("CI") != "true",
    reason="no C compiler (cc or gcc) on PATH",
)
ROBOTS = ["denso_hsr", "puma560", "panda"]
# Every mapped size once or more, then a remainder of single calls.
COUNT = MAP_SIZES[0] + 2 * MAP_SIZES[-1] + 5


def assert_agrees(actual: np.ndarray, expected: np.ndarray) -> None:
    """Relative 1e-12 with an absolute floor (C and NumPy may round differently, e.g. FMA)."""
    assert actual.shape == expected.shape and actual.dtype == np.float64
    scale = 1 + np.abs(expected).max()
    np.testing.assert_allclose(actual, expected, rtol=1e-12, atol=1e-12 * scale)


@pytest.fixture(scope="module")
def cache(compiled_cache) -> Path:
    return compiled_cache


@pytest.fixture(scope="module", params=[name if name == "denso_hsr" else pytest.param(name, marks=pytest.mark.exhaustive)
                                        for name in ROBOTS])
def pair(request, cache):
    return compiled_functions(request.param, cache), committed_module(request.param)


def configurations(dof: int, count: int, seed: int = 3) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-2, 2, size=(count, dof))


def test_compiled_results_match_the_toolbox(pair):
    compiled, module = pair
    robot = load_robot(module.__name__.split(".")[1])
    oracle = ToolboxOracle(robot)
    q = configurations(module.DOF, 10, seed=5)
    transforms, jacobians = compiled.transforms(q), compiled.jacobian(q)
    for value, frames, jacobian in zip(q, transforms, jacobians, strict=True):
        expected = oracle.transforms(value)
        scale = 1 + np.abs(expected).max()
        np.testing.assert_allclose(frames, expected, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(jacobian, oracle.jacobian(value), rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize("name", ["transforms", "forward", "jacobian"])
def test_single_and_batched_calls_equal_the_numpy_module(pair, name):
    compiled, module = pair
    q = configurations(module.DOF, COUNT)
    expected = getattr(module, name)(q)
    assert_agrees(getattr(compiled, name)(q), expected)
    for k in (0, 1, COUNT - 1):
        assert_agrees(getattr(compiled, name)(q[k]), expected[k])
    assert_agrees(getattr(compiled, name)(q[:7].reshape(7, 1, -1)), expected[:7, None])


def test_twist_broadcasts_like_the_numpy_module(pair):
    compiled, module = pair
    q = configurations(module.DOF, COUNT)
    qd = configurations(module.DOF, COUNT, seed=4)
    assert_agrees(compiled.twist(q, qd), module.twist(q, qd))
    assert_agrees(compiled.twist(q[0], qd), module.twist(q[0], qd))
    assert_agrees(compiled.twist(q[5], qd[5]), module.twist(q[5], qd[5]))


def test_a_column_is_one_configuration_as_in_the_numpy_module(pair):
    """Issue 23: a (DOF, 1) column (a casadi.DM, np.asarray'd) was refused here and taken by
    the NumPy module; now both give the single configuration's result."""
    compiled, module = pair
    q, qd = configurations(module.DOF, 2, seed=6)
    for name, arguments in (("jacobian", (q[:, None],)), ("forward", (q[:, None],)),
                            ("twist", (q[:, None], qd)), ("twist", (q, qd[:, None].tolist()))):
        expected = getattr(module, name)(*arguments)
        assert expected.shape == getattr(module, name)(*(np.ravel(a) for a in arguments)).shape
        assert_agrees(getattr(compiled, name)(*arguments), expected)
    out = np.full((6, module.DOF), np.nan)
    assert compiled.jacobian(q[:, None], out=out) is out
    assert_agrees(out, module.jacobian(q))


def test_an_empty_batch_gives_the_empty_result_as_the_numpy_module(pair):
    """Issue 23: K = 0 configurations give a (0, ...) result (and a (3, 0, ...) one), not a
    CasADi assertion."""
    compiled, module = pair
    dof = module.DOF
    for name, arguments in (("jacobian", (np.zeros((0, dof)),)), ("transforms", (np.zeros((3, 0, dof)),)),
                            ("twist", (np.zeros((0, dof)), np.zeros(dof)))):
        expected, actual = getattr(module, name)(*arguments), getattr(compiled, name)(*arguments)
        assert expected.size == 0 and actual.shape == expected.shape and actual.dtype == np.float64
    out = np.empty((0, 4, 4))
    assert compiled.forward(np.zeros((0, dof)), out=out) is out


def test_out_is_filled_and_returned(pair):
    compiled, module = pair
    q = configurations(module.DOF, COUNT)
    out = np.full((COUNT, 6, module.DOF), np.nan)
    assert compiled.jacobian(q, out=out) is out
    assert_agrees(out, module.jacobian(q))
    single = np.full((4, 4), np.nan)
    assert compiled.forward(q[2], out=single) is single
    assert_agrees(single, module.forward(q[2]))


def test_results_are_fresh_arrays(pair):
    compiled, module = pair
    first = compiled.jacobian(np.zeros(module.DOF))
    second = compiled.jacobian(np.full(module.DOF, 0.5))
    assert_agrees(first, module.jacobian(np.zeros(module.DOF)))
    assert not np.shares_memory(first, second)


def test_input_and_out_errors_are_clear(cache):
    compiled = compiled_functions("denso_hsr", cache)
    with pytest.raises(ValueError, match=r"q must have shape \(4,\) or \(\.\.\., 4\), got \(3,\)"):
        compiled.jacobian(np.zeros(3))
    with pytest.raises(TypeError, match="real numeric"):
        compiled.forward(np.array(["a"] * 4))
    with pytest.raises(ValueError, match=r"out must have shape \(5, 6, 4\)"):
        compiled.jacobian(np.zeros((5, 4)), out=np.empty((5, 4, 6)))
    with pytest.raises(TypeError, match="float64"):
        compiled.jacobian(np.zeros((5, 4)), out=np.empty((5, 6, 4), dtype=np.float32))
    with pytest.raises(ValueError, match="C-contiguous"):
        compiled.jacobian(np.zeros((5, 4)), out=np.empty((10, 6, 4))[::2])


def test_a_cached_library_is_loaded_without_deriving_or_compiling(cache, monkeypatch):
    library = compiled_functions("denso_hsr", cache).library
    stamp = library.stat().st_mtime_ns

    def refuse(*arguments):
        raise AssertionError("compiled again")

    monkeypatch.setattr(derive.compiled.functions, "compile_library", refuse)
    monkeypatch.setattr(derive.compiled.functions, "compiled_source", refuse)
    again = compiled_functions("denso_hsr", cache)
    assert again.library == library and library.stat().st_mtime_ns == stamp
    assert_agrees(again.forward(np.zeros(4)), committed_module("denso_hsr").forward(np.zeros(4)))


def test_the_cache_key_follows_the_robot_files_content(cache, tmp_path):
    original = compiled_functions(TWO_LINKS, cache).library
    copy = tmp_path / "two_links.toml"
    copy.write_bytes(TWO_LINKS.read_bytes())
    assert compiled_functions(copy, cache).library == original, "same bytes, same library"
    edited = TWO_LINKS.read_bytes().replace(b"a = 1\n", b"a = 1.5\n", 1)
    assert edited != TWO_LINKS.read_bytes()
    copy.write_bytes(edited)
    changed = compiled_functions(copy, cache)
    assert changed.library != original
    assert changed.forward(np.zeros(2))[0, 3] == pytest.approx(1.5 + 1)


def test_an_edited_robot_gets_its_own_library(cache):
    robot = load_robot(TWO_LINKS)
    first, *rest = robot.joints
    edited = dataclasses.replace(robot, joints=(dataclasses.replace(first, a=sp.Integer(3)), *rest))
    assert edited.source == robot.source
    compiled = compiled_functions(edited, cache)
    assert compiled.library != compiled_functions(robot, cache).library
    assert compiled.forward(np.zeros(2))[0, 3] == pytest.approx(3 + 1)


def test_cache_folder_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("DERIVE_CACHE_DIR", str(tmp_path / "explicit"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_folder() == tmp_path / "explicit"
    monkeypatch.delenv("DERIVE_CACHE_DIR")
    assert cache_folder() == tmp_path / "xdg" / "derive"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_folder() == tmp_path / "home" / ".cache" / "derive"


def test_importing_compiles_nothing(tmp_path):
    result = subprocess.run(
        [sys.executable, "-c", ("import derive.compiled.functions, pathlib, os; "
                                "print(list(pathlib.Path(os.environ['DERIVE_CACHE_DIR']).glob('*')))")],
        env={**os.environ, "DERIVE_CACHE_DIR": str(tmp_path)}, capture_output=True, text=True,
        check=True,
    )
    assert result.stdout.strip() == "[]"
