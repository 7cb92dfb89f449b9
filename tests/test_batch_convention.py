"""One batch convention: (K, DOF) rows in NumPy and through the CasADi module's
``evaluate_batch`` (``map``), and NumPy functions that take a CasADi ``DM`` column."""

from __future__ import annotations

import casadi
import numpy as np
import pytest

from tests.conftest import committed_module


@pytest.fixture(scope="module")
def puma():
    return committed_module("puma560"), committed_module("puma560", "casadi")


def test_numpy_functions_accept_a_dm_column(puma, rng):
    numeric, symbolic = puma
    q, qd = rng.normal(size=6), rng.normal(size=6)
    column = casadi.DM(q)
    assert column.shape == (6, 1)
    np.testing.assert_array_equal(numeric.forward(column), numeric.forward(q))
    np.testing.assert_array_equal(numeric.jacobian(q[:, None]), numeric.jacobian(q))
    np.testing.assert_array_equal(numeric.twist(column, casadi.DM(qd)), numeric.twist(q, qd))
    np.testing.assert_array_equal(numeric.inverse_dynamics(column, qd, casadi.DM.zeros(6)),
                                  numeric.inverse_dynamics(q, qd, np.zeros(6)))
    # A CasADi result feeds straight back in.
    np.testing.assert_allclose(numeric.jacobian(symbolic.forward_dynamics(q, qd, np.ones(6))),
                               numeric.jacobian(numeric.forward_dynamics(q, qd, np.ones(6))), atol=1e-12)
    with pytest.raises(ValueError, match=r"\(6,\) or \(\.\.\., 6\)"):
        numeric.forward(np.zeros((5, 1)))


@pytest.mark.parametrize("name", ["transforms", "forward", "jacobian", "twist", "jacobian_dot",
                                  "tool_acceleration", "mass_matrix", "inverse_dynamics",
                                  "kinetic_energy"])
def test_evaluate_batch_takes_rows_and_returns_the_numpy_shapes(puma, name, rng):
    numeric, symbolic = puma
    function = getattr(symbolic, name)
    arrays = [rng.normal(size=(7, 6)) for _ in range(function.n_in())]
    expected = getattr(numeric, name)(*arrays)
    actual = symbolic.evaluate_batch(function, *arrays)
    assert actual.shape == expected.shape
    np.testing.assert_allclose(actual, expected, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(expected).max()))


def test_evaluate_batch_broadcasts_a_single_row_and_checks_shapes(puma, rng):
    numeric, symbolic = puma
    q, qd = rng.normal(size=(4, 6)), rng.normal(size=6)
    np.testing.assert_allclose(symbolic.evaluate_batch(symbolic.twist, q, qd), numeric.twist(q, qd), atol=1e-12)
    with pytest.raises(ValueError, match=r"qd must have shape \(K, 6\)"):
        symbolic.evaluate_batch(symbolic.twist, q, np.zeros((3, 6)))
    with pytest.raises(TypeError, match="twist takes 2 arrays"):
        symbolic.evaluate_batch(symbolic.twist, q)


@pytest.mark.parametrize("name", ["transforms", "jacobian", "twist", "inverse_dynamics",
                                  "kinetic_energy"])
def test_evaluate_batch_of_no_rows_gives_the_numpy_shapes(puma, name):
    numeric, symbolic = puma
    function = getattr(symbolic, name)
    arrays = [np.zeros((0, 6)), *(np.zeros(6) for _ in range(function.n_in() - 1))]
    expected = getattr(numeric, name)(*(np.zeros((0, 6)) for _ in range(function.n_in())))
    actual = symbolic.evaluate_batch(function, *arrays)
    assert actual.shape == expected.shape and actual.shape[0] == 0
