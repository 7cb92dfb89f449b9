"""CasADi optimization studies on a robot's generated functions: inverse kinematics and
velocity-limited time scaling of a joint path.

Both build ``casadi.Opti`` problems from the robot's generated CasADi module (``forward``,
``jacobian``) and solve them with IPOPT; results are checked against the generated NumPy
module before they are returned. Angles are radians, lengths are the robot file's unit.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path
from types import ModuleType

import casadi
import numpy as np
from numpy.typing import ArrayLike

from derive.render import import_generated
from derive.robot import Robot, load_robot

IPOPT_QUIET = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False}


class OptimizationError(RuntimeError):
    """The solver failed, or its answer does not meet the requested tolerance."""


class UnreachableTargetError(OptimizationError):
    """No joint vector within the limits reaches the target pose."""


@dataclass(frozen=True)
class GeneratedModules:
    """The NumPy and CasADi modules of one robot, rendered in memory."""

    robot: Robot
    numpy: ModuleType
    casadi: ModuleType


def modules_for(robot: Robot | str | Path) -> GeneratedModules:
    """The generated modules of a robot (a Robot, a built-in name or a robot-file path)."""
    loaded = robot if isinstance(robot, Robot) else load_robot(robot)
    return _modules(loaded)


@cache
def _modules(robot: Robot) -> GeneratedModules:
    return GeneratedModules(robot, import_generated(robot, "numpy"), import_generated(robot, "casadi"))


def joint_bounds(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """(low, high), each (DOF,): the file's limits; ±inf where a joint has none."""
    low = np.array([j.limits[0] if j.limits else -np.inf for j in robot.moving_joints])
    high = np.array([j.limits[1] if j.limits else np.inf for j in robot.moving_joints])
    return low, high


def controllable_rotation_axes(robot: Robot, samples: int = 8) -> np.ndarray:
    """Orthonormal basis (3, k) of the orientation directions the arm can control.

    k = 3 when the angular rows of J have full rank somewhere (a 6-joint arm); for arms whose
    joint axes keep one fixed direction (a SCARA: every axis is ±z) it is that direction,
    k = 1; k = 0 when the rotations the arm can make depend on its configuration in a way
    a fixed set of directions cannot describe, or when it cannot rotate at all.
    """
    modules = modules_for(robot)
    rng = np.random.default_rng(0)
    low, high = joint_bounds(robot)
    q = rng.uniform(np.maximum(low, -np.pi), np.minimum(high, np.pi), size=(samples, robot.dof))
    angular = modules.numpy.jacobian(q)[:, 3:, :]  # (samples, 3, DOF)
    stacked = np.concatenate(list(angular), axis=1)  # (3, samples * DOF)
    directions, singular, _ = np.linalg.svd(stacked)
    rank = int((singular > 1e-9 * max(singular.max(initial=0.0), 1.0)).sum())
    if rank == 3 or rank == 0:
        return directions[:, :rank]
    basis = directions[:, :rank]
    per_sample = [np.linalg.matrix_rank(a, tol=1e-9) for a in angular]
    return basis if max(per_sample) == rank else directions[:, :0]


