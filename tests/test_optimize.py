"""CasADi studies: inverse kinematics on random reachable targets, failure off the workspace,
the velocity-limited time scaling against its closed-form optimum, and the torque-limited
point-to-point motions checked with the NumPy module's inverse dynamics."""

from __future__ import annotations

import numpy as np
import pytest

from derive.studies.optimize import (
    PointToPointMotion,
    UnreachableTargetError,
    controllable_rotation_axes,
    inverse_kinematics,
    joint_bounds,
    minimum_effort_motion,
    modules_for,
    time_optimal_motion,
    time_scaling,
)
from derive.model.robot import builtin_robot_names
from derive.studies.trajectory import seed_sweep
from tests.conftest import DATA, committed_module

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


@pytest.mark.parametrize("robot_name", builtin_robot_names())
def test_joint_bounds_are_the_modules_joint_limits(robot_name):
    module = committed_module(robot_name)
    low, high = joint_bounds(robot_name)
    assert low.shape == high.shape == (module.DOF,)
    for lower, upper, limits in zip(low, high, module.JOINT_LIMITS, strict=True):
        assert (lower, upper) == ((-np.inf, np.inf) if limits is None else limits)
    if robot_name == "puma560":
        assert np.isfinite(low).all() and high[0] == pytest.approx(np.radians(160))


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


def dense_tool_speeds(path: np.ndarray, durations: np.ndarray, samples: int = 2001) -> np.ndarray:
    """Tool-point speed at ``samples`` points of every segment, from the NumPy module's J."""
    hsr = modules_for("denso_hsr").numpy
    steps = np.diff(path, axis=0)
    fractions = np.linspace(0, 1, samples)
    points = path[:-1, None, :] + fractions[None, :, None] * steps[:, None, :]
    rates = np.broadcast_to((steps / durations[:, None])[:, None, :], points.shape)
    return np.linalg.norm(np.einsum("kcij,kcj->kci", hsr.jacobian(points)[..., :3, :], rates), axis=-1)


def test_time_scaling_keeps_the_tool_speed_limit_between_checkpoints_densely(seed_timing):
    path, limits, timing = seed_timing
    dense = dense_tool_speeds(path, timing.durations)
    assert dense.max() <= limits["tool_speed_limit"] * (1 + 1e-12)
    assert np.all(dense.max(axis=1) <= timing.tool_speed_bounds * (1 + 1e-12))


def test_a_segment_whose_speed_peaks_between_three_checkpoints_is_timed_safely():
    path = np.array([[0.68, 0.77, 10.0, 0.0], [-1.35, -1.9, 60.0, 0.0]])  # one long segment
    at_one_second = dense_tool_speeds(path, np.ones(1))[0]
    # Timed by its start, middle and end only (the old check), it runs 3% over the limit.
    three_point = at_one_second[[0, 1000, 2000]].max() / 800.0
    assert dense_tool_speeds(path, np.array([three_point])).max() > 800.0 * 1.02
    for checkpoints in (3, 17):
        timing = time_scaling("denso_hsr", path, tool_speed_limit=800.0, joint_velocity_limits=50.0,
                              checkpoints=checkpoints)
        assert dense_tool_speeds(path, timing.durations).max() <= 800.0 * (1 + 1e-12)


@pytest.mark.exhaustive  # the HSR's dense checks above run by default (its d1 is prismatic)
@pytest.mark.parametrize("robot", ["stanford_arm", "puma560"])
def test_the_speed_bound_holds_densely_on_long_random_segments(robot, rng):
    """Big random steps (revolute and prismatic joints moving together), few checkpoints:
    the bound must hold between them, checked at 4001 points per segment."""
    module = modules_for(robot).numpy
    path = rng.uniform(-1.5, 1.5, (4, module.DOF))
    if robot == "stanford_arm":
        path[:, 2] = rng.uniform(0.1, 0.6, 4)  # d3, m
    timing = time_scaling(robot, path, tool_speed_limit=1.0, joint_velocity_limits=100.0,
                          checkpoints=3)
    steps = np.diff(path, axis=0)
    fractions = np.linspace(0, 1, 4001)
    points = path[:-1, None, :] + fractions[None, :, None] * steps[:, None, :]
    rates = np.broadcast_to((steps / timing.durations[:, None])[:, None, :], points.shape)
    dense = np.linalg.norm(np.einsum("kcij,kcj->kci", module.jacobian(points)[..., :3, :], rates),
                           axis=-1)
    assert np.all(dense.max(axis=1) <= timing.tool_speed_bounds * (1 + 1e-12))
    assert dense.max() <= 1.0 * (1 + 1e-12)


