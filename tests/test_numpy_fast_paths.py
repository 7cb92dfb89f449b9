"""The generated NumPy modules' fast paths: the scalar path (1-D input, Python floats and
``math``), the block-by-block batched path and ``out=`` agree, for several committed robots;
they agree with roboticstoolbox-python; a wrong ``out`` is a clear error.

The scalar and batched paths print the same expressions in the same order, so they perform
the same IEEE operations; sin and cos come from libm in both wherever NumPy's float64 sin
and cos call it (they do on this project's machines, where the results are bit-identical).
The comparisons allow a few units in the last place, for NumPy builds with their own SIMD
sin and cos. ``out=`` and the block path compute the same thing and are compared exactly.
"""

from __future__ import annotations

import numpy as np
import pytest

from derive.model.robot import load_robot
from tests.conftest import committed_module
from tests.oracles import ToolboxOracle

ROBOTS = ["denso_hsr", "puma560", "ur5", "panda", "stanford_arm"]
SINGLE = ["transforms", "forward", "jacobian"]
COUNT = 5000  # more than one block for every block size, with a partial last block


def assert_same_rounding(actual: np.ndarray, expected: np.ndarray) -> None:
    """Equal up to a few units in the last place of the result's scale."""
    assert actual.shape == expected.shape
    scale = 1 + np.abs(expected).max()
    np.testing.assert_allclose(actual, expected, rtol=4 * np.finfo(float).eps,
                               atol=16 * np.finfo(float).eps * scale)


def shape_of(module, name: str) -> tuple[int, ...]:
    frames = len(load_robot(module.__name__.split(".")[1]).joints)
    return {"transforms": (frames, 4, 4), "forward": (4, 4), "jacobian": (6, module.DOF),
            "twist": (6,)}[name]


def configurations(module, rng: np.random.Generator, count: int) -> np.ndarray:
    q = rng.uniform(-np.pi, np.pi, size=(count, module.DOF))
    prismatic = [i for i, kind in enumerate(module.JOINT_TYPES) if kind == "prismatic"]
    q[:, prismatic] = rng.uniform(-0.5, 0.5, size=(count, len(prismatic)))
    return q


@pytest.fixture(params=[name if name == "denso_hsr" else pytest.param(name, marks=pytest.mark.exhaustive)
                        for name in ROBOTS])
def module(request):
    return committed_module(request.param)


@pytest.mark.parametrize("name", SINGLE)
def test_scalar_path_equals_the_batched_path(module, rng, name):
    function = getattr(module, name)
    q = configurations(module, rng, 200)
    batched = function(q)
    shape = shape_of(module, name)
    for k in range(len(q)):
        single = function(q[k])
        assert single.shape == shape and single.dtype == np.float64
        assert_same_rounding(single, batched[k])


def test_scalar_twist_equals_the_batched_twist(module, rng):
    q = configurations(module, rng, 200)
    qd = rng.normal(size=q.shape)
    batched = module.twist(q, qd)
    for k in range(len(q)):
        assert_same_rounding(module.twist(q[k], qd[k]), batched[k])


@pytest.mark.parametrize("name", SINGLE)
def test_out_is_filled_returned_and_equal_to_a_fresh_result(module, rng, name):
    function = getattr(module, name)
    q = configurations(module, rng, COUNT)
    out = np.full((COUNT, *shape_of(module, name)), np.nan)  # every entry must be written
    assert function(q, out=out) is out
    np.testing.assert_array_equal(out, function(q))
    out[:] = 7.0  # constants and zeros are rewritten on every call, not assumed
    function(q, out=out)
    np.testing.assert_array_equal(out, function(q))


def test_out_twist_broadcasts_one_configuration_against_many_rates(module, rng):
    q = configurations(module, rng, 1)[0]
    qd = rng.normal(size=(COUNT, module.DOF))
    out = np.empty((COUNT, 6))
    assert module.twist(q, qd, out=out) is out
    assert_same_rounding(out, np.stack([module.twist(q, rate) for rate in qd]))