def inverse_kinematics(
    robot: Robot | str | Path,
    target: ArrayLike,
    q0: ArrayLike | None = None,
    *,
    tolerance: float = 1e-6,
    restarts: int = 8,
) -> np.ndarray:
    """Joint vector that reaches a target pose, within the file's joint limits (IPOPT).

    Minimises the position error, scaled by the arm's size, plus the rotation error in the
    directions the arm controls (:func:`controllable_rotation_axes`: all three for a 6-joint
    arm, the yaw about z for a SCARA, none for a planar 2R), from ``q0`` and then from up
    to ``restarts`` seeded random starts within the limits, until one meets ``tolerance``.

    Args:
        robot: a Robot, built-in name or robot-file path.
        target: 4x4 homogeneous pose of the last frame in the base frame, or a position (3,).
        q0: (DOF,) initial guess; default: the middle of the limits (0 where unlimited).
        tolerance: largest accepted position error (length unit) and rotation error
            (radians, in the controlled directions).

    Returns:
        q, shape (DOF,).

    Raises:
        UnreachableTargetError: no start reaches the target within ``tolerance``.

    Example:
        >>> q = inverse_kinematics("denso_hsr", [300.0, 200.0, 60.0])
        >>> bool(np.allclose(modules_for("denso_hsr").numpy.forward(q)[:3, 3], [300, 200, 60]))
        True
    """
    modules = modules_for(robot)
    robot = modules.robot
    target = np.asarray(target, dtype=float)
    if target.shape not in ((4, 4), (3,)):
        raise ValueError(f"target must be a 4x4 pose or a position of shape (3,), got {target.shape}")
    position = target[:3, 3] if target.shape == (4, 4) else target
    axes = controllable_rotation_axes(robot) if target.shape == (4, 4) else np.zeros((3, 0))
    rotation = target[:3, :3] if target.shape == (4, 4) else np.eye(3)
    low, high = joint_bounds(robot)
    scale = _arm_length(modules)

    opti = casadi.Opti()
    q = opti.variable(robot.dof)
    pose = modules.casadi.forward(q)
    position_error = (pose[:3, 3] - position) / scale
    rotation_error = _rotation_error(pose[:3, :3], rotation, axes)
    opti.minimize(casadi.sumsqr(position_error) + casadi.sumsqr(rotation_error))
    for j in range(robot.dof):
        if np.isfinite(low[j]):
            opti.subject_to(q[j] >= low[j])
        if np.isfinite(high[j]):
            opti.subject_to(q[j] <= high[j])
    opti.solver("ipopt", IPOPT_QUIET, {"tol": 1e-16, "acceptable_tol": 1e-14, "max_iter": 300})

    rng = np.random.default_rng(12345)
    starts = [_initial_guess(q0, low, high, robot.dof)]
    starts += [rng.uniform(np.maximum(low, -np.pi), np.minimum(high, np.pi)) for _ in range(restarts)]
    best = None
    for start in starts:
        opti.set_initial(q, start)
        try:
            solution = opti.solve()
            candidate = np.asarray(solution.value(q), dtype=float).reshape(robot.dof)
        except RuntimeError:
            candidate = np.asarray(opti.debug.value(q), dtype=float).reshape(robot.dof)
        candidate = np.clip(candidate, low, high)
        errors = _pose_errors(modules, candidate, position, rotation, axes)
        if best is None or max(errors) < max(best[1]):
            best = (candidate, errors)
        if max(errors) <= tolerance:
            return candidate
    assert best is not None
    raise UnreachableTargetError(
        f"{robot.name}: target not reached within {tolerance:g} from {len(starts)} starts "
        f"(best: position error {best[1][0]:.3g} {robot.length_unit}, rotation error "
        f"{best[1][1]:.3g} rad); it is out of reach or outside the joint limits"
    )


def _initial_guess(q0: ArrayLike | None, low: np.ndarray, high: np.ndarray, dof: int) -> np.ndarray:
    if q0 is not None:
        guess = np.asarray(q0, dtype=float)
        if guess.shape != (dof,):
            raise ValueError(f"q0 must have shape ({dof},), got {guess.shape}")
        return guess
    middle = np.zeros(dof)
    bounded = np.isfinite(low) & np.isfinite(high)
    middle[bounded] = (low[bounded] + high[bounded]) / 2
    return np.clip(middle, low, high)


def _rotation_error(rotation: casadi.MX, target: np.ndarray, axes: np.ndarray) -> casadi.MX:
    """Residual of M = R Rtᵀ (base frame) in the controlled directions; zero only at R = Rt.

    All three directions: the entries of M − I. One direction a: (sin Δ, 1 − cos Δ) of the
    rotation about a. Two: the two components of vee(skew M) (sin of the angle errors).
    """
    relative = rotation @ target.T
    if axes.shape[1] == 3:
        return casadi.reshape(relative - casadi.DM.eye(3), 9, 1)
    vee = 0.5 * casadi.vertcat(
        relative[2, 1] - relative[1, 2], relative[0, 2] - relative[2, 0], relative[1, 0] - relative[0, 1]
    )
    if axes.shape[1] == 1:
        _, _, rows = np.linalg.svd(axes.T)
        b, c = rows[1], rows[2]  # orthonormal to the axis
        cosine = 0.5 * (casadi.dot(b, relative @ b) + casadi.dot(c, relative @ c))
        return casadi.vertcat(casadi.dot(axes[:, 0], vee), 1 - cosine)
    return casadi.mtimes(axes.T, vee) if axes.shape[1] else casadi.MX.zeros(0, 1)


def _pose_errors(
    modules: GeneratedModules, q: np.ndarray, position: np.ndarray, rotation: np.ndarray,
    axes: np.ndarray,
) -> tuple[float, float]:
    """(position error in length unit, largest rotation-angle error in the controlled axes)."""
    pose = modules.numpy.forward(q)
    position_error = float(np.linalg.norm(pose[:3, 3] - position))
    relative = pose[:3, :3] @ rotation.T
    vee = 0.5 * np.array([relative[2, 1] - relative[1, 2], relative[0, 2] - relative[2, 0],
                          relative[1, 0] - relative[0, 1]])
    cosine = (np.trace(relative) - 1) / 2
    angle_error = 0.0
    if axes.shape[1] == 3:
        angle_error = float(np.arctan2(np.linalg.norm(vee), cosine))
    elif axes.shape[1]:
        angle_error = float(np.abs(np.arcsin(np.clip(axes.T @ vee, -1, 1))).max())
        if cosine < 0:  # a half-turn off: sin is small, the angle is not
            angle_error = float(np.pi - angle_error)
    return position_error, angle_error


