"""Inverse kinematics with IPOPT on the generated CasADi ``forward``: the pose residuals are
the generated modules' ``position_error`` and ``orientation_error``, in the directions the arm
controls."""

from __future__ import annotations

from pathlib import Path

import casadi
import numpy as np
from numpy.typing import ArrayLike

from derive.model.robot import Robot
from derive.studies.opti_setup import (SOLVER_OPTIONS, GeneratedModules, OptimizationError,
                                       joint_bounds, modules_for)


class UnreachableTargetError(OptimizationError):
    """No joint vector within the limits reaches the target pose."""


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
    arm, the yaw about z for a SCARA or a planar arm), from ``q0`` and then from up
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
    position_error = modules.casadi.position_error(pose, position) / scale
    rotation_error = casadi.mtimes(axes.T, modules.casadi.orientation_error(pose, rotation))
    opti.minimize(casadi.sumsqr(position_error) + casadi.sumsqr(rotation_error))
    for j in range(robot.dof):
        if np.isfinite(low[j]):
            opti.subject_to(q[j] >= low[j])
        if np.isfinite(high[j]):
            opti.subject_to(q[j] <= high[j])
    opti.solver("ipopt", SOLVER_OPTIONS, {"tol": 1e-16, "acceptable_tol": 1e-14, "max_iter": 300})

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


def _pose_errors(
    modules: GeneratedModules, q: np.ndarray, position: np.ndarray, rotation: np.ndarray,
    axes: np.ndarray,
) -> tuple[float, float]:
    """(position error in length unit, rotation angle in the controlled directions, rad): the
    norms of the NumPy module's residuals, the rotation vector projected on ``axes``."""
    pose = modules.numpy.forward(q)
    position_error = float(np.linalg.norm(modules.numpy.position_error(pose, position)))
    angle_error = float(np.linalg.norm(axes.T @ modules.numpy.orientation_error(pose, rotation)))
    return position_error, angle_error


def _arm_length(modules: GeneratedModules) -> float:
    """A length scale for the position error: the spread of frame origins at q = 0."""
    origins = modules.numpy.transforms(np.zeros(modules.robot.dof))[:, :3, 3]
    return max(float(np.linalg.norm(origins, axis=1).max()), 1e-9)

