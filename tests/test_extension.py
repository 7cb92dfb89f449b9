"""``derive.compiled.extension``: the C single-call path of ``compiled_functions``. Its results against
roboticstoolbox-python, bit for bit the same as the Python path it falls back to, ``out=``,
overlaps, odd inputs passed on to the checked path, and the build without headers. Skipped
only where no C compiler exists, never when CI=true."""

from __future__ import annotations

import concurrent.futures
import os
import shutil

import numpy as np
import pytest

import derive.compiled.extension
from derive.compiled.functions import compiled_functions
from derive.model.robot import load_robot
from tests.conftest import TWO_LINKS
from tests.oracles import ToolboxOracle

HAVE_COMPILER = bool(shutil.which("cc") or shutil.which("gcc"))
HAVE_HEADERS = derive.compiled.extension.compile_flags() is not None
pytestmark = pytest.mark.skipif(
    not (HAVE_COMPILER and HAVE_HEADERS) and os.environ.get("CI") != "true",
    reason="no C compiler or no Python/NumPy headers",
)
SINGLE = ("transforms", "forward", "jacobian", "mass_matrix", "gravity", "potential_energy")
DOUBLE = ("twist", "coriolis", "friction", "kinetic_energy")


@pytest.fixture(scope="module")
def cache(compiled_cache):
    return compiled_cache


# The HSR by default (4 DOF, a prismatic joint, dynamics: a 3 s build); the Puma 560 (the
# benchmark's arm, 6 DOF) with -m exhaustive.
@pytest.fixture(scope="module",
                params=["denso_hsr", pytest.param("puma560", marks=pytest.mark.exhaustive)])
def arm(request, cache):
    return compiled_functions(request.param, cache)


def arguments(name: str, dof: int, rng: np.random.Generator) -> list[np.ndarray]:
    count = {"twist": 2, "coriolis": 2, "kinetic_energy": 2, "jacobian_dot": 2,
             "inverse_dynamics": 3, "forward_dynamics": 3, "tool_acceleration": 3}.get(name, 1)
    return [rng.uniform(-2, 2, dof) for _ in range(count)]


def test_the_single_calls_run_in_the_extension(arm):
    assert arm.extension is not None
    for name in arm.routines:
        function = getattr(arm, name)
        function = getattr(function, "stacked", function)  # the derivatives: tuples of its result
        assert type(function).__name__ == "builtin_function_or_method", name


def test_single_calls_match_the_toolbox(arm, rng):
    oracle = ToolboxOracle(arm.robot)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, arm.robot.dof)
        tolerance = 1e-12 * (1 + np.abs(oracle.transforms(q)).max())  # the HSR's lengths: mm
        np.testing.assert_allclose(arm.jacobian(q), oracle.jacobian(q), rtol=0, atol=tolerance)
        np.testing.assert_allclose(arm.transforms(q), oracle.transforms(q), rtol=0, atol=tolerance)
        np.testing.assert_allclose(arm.forward(q), oracle.transforms(q)[-1], rtol=0, atol=tolerance)


@pytest.mark.parametrize("name", ["transforms", "forward", "jacobian", "twist", "jacobian_dot",
                                  "tool_acceleration", "inverse_dynamics",
                                  "mass_matrix", "coriolis", "gravity", "friction",
                                  "forward_dynamics", "kinetic_energy", "potential_energy"])
def test_the_c_path_equals_the_checked_path_bit_for_bit(arm, name, rng):
    function = getattr(arm, name)
    values = arguments(name, arm.robot.dof, rng)
    fast = function(*values)
    through_lists = function(*(value.tolist() for value in values))  # the Python fallback
    assert fast.dtype == np.float64 and fast.shape == through_lists.shape
    np.testing.assert_array_equal(fast, through_lists)
    out = np.full(fast.shape, np.nan)
    assert function(*values, out=out) is out
    np.testing.assert_array_equal(out, fast)


@pytest.mark.parametrize("name", ["inverse_dynamics_derivatives", "forward_dynamics_derivatives"])
def test_the_derivatives_c_path_returns_separate_matrices(arm, name, rng):
    """The C returns a tuple of fresh (DOF, DOF) arrays, bit for bit the Python path's; an
    ``out`` tuple is written and returned, also when an input is a row of one of its arrays
    (the C computes into its own buffer before copying out)."""
    function = getattr(arm, name)
    dof = arm.robot.dof
    values = [rng.uniform(-2, 2, dof) for _ in range(3)]
    fast = function(*values)
    through_lists = function(*(value.tolist() for value in values))
    count = 2 if name.startswith("inverse") else 3
    assert isinstance(fast, tuple) and len(fast) == count
    for matrix, expected in zip(fast, through_lists, strict=True):
        assert matrix.shape == (dof, dof) and matrix.flags.c_contiguous and matrix.flags.owndata
        np.testing.assert_array_equal(matrix, expected)
    out = tuple(np.full((dof, dof), np.nan) for _ in range(count))
    assert function(*values, out=out) is out
    for matrix, expected in zip(out, fast, strict=True):
        np.testing.assert_array_equal(matrix, expected)
    out[0][0] = values[0]
    written = function(out[0][0], values[1], values[2], out=out)
    for matrix, expected in zip(written, fast, strict=True):
        np.testing.assert_array_equal(matrix, expected)