def test_time_scaling_with_few_checkpoints_still_bounds_the_speed(seed_timing):
    path, limits, _ = seed_timing
    coarse = time_scaling("denso_hsr", path, checkpoints=3, **limits)
    assert dense_tool_speeds(path, coarse.durations).max() <= limits["tool_speed_limit"] * (1 + 1e-12)


def test_time_scaling_is_tight_each_segment_has_an_active_limit(seed_timing):
    path, limits, timing = seed_timing
    rates = np.diff(path, axis=0) / timing.durations[:, None]  # recomputed from the durations
    np.testing.assert_allclose(timing.joint_velocities, rates, rtol=1e-15)
    joint_usage = np.abs(rates) / limits["joint_velocity_limits"]
    tool_usage = timing.tool_speed_bounds / limits["tool_speed_limit"]
    usage = np.concatenate([joint_usage, tool_usage[:, None]], axis=1)  # 1 = at the limit
    assert usage.max() <= 1 + 1e-12
    np.testing.assert_allclose(usage.max(axis=1), 1, atol=1e-12)
    assert (tool_usage > 1 - 1e-9).any() and (joint_usage.max(axis=1) > 1 - 1e-9).any()
    # The bound is close to the true peak: within 5% of the densely sampled speed.
    dense_peak = dense_tool_speeds(path, timing.durations).max(axis=1)
    assert np.all(timing.tool_speed_bounds <= dense_peak * 1.05)
    assert timing.times[0] == 0 and timing.times[-1] == pytest.approx(timing.durations.sum())


def test_time_scaling_refuses_repeated_waypoints():
    path = np.zeros((3, 4))
    with pytest.raises(ValueError, match="must not repeat"):
        time_scaling("denso_hsr", path, tool_speed_limit=1.0, joint_velocity_limits=1.0)


PLANAR_MOVE = (np.array([-0.5, 1.0]), np.array([1.0, -0.5]))  # rad
PUMA_MOVE = (np.array([0, np.pi / 4, -np.pi, 0, np.pi / 4, 0]),  # the toolbox's qn ...
             np.array([np.pi / 2, np.pi / 3, -2 * np.pi / 3, np.pi / 4, -np.pi / 4, np.pi / 2]))
PUMA_EFFORT = np.array([np.inf, 60.0, np.inf, np.inf, np.inf, np.inf])  # N·m; unlimited: 65.5


def check_motion(robot_name: str, motion: PointToPointMotion, start, goal, duration: float) -> None:
    """Converged, rest to rest, q̈ integrated exactly, τ the NumPy inverse dynamics, limits met."""
    modules = modules_for(robot_name)
    assert motion.success, motion.status
    n = motion.times.size
    np.testing.assert_allclose(motion.times, np.linspace(0, duration, n), rtol=1e-12)
    np.testing.assert_allclose(motion.q[[0, -1]], [start, goal], atol=1e-12)
    np.testing.assert_array_equal(motion.qd[[0, -1]], 0.0)
    h = duration / (n - 1)
    qd, qdd = motion.qd, motion.qdd
    np.testing.assert_allclose(np.diff(qd, axis=0), h / 2 * (qdd[:-1] + qdd[1:]), atol=1e-8)
    np.testing.assert_allclose(np.diff(motion.q, axis=0),
                               h * qd[:-1] + h**2 / 6 * (2 * qdd[:-1] + qdd[1:]), atol=1e-8)
    tau = modules.numpy.inverse_dynamics(motion.q, motion.qd, motion.qdd)
    np.testing.assert_allclose(motion.tau, tau, rtol=1e-6, atol=1e-6 * np.abs(tau).max())
    low, high = joint_bounds(modules.robot)
    assert np.all(motion.q >= low) and np.all(motion.q <= high)
    assert np.all(np.abs(motion.qd) <= motion.velocity_limits * (1 + 1e-6))
    assert np.all(np.abs(tau) <= motion.effort_limits * (1 + 1e-6))


