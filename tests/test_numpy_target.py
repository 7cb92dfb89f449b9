"""The committed NumPy module of the Denso HSR against the seed report, roboticstoolbox-python
and finite differences."""

from __future__ import annotations


import numpy as np
import pytest

from derive.model.robot import load_robot
from tests.conftest import REPO, imported_modules
from tests.oracles import toolbox_robot

SEED_T = 0.14  # step 15 of t = 0:0.01:1 (MATLAB is 1-based)
ROTATION_TOL, POSITION_TOL = 5e-5, 5e-4  # the seed prints 4 decimals (seed_step15.json)


def intended_step15() -> np.ndarray:
    """q at step 15 as the seed meant it: phi = -pi/4 sin 2 pi t, theta = pi/2 sin 4 pi t."""
    return np.array([-np.pi / 4 * np.sin(2 * np.pi * SEED_T), np.pi / 2 * np.sin(4 * np.pi * SEED_T), 0, 0])


def assert_close_to_printed(actual: np.ndarray, printed: list[list[float]]) -> None:
    printed = np.asarray(printed)
    np.testing.assert_allclose(actual[:3, :3], printed[:3, :3], rtol=0, atol=ROTATION_TOL)
    np.testing.assert_allclose(actual[:3, 3], printed[:3, 3], rtol=0, atol=POSITION_TOL)
    np.testing.assert_array_equal(actual[3], [0, 0, 0, 1])


def test_seed_step15_transforms_at_the_printed_configuration(hsr, seed_step15):
    q = np.array(seed_step15["configuration_printed"]["q"])
    frames = hsr.transforms(q)
    assert frames.shape == (4, 4, 4)
    for i in range(4):
        assert_close_to_printed(frames[i], seed_step15[f"H_0_{i + 1}"])
    assert_close_to_printed(hsr.forward(q), seed_step15["H_0_4"])


def test_seed_step15_jacobian_at_the_printed_configuration(hsr, seed_step15):
    q = np.array(seed_step15["configuration_printed"]["q"])
    printed = np.array(seed_step15["jacobian_v_over_w"]["J"])
    np.testing.assert_allclose(hsr.jacobian(q), printed, rtol=0, atol=POSITION_TOL)


def test_printed_configuration_is_phi_of_step15_with_theta_left_at_zero(seed_step15):
    q = np.array(seed_step15["configuration_printed"]["q"])
    intended = intended_step15()
    assert q[0] == pytest.approx(intended[0], abs=1e-15)
    assert q[1] == 0 and intended[1] == pytest.approx(1.5429732053, abs=1e-9)


@pytest.fixture(scope="module")
def toolbox_hsr():
    return toolbox_robot(load_robot("denso_hsr"))


def test_intended_step15_against_the_toolbox(hsr, toolbox_hsr):
    q = intended_step15()
    np.testing.assert_allclose(hsr.forward(q), toolbox_hsr.fkine(q).A, rtol=0, atol=1e-9)
    np.testing.assert_allclose(hsr.jacobian(q), toolbox_hsr.jacob0(q), rtol=0, atol=1e-9)


def random_configurations(rng: np.random.Generator, count: int) -> np.ndarray:
    q = rng.uniform(-np.pi, np.pi, size=(count, 4))
    q[:, 2] = rng.uniform(-150, 150, size=count)  # prismatic stroke in mm
    return q