def _arm_length(modules: GeneratedModules) -> float:
    """A length scale for the position error: the spread of frame origins at q = 0."""
    origins = modules.numpy.transforms(np.zeros(modules.robot.dof))[:, :3, 3]
    return max(float(np.linalg.norm(origins, axis=1).max()), 1e-9)


@dataclass(frozen=True)
class TimeScaling:
    """Shortest timing of a sampled joint path under velocity limits.

    Attributes:
        durations: (K-1,) seconds per segment between consecutive waypoints.
        times: (K,) seconds, cumulative, starting at 0.
        joint_velocities: (K-1, DOF), constant on each segment (rad/s or length unit/s).
        tool_speeds: (K-1, 3) tool-point speed (length unit/s) at the start, middle and end
            of each segment.
    """

    durations: np.ndarray
    times: np.ndarray
    joint_velocities: np.ndarray
    tool_speeds: np.ndarray


def time_scaling(
    robot: Robot | str | Path,
    waypoints: ArrayLike,
    *,
    tool_speed_limit: float,
    joint_velocity_limits: ArrayLike,
) -> TimeScaling:
    """Shortest segment durations along a joint path under tool-speed and joint-rate limits.

    The path is piecewise linear in joint space through ``waypoints``; on segment k the
    joint velocity is constant, (q_{k+1} − q_k)/h_k, and the tool-point speed
    ‖J_v(q) q̇‖ (linear rows of the Jacobian) is limited at the segment's start, middle and
    end. An ``Opti`` problem minimises Σ h_k subject to every limit (IPOPT).

    Args:
        robot: a Robot, built-in name or robot-file path.
        waypoints: (K, DOF) joint positions, K ≥ 2 (e.g. ``seed_sweep().q``).
        tool_speed_limit: largest tool-point speed, length unit/s.
        joint_velocity_limits: (DOF,) or scalar, largest |q̇_j| (rad/s or length unit/s).

    Returns:
        The :class:`TimeScaling`; every limit holds and on each segment at least one is active.
    """
    modules = modules_for(robot)
    robot = modules.robot
    path = np.asarray(waypoints, dtype=float)
    if path.ndim != 2 or path.shape[1] != robot.dof or path.shape[0] < 2 or not np.isfinite(path).all():
        raise ValueError(f"waypoints must be a finite (K, {robot.dof}) array with K >= 2, got {path.shape}")
    rates = np.broadcast_to(np.asarray(joint_velocity_limits, dtype=float), (robot.dof,))
    if not (np.all(rates > 0) and tool_speed_limit > 0):
        raise ValueError("tool_speed_limit and joint_velocity_limits must be positive")
    steps = np.diff(path, axis=0)
    moving = np.abs(steps).max(axis=1) > 0
    if not moving.all():
        raise ValueError("waypoints must not repeat: segments without motion have no shortest time")
    checkpoints = np.stack([path[:-1], (path[:-1] + path[1:]) / 2, path[1:]], axis=1)  # (K-1, 3, DOF)

    opti = casadi.Opti()
    durations = opti.variable(steps.shape[0])
    opti.minimize(casadi.sum1(durations))
    for k, step in enumerate(steps):
        for j in np.flatnonzero(step):
            opti.subject_to(abs(step[j]) <= rates[j] * durations[k])
        for point in checkpoints[k]:
            tool_step = np.asarray(modules.casadi.jacobian(point))[:3] @ step
            opti.subject_to(float(np.linalg.norm(tool_step)) <= tool_speed_limit * durations[k])
    opti.set_initial(durations, 2 * np.max(np.abs(steps) / rates, axis=1))
    # No relaxation of the inequalities: the returned timing must satisfy every limit.
    opti.solver("ipopt", IPOPT_QUIET, {"tol": 1e-12, "bound_relax_factor": 0.0, "max_iter": 500})
    try:
        solution = opti.solve()
    except RuntimeError as error:
        raise OptimizationError(f"{robot.name}: time scaling failed: {error}") from None
    h = np.asarray(solution.value(durations), dtype=float).reshape(-1)
    joint_velocities = steps / h[:, None]
    tool_speeds = np.linalg.norm(
        np.einsum("kpij,kj->kpi", modules.numpy.jacobian(checkpoints)[..., :3, :], joint_velocities), axis=-1
    )
    return TimeScaling(
        durations=h, times=np.concatenate([[0.0], np.cumsum(h)]),
        joint_velocities=joint_velocities, tool_speeds=tool_speeds,
    )