@pytest.mark.parametrize("name", SINGLE)
def test_out_with_leading_axes_and_with_one_configuration(module, rng, name):
    function = getattr(module, name)
    q = configurations(module, rng, 6).reshape(2, 3, module.DOF)
    out = np.empty((2, 3, *shape_of(module, name)))
    np.testing.assert_array_equal(function(q, out=out), function(q.reshape(6, -1)).reshape(out.shape))
    single = np.empty(shape_of(module, name))
    assert_same_rounding(function(q[1, 2], out=single), function(q[1, 2]))


def test_integer_and_strided_input_take_the_same_paths(module, rng):
    q = configurations(module, rng, 40)
    np.testing.assert_array_equal(module.jacobian(np.ones(module.DOF, dtype=int)),
                                  module.jacobian(np.ones(module.DOF)))
    strided = np.repeat(q, 2, axis=0)[::2]  # not contiguous
    np.testing.assert_array_equal(module.jacobian(strided), module.jacobian(q))
    np.testing.assert_array_equal(module.forward(list(q[3])), module.forward(q[3]))


def test_an_empty_batch_gives_an_empty_result(module):
    assert module.jacobian(np.zeros((0, module.DOF))).shape == (0, 6, module.DOF)
    assert module.transforms(np.zeros((2, 0, module.DOF))).shape == (2, 0, *shape_of(module, "transforms"))


def test_fast_paths_agree_with_the_toolbox(module, rng):
    robot = load_robot(module.__name__.split(".")[1])
    oracle = ToolboxOracle(robot)
    q = configurations(module, rng, 20)
    for value, fast_forward, fast_jacobian in zip(q, module.forward(q), module.jacobian(q),
                                                  strict=True):
        expected_forward, expected_jacobian = oracle.transforms(value)[-1], oracle.jacobian(value)
        scale = 1 + np.abs(expected_forward).max()
        for forward, jacobian in ((module.forward(value), module.jacobian(value)),
                                  (fast_forward, fast_jacobian)):
            np.testing.assert_allclose(forward, expected_forward, rtol=0, atol=1e-9 * scale)
            np.testing.assert_allclose(jacobian, expected_jacobian, rtol=0, atol=1e-9 * scale)


def test_a_domain_error_of_math_falls_back_to_numpy(module):
    q = np.zeros(module.DOF)
    q[0] = np.inf  # math.sin(inf) raises; numpy.sin(inf) is nan
    with np.errstate(invalid="ignore"):
        single, batched = module.jacobian(q), module.jacobian(q[np.newaxis])
    np.testing.assert_array_equal(single, batched[0])
    assert np.isnan(single).any()


def test_constant_templates_are_read_only(hsr):
    with pytest.raises(ValueError, match="read-only"):
        hsr._JACOBIAN_CONSTANTS[0, 0] = 1.0
    result = hsr.jacobian(np.zeros(4))
    result[0, 0] = 5.0  # results are fresh, writeable arrays
    assert hsr.jacobian(np.zeros(4))[0, 0] != 5.0


@pytest.mark.parametrize(
    ("out", "error", "message"),
    [
        (np.empty((10, 6, 3)), ValueError, r"out must have shape \(10, 6, 4\), got \(10, 6, 3\)"),
        (np.empty((6, 4)), ValueError, r"out must have shape \(10, 6, 4\), got \(6, 4\)"),
        (np.empty((10, 6, 4), dtype=np.float32), TypeError, "float64 numpy.ndarray, got dtype float32"),
        (np.empty((10, 6, 4), dtype=int), TypeError, "float64 numpy.ndarray, got dtype int64"),
        ([[0.0] * 4] * 6, TypeError, "float64 numpy.ndarray, got list"),
        (np.empty((10, 4, 6)).transpose(0, 2, 1), ValueError, "C-contiguous and writeable"),
        (np.empty((20, 6, 4))[::2], ValueError, "C-contiguous and writeable"),
    ],
)
def test_a_wrong_out_raises_a_clear_error(hsr, out, error, message):
    with pytest.raises(error, match=message):
        hsr.jacobian(np.zeros((10, 4)), out=out)


def test_a_read_only_out_is_refused(hsr):
    out = np.empty((10, 4, 4))
    out.flags.writeable = False
    with pytest.raises(ValueError, match="C-contiguous and writeable"):
        hsr.forward(np.zeros((10, 4)), out=out)