def test_200_random_configurations_against_the_toolbox(hsr, toolbox_hsr, rng):
    configurations = random_configurations(rng, 200)
    frames = hsr.transforms(configurations)
    jacobians = hsr.jacobian(configurations)
    for q, frame, jacobian in zip(configurations, frames, jacobians, strict=True):
        expected_frames = toolbox_hsr.fkine_all(q).A[1:]
        scale = 1 + np.abs(expected_frames).max()
        np.testing.assert_allclose(frame, np.array(expected_frames), rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(jacobian, toolbox_hsr.jacob0(q), rtol=0, atol=1e-12 * scale)


def central_difference(function, q: np.ndarray, step: float) -> np.ndarray:
    """d function / d q_j for each j, stacked on the last axis."""
    columns = []
    for j in range(q.size):
        offset = np.zeros_like(q)
        offset[j] = step
        columns.append((function(q + offset) - function(q - offset)) / (2 * step))
    return np.stack(columns, axis=-1)


def test_jacobian_equals_finite_differences_of_forward(hsr, rng):
    for q in random_configurations(rng, 25):
        jacobian = hsr.jacobian(q)
        linear = central_difference(lambda x: hsr.forward(x)[:3, 3], q, 1e-6)
        np.testing.assert_allclose(jacobian[:3], linear, rtol=0, atol=1e-6)
        rotation = hsr.forward(q)[:3, :3]
        rotation_rate = central_difference(lambda x: hsr.forward(x)[:3, :3], q, 1e-6)
        for j in range(4):
            omega_hat = rotation_rate[..., j] @ rotation.T  # skew(omega) = R_dot R^T
            omega = np.array([omega_hat[2, 1], omega_hat[0, 2], omega_hat[1, 0]])
            np.testing.assert_allclose(omega_hat + omega_hat.T, 0, atol=1e-8)
            np.testing.assert_allclose(jacobian[3:, j], omega, rtol=0, atol=1e-8)


def test_twist_is_jacobian_times_joint_rates(hsr, rng):
    q = random_configurations(rng, 50)
    qd = rng.normal(size=(50, 4))
    expected = np.einsum("nij,nj->ni", hsr.jacobian(q), qd)
    np.testing.assert_allclose(hsr.twist(q, qd), expected, rtol=1e-13, atol=1e-10)
    # broadcasting: one configuration against many rates
    np.testing.assert_allclose(
        hsr.twist(q[0], qd), np.einsum("ij,nj->ni", hsr.jacobian(q[0]), qd), rtol=1e-13, atol=1e-10
    )


@pytest.mark.parametrize("name", ["transforms", "forward", "jacobian"])
def test_batched_calls_equal_the_loop_of_single_calls(hsr, rng, name):
    function = getattr(hsr, name)
    q = random_configurations(rng, 24).reshape(2, 3, 4, 4)
    batched = function(q)
    assert batched.shape[:3] == (2, 3, 4)
    for index in np.ndindex(2, 3, 4):
        np.testing.assert_array_equal(batched[index], function(q[index]))


@pytest.mark.parametrize("shape", [(), (3,), (5,), (2, 3), (4, 2), (1, 4, 1)])
def test_wrong_last_axis_raises_value_error_naming_the_dof(hsr, shape):
    for function in (hsr.transforms, hsr.forward, hsr.jacobian):
        with pytest.raises(ValueError, match=r"\(4,\) or \(\.\.\., 4\)"):
            function(np.zeros(shape))
    with pytest.raises(ValueError, match="qd"):
        hsr.twist(np.zeros(4), np.zeros(shape))


def test_non_numeric_input_raises_type_error(hsr):
    with pytest.raises(TypeError, match="real numeric"):
        hsr.jacobian(np.array(["a", "b", "c", "d"]))
    with pytest.raises(TypeError, match="real numeric"):
        hsr.forward(np.ones(4, dtype=complex))


def test_module_constants(hsr):
    assert hsr.DOF == 4
    assert hsr.JOINT_NAMES == ("phi", "theta", "d1", "psi")
    assert hsr.JOINT_TYPES == ("revolute", "revolute", "prismatic", "revolute")


def test_generated_module_imports_only_numpy_and_the_standard_math_module():
    path = REPO / "generated" / "denso_hsr" / "kinematics_numpy.py"
    source = path.read_text()
    assert imported_modules(path) == {"numpy", "math", "__future__"}
    assert source.startswith("# DO NOT EDIT")
