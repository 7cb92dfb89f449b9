"""Shortest timing of a sampled joint path under tool-speed and joint-rate limits: no solver,
a bound on the tool speed between checkpoints from the NumPy module's Jacobian."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from derive.model.robot import JointType, Robot
from derive.studies.opti_setup import limits_array, modules_for


@dataclass(frozen=True)
class TimeScaling:
    """Shortest timing of a sampled joint path under velocity limits.

    Attributes:
        durations: (K-1,) seconds per segment between consecutive waypoints.
        times: (K,) seconds, cumulative, starting at 0.
        joint_velocities: (K-1, DOF), constant on each segment (rad/s or length unit/s).
        tool_speeds: (K-1, C) tool-point speed (length unit/s) at the C checkpoints of each
            segment, evenly spaced from its start to its end.
        tool_speed_bounds: (K-1,) length unit/s, the bound on the tool-point speed anywhere
            on each segment that the durations keep within ``tool_speed_limit``.
    """

    durations: np.ndarray
    times: np.ndarray
    joint_velocities: np.ndarray
    tool_speeds: np.ndarray
    tool_speed_bounds: np.ndarray


def _path_acceleration_bound(robot: Robot, jacobians: np.ndarray, steps: np.ndarray,
                             reach: float) -> np.ndarray:
    """(K-1,) upper bound of ‖p''(s)‖ on each segment within ``reach`` (in s) of its
    checkpoints: w² D + 2 w v (see :func:`time_scaling`); ``jacobians`` (K-1, C, 6, DOF) at
    the checkpoints, ``steps`` (K-1, DOF) the segments' Δq."""
    revolute = np.array([joint.type is JointType.REVOLUTE for joint in robot.moving_joints])
    axis_lengths = np.where(revolute, np.linalg.norm(jacobians[0, 0, 3:], axis=0),
                            np.linalg.norm(jacobians[0, 0, :3], axis=0))  # ‖u_i‖, constant
    weights = axis_lengths * np.abs(steps)                                  # (K-1, DOF)
    turning, sliding = weights[:, revolute].sum(axis=1), weights[:, ~revolute].sum(axis=1)
    distances = np.zeros(len(steps))
    if revolute.any():
        lever = np.linalg.norm(jacobians[..., :3, revolute], axis=-2) / axis_lengths[revolute]
        distances = lever.max(axis=(1, 2))                                  # D_c, (K-1,)
    safe = np.where(turning > 0, turning, 1.0)
    grown = np.where(turning > 0, (distances + sliding / safe) * np.exp(turning * reach) - sliding / safe,
                     distances + sliding * reach)
    return turning**2 * grown + 2 * turning * sliding


def time_scaling(
    robot: Robot | str | Path,
    waypoints: ArrayLike,
    *,
    tool_speed_limit: float,
    joint_velocity_limits: ArrayLike | None = None,
    checkpoints: int = 17,
) -> TimeScaling:
    """Shortest segment durations along a joint path under tool-speed and joint-rate limits.

    The path is piecewise linear in joint space through ``waypoints``; on segment k,
    q(s) = q_k + s Δq_k for s in [0, 1] is run at the constant joint velocity Δq_k / h_k, so
    the tool-point speed is f_k(s) / h_k with f_k(s) = ‖J_v(q(s)) Δq_k‖ (linear rows of the
    Jacobian). Between checkpoints the speed is bounded, not just sampled: within half a
    spacing δ/2 of a checkpoint f_k exceeds its value there by at most δ/2 · max‖p''‖, and
    the path's tool acceleration p'' = Σ_ij ∂²p/∂q_i∂q_j Δq_i Δq_j is bounded from the
    Jacobian alone. With w = Σ_revolute ‖u_i‖|Δq_i| (u_i the axis, J's angular column),
    v = Σ_prismatic ‖u_i‖|Δq_i| and D the largest distance of the tool point from a revolute
    axis (‖J_v,i‖ / ‖u_i‖), ‖∂²p/∂q_i∂q_j‖ is at most ‖u_i‖‖u_j‖ D for two revolute joints,
    ‖u_i‖‖u_j‖ for a revolute and a prismatic one and 0 for two prismatic ones, so
    ‖p''‖ ≤ w² D + 2 w v. D changes only through the joints after an axis,
    |D'| ≤ w D + v, so within δ/2 of the checkpoints D ≤ (D_c + v/w) e^{w δ/2} − v/w, D_c
    the largest at the checkpoints (Grönwall). The bound F_k = max f_k + δ/2 (w² D + 2 w v)
    therefore holds everywhere on the segment; more ``checkpoints`` make it tighter. Each
    duration is then the smallest one that meets every limit:
    h_k = max(max_j |Δq_kj| / rate_j, F_k / tool_speed_limit), which is the optimum of Σ h_k
    since the segments do not interact.

    Args:
        robot: a Robot, built-in name or robot-file path.
        waypoints: (K, DOF) joint positions, K ≥ 2 (e.g. ``seed_sweep().q``).
        tool_speed_limit: largest tool-point speed, length unit/s.
        joint_velocity_limits: (DOF,) or scalar, largest |q̇_j| (rad/s or length unit/s);
            default: the module's ``VELOCITY_LIMITS`` (none where a joint has none).
        checkpoints: C ≥ 2 evaluation points per segment, its ends included.

    Returns:
        The :class:`TimeScaling`; every limit holds everywhere on the path and on each
        segment one of them (a joint rate, or the tool-speed bound) is active.
    """
    modules = modules_for(robot)
    robot = modules.robot
    path = np.asarray(waypoints, dtype=float)
    if path.ndim != 2 or path.shape[1] != robot.dof or path.shape[0] < 2 or not np.isfinite(path).all():
        raise ValueError(f"waypoints must be a finite (K, {robot.dof}) array with K >= 2, got {path.shape}")
    if not tool_speed_limit > 0:
        raise ValueError(f"tool_speed_limit must be positive, got {tool_speed_limit}")
    rates = limits_array("joint_velocity_limits", joint_velocity_limits,
                    modules.numpy.VELOCITY_LIMITS, robot.dof)
    if checkpoints < 2:
        raise ValueError(f"checkpoints must be at least 2 (the segment's ends), got {checkpoints}")
    steps = np.diff(path, axis=0)
    if not (np.abs(steps).max(axis=1) > 0).all():
        raise ValueError("waypoints must not repeat: segments without motion have no shortest time")
    fractions = np.linspace(0.0, 1.0, checkpoints)
    points = path[:-1, None, :] + fractions[None, :, None] * steps[:, None, :]  # (K-1, C, DOF)
    directions = np.broadcast_to(steps[:, None, :], points.shape)
    jacobians = modules.numpy.jacobian(points)                                # (K-1, C, 6, DOF)
    path_speeds = np.linalg.norm(                                             # f_k(s), (K-1, C)
        np.einsum("kcij,kcj->kci", jacobians[..., :3, :], directions), axis=-1)
    half_spacing = 0.5 / (checkpoints - 1)
    bounds = path_speeds.max(axis=1) + half_spacing * _path_acceleration_bound(
        robot, jacobians, steps, half_spacing)
    durations = np.maximum(np.max(np.abs(steps) / rates, axis=1), bounds / tool_speed_limit)
    return TimeScaling(
        durations=durations, times=np.concatenate([[0.0], np.cumsum(durations)]),
        joint_velocities=steps / durations[:, None], tool_speeds=path_speeds / durations[:, None],
        tool_speed_bounds=bounds / durations,
    )