def test_two_objects_of_one_robot_keep_their_own_fallbacks(arm, cache, rng):
    """The library (and its C statics) is shared by every object of the robot; each object's
    calls that the C passes on must still reach that object's own checked path, also from two
    threads at once (one object per thread, as documented)."""
    other = compiled_functions(arm.robot, cache)
    first, second = rng.uniform(-2, 2, arm.robot.dof), rng.uniform(-2, 2, arm.robot.dof)
    expected_first, expected_second = arm.jacobian(first), other.jacobian(second)
    assert other.jacobian(second.tolist()) is not arm.jacobian(first.tolist())
    np.testing.assert_array_equal(arm.jacobian(first.tolist()), expected_first)
    np.testing.assert_array_equal(other.jacobian(second.tolist()), expected_second)

    def hammer(functions, q, expected) -> int:
        wrong = 0
        for _ in range(3000):
            wrong += not np.array_equal(functions.jacobian(q.tolist()), expected)
        return wrong

    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        counts = [pool.submit(hammer, arm, first, expected_first),
                  pool.submit(hammer, other, second, expected_second)]
        assert [count.result() for count in counts] == [0, 0]


def test_results_are_fresh_arrays_and_inputs_untouched(arm):
    dof = arm.robot.dof
    q = np.full(dof, 0.3)
    first, second = arm.jacobian(q), arm.jacobian(q)
    assert not np.shares_memory(first, second)
    np.testing.assert_array_equal(q, np.full(dof, 0.3))


def test_odd_inputs_take_the_checked_path(arm, rng):
    dof = arm.robot.dof
    q = rng.uniform(-2, 2, dof)
    expected = arm.jacobian(q)
    np.testing.assert_array_equal(arm.jacobian(q.astype(">f8")), expected)  # byte-swapped
    np.testing.assert_array_equal(arm.jacobian(np.repeat(q, 2)[::2]), expected)  # strided
    np.testing.assert_array_equal(arm.jacobian(np.arange(dof)),
                                  arm.jacobian(np.arange(dof, dtype=float)))
    np.testing.assert_array_equal(arm.jacobian(q[None])[0], expected)  # a batch of one
    np.testing.assert_array_equal(arm.jacobian(q=q), expected)  # by keyword
    with pytest.raises(ValueError, match=fr"q must have shape \({dof},\) or \(\.\.\., {dof}\), "
                                         fr"got \({dof - 1},\)"):
        arm.jacobian(q[:-1])
    with pytest.raises(TypeError, match="masked array"):
        arm.jacobian(np.ma.masked_array(q))
    with pytest.raises(TypeError, match="float64"):
        arm.jacobian(q, out=np.empty((6, dof), dtype=np.float32))
    with pytest.raises(ValueError, match="C-contiguous"):
        arm.jacobian(q, out=np.empty((dof, 6)).T)
    with pytest.raises(ValueError, match=fr"out must have shape \(6, {dof}\)"):
        arm.jacobian(q, out=np.empty((6, dof - 1)))


def test_an_out_that_overlaps_the_input_gives_the_plain_result(arm, rng):
    dof = arm.robot.dof
    q = rng.uniform(-2, 2, dof)
    expected = arm.twist(q, q)
    shared = np.concatenate([q, np.zeros(6)])
    assert arm.twist(shared[:dof], shared[:dof], out=shared[:6]) is not None  # out starts at q
    np.testing.assert_array_equal(shared[:6], expected)


def test_without_headers_the_python_path_stays(tmp_path, monkeypatch, rng):
    monkeypatch.setattr(derive.compiled.extension, "compile_flags", lambda: None)
    plain = compiled_functions(TWO_LINKS, tmp_path)  # the smallest library: kinematics only
    assert plain.extension is None
    q = rng.uniform(-2, 2, 2)
    oracle = ToolboxOracle(load_robot(TWO_LINKS))
    scale = 1 + np.abs(oracle.jacobian(q)).max()
    np.testing.assert_allclose(plain.jacobian(q), oracle.jacobian(q), rtol=0, atol=1e-12 * scale)