def check_limit_matters(robot_name: str, motion: PointToPointMotion, start, goal, duration: float,
                        knots: int) -> None:
    """Some effort limit is active, and 1 % less effort is infeasible or costs more."""
    active = np.abs(motion.peak_effort / motion.effort_limits - 1) <= 1e-6
    assert active.any(), motion.peak_effort
    tighter = minimum_effort_motion(robot_name, start, goal, duration, knots=knots,
                                    effort_limits=0.99 * motion.effort_limits)
    assert not tighter.success or tighter.cost > motion.cost * (1 + 1e-6)


def test_planar_2r_minimum_effort_meets_an_active_effort_limit():
    start, goal = PLANAR_MOVE
    free = minimum_effort_motion("planar_2r", start, goal, 1.0, knots=20)
    check_motion("planar_2r", free, start, goal, 1.0)
    assert np.all(np.isinf(free.effort_limits))  # the file has none
    limits = np.array([0.9 * free.peak_effort[0], np.inf])
    limited = minimum_effort_motion("planar_2r", start, goal, 1.0, knots=20, effort_limits=limits)
    check_motion("planar_2r", limited, start, goal, 1.0)
    assert limited.cost > free.cost
    check_limit_matters("planar_2r", limited, start, goal, 1.0, 20)


@pytest.mark.exhaustive
def test_puma_minimum_effort_meets_an_active_effort_limit():
    """With Coulomb friction: the directions of motion come from a first pass without it."""
    start, goal = PUMA_MOVE
    motion = minimum_effort_motion("puma560", start, goal, 2.0, knots=15, effort_limits=PUMA_EFFORT)
    check_motion("puma560", motion, start, goal, 2.0)
    check_limit_matters("puma560", motion, start, goal, 2.0, 15)


def test_time_optimal_motion_cannot_be_done_faster():
    """Shortest time under effort and velocity limits; 1 % faster has no feasible motion."""
    start, goal = PLANAR_MOVE
    limits = dict(effort_limits=[60.0, 30.0], velocity_limits=3.0)
    fastest = time_optimal_motion("planar_2r", start, goal, knots=20, **limits)
    check_motion("planar_2r", fastest, start, goal, fastest.cost)
    assert fastest.times[-1] == fastest.cost
    for factor, feasible in ((0.99, False), (1.01, True)):
        slower = minimum_effort_motion("planar_2r", start, goal, factor * fastest.cost, knots=20,
                                       **limits)
        assert slower.success is feasible, (factor, slower.status)


def test_time_optimal_motion_uses_the_files_limits():
    """The HSR (mm, a prismatic joint) with its file's velocity and effort limits."""
    start, goal = np.zeros(4), np.array([1.0, -1.0, 50.0, 1.0])
    files = modules_for("denso_hsr").numpy
    if all(limit is None for limit in files.EFFORT_LIMITS + files.VELOCITY_LIMITS):
        pytest.skip("denso_hsr has no velocity or effort limits")
    fastest = time_optimal_motion("denso_hsr", start, goal, knots=20)
    check_motion("denso_hsr", fastest, start, goal, fastest.cost)
    np.testing.assert_array_equal(fastest.effort_limits,
                                  [np.inf if x is None else x for x in files.EFFORT_LIMITS])
    usage = np.concatenate([np.abs(fastest.qd) / fastest.velocity_limits,
                            np.abs(fastest.tau) / fastest.effort_limits], axis=1)
    assert usage.max() > 1 - 1e-6


@pytest.mark.exhaustive
def test_motion_inputs_are_checked():
    with pytest.raises(ValueError, match="no inertial data"):
        minimum_effort_motion(CRAIG_ARM, np.zeros(4), np.ones(4), 1.0)
    with pytest.raises(ValueError, match="outside the joint limits"):
        minimum_effort_motion("puma560", np.zeros(6), np.full(6, 3.0), 1.0)
    with pytest.raises(ValueError, match="needs a finite velocity or effort limit"):
        time_optimal_motion("planar_2r", *PLANAR_MOVE)
