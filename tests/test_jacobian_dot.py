"""J̇ and the tool acceleration of the committed modules: against central finite differences
of the Jacobian along q̇, against CasADi's AD (``jtimes`` of J q̇), the identity
a = J q̈ + J̇ q̇, and the second time derivative of the tool position along a motion."""

from __future__ import annotations

import casadi
import numpy as np
import pytest

from tests.conftest import committed_module

ROBOTS = ["denso_hsr", "planar_2r", "spong_scara", "stanford_arm", "puma560", "ur5", "panda"]


def random_state(module, rng: np.random.Generator, count: int = 20):
    q = rng.uniform(-2, 2, (count, module.DOF))
    scale = np.array([100.0 if kind == "prismatic" and module.LENGTH_UNIT == "mm" else 1.0
                      for kind in module.JOINT_TYPES])
    return q * scale, rng.normal(size=(count, module.DOF)) * scale, rng.normal(size=(count, module.DOF)) * scale


@pytest.mark.parametrize("name", ROBOTS)
def test_jacobian_dot_is_the_derivative_of_the_jacobian_along_qd(name, rng):
    module = committed_module(name)
    q, qd, _ = random_state(module, rng)
    step = 1e-6
    for value, rate in zip(q, qd, strict=True):
        expected = (module.jacobian(value + step * rate) - module.jacobian(value - step * rate)) / (2 * step)
        scale = max(1.0, float(np.max(np.abs(module.jacobian(value))))) * max(1.0, float(np.max(np.abs(rate))))
        np.testing.assert_allclose(module.jacobian_dot(value, rate), expected, rtol=0, atol=1e-6 * scale)


@pytest.mark.parametrize("name", ROBOTS)
def test_casadi_jacobian_dot_equals_casadi_ad_and_the_numpy_module(name, rng):
    numeric, symbolic = committed_module(name), committed_module(name, "casadi")
    q, qd = casadi.SX.sym("q", numeric.DOF), casadi.SX.sym("qd", numeric.DOF)
    automatic = casadi.Function("ad", [q, qd], [casadi.jtimes(symbolic.jacobian(q), q, qd)])
    values, rates, _ = random_state(numeric, rng)
    for value, rate in zip(values, rates, strict=True):
        expected = np.asarray(automatic(value, rate))
        scale = max(1.0, float(np.max(np.abs(expected))))
        np.testing.assert_allclose(np.asarray(symbolic.jacobian_dot(value, rate)), expected,
                                   rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(numeric.jacobian_dot(value, rate), expected, rtol=0, atol=1e-12 * scale)


@pytest.mark.parametrize("name", ["denso_hsr", "puma560", "panda"])
def test_tool_acceleration_is_j_qdd_plus_jdot_qd_in_both_modules(name, rng):
    numeric, symbolic = committed_module(name), committed_module(name, "casadi")
    q, qd, qdd = random_state(numeric, rng)
    expected = (np.einsum("kij,kj->ki", numeric.jacobian(q), qdd)
                + np.einsum("kij,kj->ki", numeric.jacobian_dot(q, qd), qd))
    np.testing.assert_allclose(numeric.tool_acceleration(q, qd, qdd), expected, atol=1e-9 * np.abs(expected).max())
    for row in range(len(q)):
        np.testing.assert_allclose(np.asarray(symbolic.tool_acceleration(q[row], qd[row], qdd[row])).ravel(),
                                   expected[row], atol=1e-9 * np.abs(expected).max())


def test_tool_acceleration_is_the_second_derivative_of_the_tool_position(rng):
    """Along q(t) = q0 + qd t + qdd t²/2, the linear part of J q̈ + J̇ q̇ at t = 0 is d²o_n/dt²."""
    module = committed_module("puma560")
    q0, qd, qdd = (rng.normal(size=6) for _ in range(3))
    h = 1e-4

    def position(t: float) -> np.ndarray:
        return module.forward(q0 + qd * t + qdd * t * t / 2)[:3, 3]

    second = (position(h) - 2 * position(0.0) + position(-h)) / h**2
    np.testing.assert_allclose(module.tool_acceleration(q0, qd, qdd)[:3], second, atol=1e-5)
