"""Small batches (issue 26, item 5): the NumPy module evaluates a batch of at most
``_SCALAR_ROWS`` configurations row by row on its scalar path and larger ones block by
block; the compiled path splits a batch over maps of ``MAP_SIZES`` configurations. Results
do not depend on the path: every row equals the single call, for any batch size. (The
times are benchmarks/small_batches.py's business, not the tests'.) The NumPy module is
rendered in memory from the working tree, not imported from generated/."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from derive.model.robot import load_robot
from derive.output.render import import_generated

SIZES = (0, 1, 2, 16, 17, 1000)
ROUTINES = ("transforms", "jacobian", "twist", "inverse_dynamics", "mass_matrix",
            "forward_dynamics", "kinetic_energy", "inverse_dynamics_smooth")


@pytest.fixture(scope="module")
def hsr():
    return import_generated(load_robot("denso_hsr"), "numpy")


def _arguments(module, name, rows, rng):
    """Inputs of ``name`` for ``rows`` configurations (None: one configuration)."""
    count = len(inspect.signature(getattr(module, name)).parameters) - 1  # all but out
    shape = (module.DOF,) if rows is None else (rows, module.DOF)
    arguments = [rng.uniform(-1, 1, shape) for _ in range(count)]
    if name.endswith("_smooth"):
        arguments[-1] = np.abs(arguments[-1]) + 0.01  # ε > 0
    return arguments


def test_small_path_is_numpy_s_own_threshold(hsr):
    assert 1 <= hsr._SCALAR_ROWS < 1000  # so SIZES cover both paths and the switch


@pytest.mark.parametrize("name", ROUTINES)
@pytest.mark.parametrize("rows", SIZES)
def test_every_row_equals_the_single_call(hsr, name, rows, rng):
    function = getattr(hsr, name)
    arguments = _arguments(hsr, name, rows, rng)
    single_shape = function(*(argument[0] for argument in _arguments(hsr, name, 1, rng))).shape
    batch = function(*arguments)
    assert batch.shape == (rows, *single_shape)
    for row in range(rows):
        expected = function(*(argument[row] for argument in arguments))
        np.testing.assert_allclose(batch[row], expected, rtol=1e-12, atol=1e-12 * (1 + np.abs(expected).max()))
    out = np.empty((rows, *single_shape))
    assert function(*arguments, out=out) is out
    np.testing.assert_array_equal(out, batch)


def test_small_batch_broadcasts_and_keeps_leading_axes(hsr, rng):
    q = rng.uniform(-1, 1, (2, 3, 4))
    qd, qdd = rng.uniform(-1, 1, (2, 4))
    tau = hsr.inverse_dynamics(q, qd, qdd)  # 6 rows: the scalar path
    assert tau.shape == (2, 3, 4)
    np.testing.assert_allclose(tau[1, 2], hsr.inverse_dynamics(q[1, 2], qd, qdd), rtol=1e-12, atol=1e-12)
    large = hsr.inverse_dynamics(np.broadcast_to(q[1, 2], (40, 4)), qd, qdd)  # the block path
    np.testing.assert_allclose(large, np.broadcast_to(tau[1, 2], (40, 4)), rtol=1e-12, atol=1e-12)


def test_small_batch_where_math_refuses_a_row_is_the_block_path_s(hsr, rng):
    """sin(inf): math raises, NumPy gives nan; a small batch with such a row gives what the
    block path gives for it, and the other rows as usual."""
    q = rng.uniform(-1, 1, (3, 4))
    q[1, 0] = np.inf
    with np.errstate(invalid="ignore"):
        small = hsr.jacobian(q)
        large = hsr.jacobian(np.concatenate([q, np.zeros((hsr._SCALAR_ROWS, 4))]))[:3]
    np.testing.assert_array_equal(np.isnan(small), np.isnan(large))
    assert np.isnan(small[1]).any()
    np.testing.assert_allclose(small[0], hsr.jacobian(q[0]), rtol=1e-12, atol=1e-12)


def test_small_batch_out_may_overlap_an_input(hsr, rng):
    q, qd, qdd = rng.uniform(-1, 1, (3, 5, 4))
    expected = hsr.inverse_dynamics(q, qd, qdd)
    assert hsr.inverse_dynamics(q, qd, qdd, out=qdd) is qdd
    np.testing.assert_array_equal(qdd, expected)


@pytest.mark.parametrize("rows", (0, 1, 3, 4, 5, 21, 1000, 1029))
def test_compiled_batches_equal_single_calls(compiled_cache, rows, rng):
    from derive.compiled.functions import compiled_functions
    from derive.compiled.routine import MAP_SIZES

    assert list(MAP_SIZES) == sorted(MAP_SIZES, reverse=True)
    compiled = compiled_functions("denso_hsr", compiled_cache)
    q, qd, qdd = rng.uniform(-1, 1, (3, rows, 4))
    for name, arguments in (("jacobian", (q,)), ("inverse_dynamics", (q, qd, qdd))):
        batch = getattr(compiled, name)(*arguments)
        assert batch.shape[0] == rows
        for row in range(rows):
            np.testing.assert_allclose(batch[row], getattr(compiled, name)(*(a[row] for a in arguments)),
                                       rtol=1e-12, atol=1e-12)
