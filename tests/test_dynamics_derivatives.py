"""inverse_dynamics_derivatives and forward_dynamics_derivatives (issue 26, item 1) in the
NumPy and CasADi modules and compiled: against Pinocchio's computeRNEADerivatives and
computeABADerivatives on the Panda's URDF export, and against central differences of the
module's own inverse_dynamics and forward_dynamics for the Puma 560 (friction, armature) and
the Denso HSR (a prismatic joint in mm). Modules are rendered in memory from the working
tree, not imported from generated/."""

from __future__ import annotations

import numpy as np
import pytest

from derive.model.robot import load_robot
from derive.output.render import import_targets

pinocchio = pytest.importorskip("pinocchio")

STEP = 1e-6  # central differences: error ~ STEP² · third derivative, rounding ~ 1e-16 / STEP


@pytest.fixture(scope="module")
def modules():
    """robot name → (NumPy module, CasADi module), rendered once per test module."""
    cache = {}

    def get(name: str):
        if name not in cache:
            rendered = import_targets(load_robot(name), ["numpy", "casadi"])
            cache[name] = rendered["numpy"], rendered["casadi"]
        return cache[name]

    return get


def _states(module, rng, count=4):
    q, qd, qdd = rng.uniform(-1, 1, size=(3, count, module.DOF))
    qd = np.where(np.abs(qd) < 0.05, 0.3, qd)  # away from Coulomb friction's step at q̇ = 0
    return q, qd, qdd


def _central(function, arguments, index, step=STEP):
    """(DOF, DOF): column j the central difference of ``function`` in argument ``index``, entry j."""
    columns = []
    for unit in np.eye(len(arguments[index])):
        plus, minus = list(arguments), list(arguments)
        plus[index] = arguments[index] + step * unit
        minus[index] = arguments[index] - step * unit
        columns.append((function(*plus) - function(*minus)) / (2 * step))
    return np.array(columns).T


def _implementations(numeric, symbolic):
    return {"numpy": numeric, "casadi": symbolic}


@pytest.mark.parametrize("name", ["puma560", "denso_hsr"])
def test_derivatives_are_the_central_differences_of_the_module(modules, name, rng):
    numeric, symbolic = modules(name)
    for q, qd, qdd in zip(*_states(numeric, rng)):
        tau = numeric.inverse_dynamics(q, qd, qdd)
        expected_id = [_central(numeric.inverse_dynamics, (q, qd, qdd), index) for index in (0, 1)]
        expected_fd = [_central(numeric.forward_dynamics, (q, qd, tau), index) for index in (0, 1, 2)]
        for label, module in _implementations(numeric, symbolic).items():
            for actual, expected in zip(module.inverse_dynamics_derivatives(q, qd, qdd), expected_id):
                np.testing.assert_allclose(np.asarray(actual), expected, rtol=1e-6,
                                           atol=1e-6 * np.abs(expected).max(), err_msg=label)
            for actual, expected in zip(module.forward_dynamics_derivatives(q, qd, tau), expected_fd):
                np.testing.assert_allclose(np.asarray(actual), expected, rtol=1e-6,
                                           atol=1e-6 * np.abs(expected).max(), err_msg=label)


