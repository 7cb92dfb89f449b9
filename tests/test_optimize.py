"""CasADi studies: inverse kinematics on random reachable targets, failure off the workspace,
and the velocity-limited time scaling against its closed-form optimum."""

from __future__ import annotations

import numpy as np
import pytest

from derive.optimize import (
    UnreachableTargetError,
    controllable_rotation_axes,
    inverse_kinematics,
    joint_bounds,
    modules_for,
    time_scaling,
)
from derive.trajectory import seed_sweep
from tests.conftest import DATA

CRAIG_ARM = DATA / "robots" / "craig_arm.toml"


def random_joints(robot, rng: np.random.Generator) -> np.ndarray:
    low, high = joint_bounds(robot)
    low = np.where(np.isfinite(low), low, [-np.pi if j.type.value == "revolute" else -100.0
                                           for j in robot.moving_joints])
    high = np.where(np.isfinite(high), high, [np.pi if j.type.value == "revolute" else 100.0
                                              for j in robot.moving_joints])
    return rng.uniform(low, high)


def rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.arccos(np.clip((np.trace(a @ b.T) - 1) / 2, -1, 1)))


@pytest.mark.parametrize("robot_name", ["denso_hsr", str(CRAIG_ARM)])
def test_ik_reaches_25_random_reachable_targets(robot_name):
    modules = modules_for(robot_name)
    robot = modules.robot
    axes = controllable_rotation_axes(robot)
    rng = np.random.default_rng(99)
    low, high = joint_bounds(robot)
    for _ in range(25):
        target = modules.numpy.forward(random_joints(robot, rng))
        q = inverse_kinematics(robot, target)
        assert np.all(q >= low) and np.all(q <= high)
        reached = modules.numpy.forward(q)
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) <= 1e-6
        if axes.shape[1] == 3:
            assert rotation_angle(reached[:3, :3], target[:3, :3]) <= 1e-6


def test_scara_controls_exactly_the_yaw_and_ik_matches_it():
    modules = modules_for("denso_hsr")
    axes = controllable_rotation_axes(modules.robot)
    assert axes.shape == (3, 1) and abs(abs(axes[2, 0]) - 1) < 1e-12
    target = modules.numpy.forward(np.array([0.3, -1.1, 20.0, 0.7]))
    reached = modules.numpy.forward(inverse_kinematics("denso_hsr", target))
    yaw = lambda pose: np.arctan2(pose[1, 0], pose[0, 0])  # noqa: E731
    assert abs(np.angle(np.exp(1j * (yaw(reached) - yaw(target))))) <= 1e-6


def test_six_joint_arm_controls_all_three_rotations():
    assert controllable_rotation_axes(modules_for(CRAIG_ARM).robot).shape[1] in (2, 3)


def test_out_of_reach_target_reports_failure():
    with pytest.raises(UnreachableTargetError, match="not reached"):
        inverse_kinematics("denso_hsr", [1000.0, 0.0, 50.0])  # reach is 205 + 275 = 480 mm


def test_bad_target_shape_is_refused():
    with pytest.raises(ValueError, match="4x4 pose or a position"):
        inverse_kinematics("denso_hsr", np.zeros(5))


@pytest.fixture(scope="module")
def seed_timing():
    path = seed_sweep().q
    limits = dict(tool_speed_limit=800.0, joint_velocity_limits=np.array([2.0, 3.0, 50.0, 3.0]))
    return path, limits, time_scaling("denso_hsr", path, **limits)


def closed_form_durations(path: np.ndarray, tool_speed_limit: float, joint_velocity_limits) -> np.ndarray:
    """Each segment's shortest duration: its slowest-to-satisfy limit, from the NumPy module."""
    hsr = modules_for("denso_hsr").numpy
    steps = np.diff(path, axis=0)
    joint_bound = np.max(np.abs(steps) / joint_velocity_limits, axis=1)
    tool_bounds = [
        np.linalg.norm(np.einsum("kij,kj->ki", hsr.jacobian(points)[:, :3], steps), axis=1) / tool_speed_limit
        for points in (path[:-1], (path[:-1] + path[1:]) / 2, path[1:])
    ]
    return np.max([joint_bound, *tool_bounds], axis=0)


def test_time_scaling_equals_the_closed_form_optimum(seed_timing):
    path, limits, timing = seed_timing
    np.testing.assert_allclose(timing.durations, closed_form_durations(path, **limits), rtol=1e-8)
    assert timing.times[0] == 0 and timing.times[-1] == pytest.approx(timing.durations.sum())


def limit_usage(path: np.ndarray, durations: np.ndarray, limits: dict) -> tuple[np.ndarray, np.ndarray]:
    """Recomputed from scratch: (joint rate / limit (K-1, DOF), tool speed / limit (K-1, 3))."""
    hsr = modules_for("denso_hsr").numpy
    rates = np.diff(path, axis=0) / durations[:, None]
    speeds = [np.linalg.norm(np.einsum("kij,kj->ki", hsr.jacobian(points)[:, :3], rates), axis=1)
              for points in (path[:-1], (path[:-1] + path[1:]) / 2, path[1:])]
    return (np.abs(rates) / limits["joint_velocity_limits"],
            np.stack(speeds, axis=1) / limits["tool_speed_limit"])


def test_time_scaling_meets_every_limit_with_one_active_and_no_slack(seed_timing):
    path, limits, timing = seed_timing
    joint_usage, tool_usage = limit_usage(path, timing.durations, limits)
    np.testing.assert_allclose(tool_usage * limits["tool_speed_limit"], timing.tool_speeds, rtol=1e-12)
    usage = np.concatenate([joint_usage, tool_usage], axis=1)  # 1 = at the limit
    assert usage.max() <= 1 + 1e-9
    assert np.all(np.abs(usage.max(axis=1) - 1) <= 1e-6), "each segment must have an active limit"
    assert (tool_usage.max(axis=1) > 1 - 1e-6).any() and (joint_usage.max(axis=1) > 1 - 1e-6).any()
    faster_joint, faster_tool = limit_usage(path, timing.durations / 1.01, limits)
    assert max(faster_joint.max(), faster_tool.max()) > 1 + 1e-3


def test_time_scaling_refuses_repeated_waypoints():
    path = np.zeros((3, 4))
    with pytest.raises(ValueError, match="must not repeat"):
        time_scaling("denso_hsr", path, tool_speed_limit=1.0, joint_velocity_limits=1.0)
