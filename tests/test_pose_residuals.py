"""The pose residuals of the generated modules against finite rotations: R = exp([ω]x) R_t
built by Rodrigues' formula gives back ω (orientation_error) and, about z, the angle
(yaw_error); the CasADi residual keeps finite exact derivatives at its zero."""

from __future__ import annotations

import warnings

import casadi
import numpy as np
import pytest

from tests.conftest import committed_module

ANGLES = [0.0, 1e-12, 1e-7, 1e-3, 0.3, 1.0, 2.0, 3.0, np.pi - 1e-4, np.pi - 1e-9]


def rodrigues(vector: np.ndarray) -> np.ndarray:
    """exp([vector]x): the rotation by |vector| about its direction."""
    angle = float(np.linalg.norm(vector))
    if angle == 0:
        return np.eye(3)
    k = vector / angle
    skew = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * skew + (1 - np.cos(angle)) * skew @ skew


@pytest.fixture(scope="module")
def modules():
    return committed_module("puma560"), committed_module("puma560", "casadi")


@pytest.mark.parametrize("angle", ANGLES)
def test_orientation_error_is_the_rotation_vector_of_a_finite_rotation(modules, angle, rng):
    numeric, symbolic = modules
    target = numeric.forward(rng.uniform(-2, 2, 6))
    for _ in range(5):
        axis = rng.normal(size=3)
        vector = angle * axis / np.linalg.norm(axis)
        pose = target.copy()
        pose[:3, :3] = rodrigues(vector) @ target[:3, :3]
        np.testing.assert_allclose(numeric.orientation_error(pose, target), vector, rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.asarray(symbolic.orientation_error(pose, target)).ravel(), vector,
                                   rtol=0, atol=1e-12)


def test_orientation_error_at_a_half_turn_and_numpy_in_batches(modules, rng):
    numeric, symbolic = modules
    axis = np.array([1.0, 2.0, -2.0]) / 3
    for rotation in (rodrigues(np.pi * axis), np.diag([1.0, -1.0, -1.0])):
        for half_turn in (numeric.orientation_error(rotation, np.eye(3)),
                          np.asarray(symbolic.orientation_error(rotation, np.eye(3))).ravel()):
            assert np.linalg.norm(half_turn) == pytest.approx(np.pi, abs=1e-12)
            np.testing.assert_allclose(rodrigues(half_turn), rotation, atol=1e-12)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the converged residual, warning-free
        np.testing.assert_array_equal(numeric.orientation_error(np.eye(3), np.eye(3)), np.zeros(3))
    vectors = rng.normal(size=(50, 3))
    vectors *= (rng.uniform(0, np.pi - 1e-3, 50) / np.linalg.norm(vectors, axis=1))[:, None]
    rotations = np.stack([rodrigues(vector) for vector in vectors])
    np.testing.assert_allclose(numeric.orientation_error(rotations, np.eye(3)), vectors, atol=1e-12)


@pytest.mark.parametrize("name", ["denso_hsr", "spong_scara"])
def test_yaw_error_is_the_angle_of_a_rotation_about_z(name, rng):
    numeric, symbolic = committed_module(name), committed_module(name, "casadi")
    target = numeric.forward(np.array([0.2, -0.4, 10.0, 0.9]))
    for angle in [-3.1, -1.0, -1e-9, 0.0, 0.5, 2.9]:
        pose = target.copy()
        pose[:3, :3] = rodrigues(np.array([0, 0, angle])) @ target[:3, :3]
        assert numeric.yaw_error(pose, target) == pytest.approx(angle, abs=1e-12)
        assert float(symbolic.yaw_error(pose, target)) == pytest.approx(angle, abs=1e-12)
    # Along the arm's own motion: turning psi (about z) by delta changes the yaw by -delta
    # (z3 points down), and the residual agrees with the module's frames.
    q = np.array([0.2, -0.4, 10.0, 0.9])
    moved = q + np.array([0.0, 0.0, 0.0, 0.25])
    expected = numeric.yaw_error(numeric.forward(moved), numeric.forward(q))
    assert abs(expected) == pytest.approx(0.25, abs=1e-12)


def test_position_error_takes_poses_or_positions(modules, rng):
    numeric, symbolic = modules
    a, b = numeric.forward(rng.normal(size=6)), numeric.forward(rng.normal(size=6))
    expected = a[:3, 3] - b[:3, 3]
    np.testing.assert_array_equal(numeric.position_error(a, b), expected)
    np.testing.assert_array_equal(numeric.position_error(a, b[:3, 3]), expected)
    np.testing.assert_array_equal(np.asarray(symbolic.position_error(a, b)).ravel(), expected)
    with pytest.raises(ValueError, match="transform"):
        numeric.position_error(np.zeros(5), b)


def test_casadi_orientation_error_has_finite_exact_derivatives_at_its_zero(modules, rng):
    numeric, symbolic = modules
    q0 = rng.uniform(-1, 1, 6)
    target = numeric.forward(q0)
    q = casadi.SX.sym("q", 6)
    residual = symbolic.orientation_error(symbolic.forward(q), target)
    jacobian = casadi.Function("j", [q], [casadi.jacobian(residual, q)])
    hessian = casadi.Function("h", [q], [casadi.hessian(casadi.sumsqr(residual), q)[0]])
    at_zero = np.asarray(jacobian(q0))
    assert np.isfinite(at_zero).all() and np.isfinite(np.asarray(hessian(q0))).all()
    # At the zero, d(log)/dq is the angular rows of the geometric Jacobian (ω = J_ω q̇).
    np.testing.assert_allclose(at_zero, numeric.jacobian(q0)[3:], atol=1e-12)
    # Away from it, against central finite differences of the NumPy residual.
    q1 = q0 + rng.normal(scale=0.3, size=6)
    step = 1e-6
    columns = [(numeric.orientation_error(numeric.forward(q1 + step * e), target)
                - numeric.orientation_error(numeric.forward(q1 - step * e), target)) / (2 * step)
               for e in np.eye(6)]
    np.testing.assert_allclose(np.asarray(jacobian(q1)), np.stack(columns, axis=1), atol=1e-7)


def test_ik_with_the_public_residuals_reaches_a_pose(modules, rng):
    numeric, symbolic = modules
    goal = numeric.forward(np.array([0.4, 0.6, -0.5, 0.3, 0.8, -0.2]))
    opti = casadi.Opti()
    q = opti.variable(6)
    pose = symbolic.forward(q)
    opti.minimize(casadi.sumsqr(symbolic.position_error(pose, goal))
                  + casadi.sumsqr(symbolic.orientation_error(pose, goal)))
    opti.set_initial(q, [0.3, 0.5, -0.4, 0.2, 0.7, -0.1])
    opti.solver("ipopt", {"expand": True, "print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                          "ipopt.tol": 1e-14})
    reached = numeric.forward(opti.solve().value(q))
    assert np.linalg.norm(numeric.position_error(reached, goal)) < 1e-8
    assert np.linalg.norm(numeric.orientation_error(reached, goal)) < 1e-8