def test_prismatic_columns_are_per_file_unit(modules, rng):
    """The HSR's prismatic joint (mm): ∂τ/∂q̈ = M diag(SI_SCALE), so ∂q̈/∂τ is its inverse."""
    numeric, _ = modules("denso_hsr")
    assert 1e-3 in numeric.SI_SCALE
    q, qd, qdd = (value[0] for value in _states(numeric, rng))
    tau = numeric.inverse_dynamics(q, qd, qdd)
    *_, dqdd_dtau = numeric.forward_dynamics_derivatives(q, qd, tau)
    acceleration_jacobian = _central(numeric.inverse_dynamics, (q, qd, qdd), 2)
    np.testing.assert_allclose(acceleration_jacobian, numeric.mass_matrix(q) * np.array(numeric.SI_SCALE),
                               rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(dqdd_dtau @ acceleration_jacobian, np.eye(numeric.DOF), atol=1e-9)


@pytest.fixture(scope="module")
def panda(modules):
    from derive.check.oracles import pinocchio_dynamics

    robot = load_robot("panda")
    return (*modules("panda"), pinocchio_dynamics(robot))


def _pinocchio_matrices(oracle, matrices):
    columns = oracle.velocity_columns
    return [np.array(matrix)[np.ix_(columns, columns)] for matrix in matrices]


def test_panda_matches_pinocchio(panda, rng):
    numeric, symbolic, oracle = panda
    for q, qd, qdd in zip(*_states(numeric, rng)):
        configuration, velocity = oracle.configuration(q), oracle.tangent(qd)
        dtau_dq, dtau_dv, _ = _pinocchio_matrices(oracle, pinocchio.computeRNEADerivatives(
            oracle.model, oracle.data, configuration, velocity, oracle.tangent(qdd)))
        tau = numeric.inverse_dynamics(q, qd, qdd)
        torque = np.zeros(oracle.model.nv)
        torque[oracle.velocity_columns] = tau - oracle.friction(qd)  # the Panda has none
        expected_fd = _pinocchio_matrices(oracle, pinocchio.computeABADerivatives(
            oracle.model, oracle.data, configuration, velocity, torque))
        for label, module in _implementations(numeric, symbolic).items():
            actual = [np.asarray(m) for m in module.inverse_dynamics_derivatives(q, qd, qdd)]
            np.testing.assert_allclose(actual[0], dtau_dq, atol=1e-10 * np.abs(dtau_dq).max(), err_msg=label)
            np.testing.assert_allclose(actual[1], dtau_dv, atol=1e-10 * np.abs(dtau_dv).max(), err_msg=label)
            actual = [np.asarray(m) for m in module.forward_dynamics_derivatives(q, qd, tau)]
            for mine, theirs in zip(actual, expected_fd):
                np.testing.assert_allclose(mine, theirs, atol=1e-10 * np.abs(theirs).max(), err_msg=label)


def test_batches_and_out(modules, rng):
    numeric, symbolic = modules("puma560")
    q, qd, qdd = _states(numeric, rng, count=6)
    q = q.reshape(2, 3, 6)
    single = numeric.inverse_dynamics_derivatives(q[1, 2], qd[5], qdd[5])
    batch = numeric.inverse_dynamics_derivatives(q, qd.reshape(2, 3, 6), qdd.reshape(2, 3, 6))
    assert [matrix.shape for matrix in batch] == [(2, 3, 6, 6)] * 2
    for mine, theirs in zip(batch, single):
        np.testing.assert_allclose(mine[1, 2], theirs, rtol=1e-13, atol=1e-12)
    out = (np.empty((2, 3, 6, 6)), np.empty((2, 3, 6, 6)))
    assert numeric.inverse_dynamics_derivatives(q, qd.reshape(2, 3, 6), qdd.reshape(2, 3, 6), out=out) is out
    np.testing.assert_array_equal(out[0], batch[0])
    tau = numeric.inverse_dynamics(q, qd[0], qdd[0])  # q̇, q̈ broadcast over the batch
    forward = numeric.forward_dynamics_derivatives(q, qd[0], tau)
    assert [matrix.shape for matrix in forward] == [(2, 3, 6, 6)] * 3
    np.testing.assert_allclose(forward[1][0, 1], numeric.forward_dynamics_derivatives(q[0, 1], qd[0], tau[0, 1])[1],
                               rtol=1e-12, atol=1e-12)
    with pytest.raises(TypeError, match="tuple of 3 arrays"):
        numeric.forward_dynamics_derivatives(q, qd[0], tau, out=np.empty((2, 3, 6, 6)))
    with pytest.raises(ValueError, match="shape"):
        numeric.inverse_dynamics_derivatives(q, qd[0], qdd[0], out=(np.empty((6, 6)), np.empty((6, 6))))
    rows = symbolic.evaluate_batch(symbolic.forward_dynamics_derivatives, q.reshape(6, 6), qd[0], tau.reshape(6, 6))
    for mine, theirs in zip(rows, forward):
        np.testing.assert_allclose(mine, theirs.reshape(6, 6, 6), rtol=1e-10, atol=1e-10)


def test_compiled_derivatives(compiled_cache, modules, rng):
    from derive.compiled.functions import compiled_functions

    numeric, _ = modules("puma560")
    compiled = compiled_functions("puma560", compiled_cache)
    q, qd, qdd = _states(numeric, rng, count=40)
    tau = numeric.inverse_dynamics(q, qd, qdd)
    for name, third in (("inverse_dynamics_derivatives", qdd), ("forward_dynamics_derivatives", tau)):
        expected = getattr(numeric, name)(q, qd, third)
        for actual in (getattr(compiled, name)(q, qd, third),  # maps of 16, 16, 4 and 4 rows
                       [np.array(matrices) for matrices in zip(*(getattr(compiled, name)(q[k], qd[k], third[k])
                                                                 for k in range(40)))]):
            for mine, theirs in zip(actual, expected):
                np.testing.assert_allclose(mine, theirs, rtol=1e-10, atol=1e-10 * np.abs(theirs).max())
        out = tuple(np.empty_like(matrix) for matrix in expected)
        assert getattr(compiled, name)(q, qd, third, out=out) is out
        np.testing.assert_allclose(out[-1], expected[-1], rtol=1e-10, atol=1e-10)
