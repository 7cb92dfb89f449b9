"""CasADi optimization studies on a robot's generated functions: inverse kinematics,
velocity-limited time scaling of a joint path, and torque-limited point-to-point motion.

Inverse kinematics and the motions build ``casadi.Opti`` problems from the robot's generated
CasADi module (``forward``, ``inverse_dynamics``) and solve them with IPOPT, expanded to SX
(:data:`SOLVER_OPTIONS`); the time scaling needs no solver (its segments are independent)
and uses the NumPy module's ``jacobian`` and ``tool_acceleration``. Results are checked
against the generated NumPy module before they are returned. Angles are radians, lengths are the
robot file's unit, torques and forces SI (N·m, N).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path
from types import ModuleType

import casadi
import numpy as np
from numpy.typing import ArrayLike

from derive.output.render import import_targets
from derive.model.robot import JointType, Robot, load_robot

IPOPT_QUIET = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False}
SOLVER_OPTIONS = {**IPOPT_QUIET, "expand": True}
"""Options of every Opti solver derive sets up: quiet, and ``expand`` so the MX graph of the
generated SX Functions is evaluated as one SX graph (8–24× cheaper per call; always safe,
since every generated Function is SX)."""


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
    modules = import_targets(robot, ["numpy", "casadi"])
    return GeneratedModules(robot, modules["numpy"], modules["casadi"])


def joint_bounds(robot: Robot | str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The joint-position limits as two arrays for ``Opti`` bounds or ``numpy.clip``.

    Args:
        robot: a Robot, built-in name or robot-file path.

    Returns:
        (low, high), each (DOF,) float64 in JOINT_NAMES order: the robot file's limits, as
        the generated module's ``JOINT_LIMITS`` holds them (rad for revolute joints, the
        length unit for prismatic ones); -inf / +inf for a joint without limits. Read from
        the file: nothing is derived.

    Example:
        >>> low, high = joint_bounds("puma560")
        >>> bool(np.isclose(high[0], np.radians(160)))
        True
    """
    loaded = robot if isinstance(robot, Robot) else load_robot(robot)
    limits = [joint.limits for joint in loaded.moving_joints]
    low = np.array([-np.inf if pair is None else float(pair[0]) for pair in limits], dtype=float)
    high = np.array([np.inf if pair is None else float(pair[1]) for pair in limits], dtype=float)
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
    rates = _limits("joint_velocity_limits", joint_velocity_limits,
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


LIMIT_TOLERANCE = 1e-6
"""Largest accepted limit excess (relative to the limit) and dynamics mismatch of a motion."""


@dataclass(frozen=True)
class PointToPointMotion:
    """A rest-to-rest joint motion at N knots and the joint torques that drive it.

    Between knots q̈ is linear, so q̇ and q are its exact integrals (quadratic, cubic).

    Attributes:
        times: (N,) s, from 0 to the duration.
        q: (N, DOF) joint positions, rad (revolute) or length unit (prismatic).
        qd: (N, DOF) joint velocities, per s.
        qdd: (N, DOF) joint accelerations, per s².
        tau: (N, DOF) the solver's τ = inverse_dynamics(q, q̇, q̈), N·m (revolute) or N.
        cost: the minimised objective: ∫ ‖τ‖² dt (trapezoidal, N²·m²·s) or the duration, s.
        status: IPOPT's return status, e.g. ``"Solve_Succeeded"``.
        velocity_limits: (DOF,) the |q̇| limits applied (rad/s or length unit/s; inf: none).
        effort_limits: (DOF,) the |τ| limits applied (N·m or N; inf: none).
        max_violation: the largest excess over a position, velocity or effort limit at the
            knots, relative to the limit (positions: to the joint's range), with τ recomputed
            by the NumPy module; 0 when every limit holds.
        dynamics_error: max |τ_NumPy − τ| over the knots, relative to max |τ_NumPy|.
    """

    times: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    cost: float
    status: str
    velocity_limits: np.ndarray
    effort_limits: np.ndarray
    max_violation: float
    dynamics_error: float

    @property
    def success(self) -> bool:
        """IPOPT converged and the NumPy check found the limits and the dynamics met."""
        converged = self.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        return converged and max(self.max_violation, self.dynamics_error) <= LIMIT_TOLERANCE

    @property
    def peak_effort(self) -> np.ndarray:
        """(DOF,) max |τ| per joint over the knots, N·m or N."""
        return np.abs(self.tau).max(axis=0)


def minimum_effort_motion(
    robot: Robot | str | Path,
    start: ArrayLike,
    goal: ArrayLike,
    duration: float,
    *,
    knots: int = 40,
    velocity_limits: ArrayLike | None = None,
    effort_limits: ArrayLike | None = None,
) -> PointToPointMotion:
    """Rest-to-rest motion from ``start`` to ``goal`` in ``duration`` minimising ∫ ‖τ‖² dt.

    Direct collocation on the generated CasADi ``inverse_dynamics``: the knots' q, q̇, q̈
    are the variables, τ is computed from them, and q̈ is linear between knots (q̇ and q
    integrate it exactly). The file's joint limits hold at every knot, and so do the
    velocity and effort limits (the file's ``VELOCITY_LIMITS`` and ``EFFORT_LIMITS``, or the
    ones given here). IPOPT solves it with the Functions expanded to SX. A robot with
    Coulomb friction (discontinuous at q̇ = 0) is solved twice: without the Coulomb term,
    then with it and each joint's direction of motion at each knot kept from that first
    solution, so the answer is a local optimum of the exact model. The result is then
    checked with the NumPy module (``max_violation``, ``dynamics_error``; see ``success``).

    Args:
        robot: a Robot with dynamics, built-in name or robot-file path.
        start, goal: (DOF,) joint positions, rad or length unit, within the joint limits.
        duration: s.
        knots: N ≥ 3 knots, evenly spaced from 0 to ``duration``.
        velocity_limits: scalar or (DOF,) |q̇| limits, rad/s or length unit/s (inf: none);
            default the file's.
        effort_limits: scalar or (DOF,) |τ| limits, N·m or N (inf: none); default the file's.

    Returns:
        The :class:`PointToPointMotion` (``cost`` = ∫ ‖τ‖² dt); check ``success``.

    Example:
        >>> motion = minimum_effort_motion("planar_2r", [0.0, 0.0], [1.0, 0.5], 1.0, knots=20)
        >>> motion.success, motion.q.shape
        (True, (20, 2))
    """
    if not duration > 0:
        raise ValueError(f"duration must be positive, got {duration}")
    return _point_to_point(robot, start, goal, duration, knots, velocity_limits, effort_limits)


def time_optimal_motion(
    robot: Robot | str | Path,
    start: ArrayLike,
    goal: ArrayLike,
    *,
    knots: int = 40,
    velocity_limits: ArrayLike | None = None,
    effort_limits: ArrayLike | None = None,
    duration_guess: float = 1.0,
) -> PointToPointMotion:
    """Shortest rest-to-rest motion from ``start`` to ``goal`` under velocity and effort limits.

    The problem of :func:`minimum_effort_motion` with the duration free and minimised (a
    local optimum, as IPOPT finds it); at least one velocity or effort limit must be finite.
    ``duration_guess`` (s) starts IPOPT.

    Returns:
        The :class:`PointToPointMotion` (``cost`` = its duration in s); check ``success``.
    """
    if not duration_guess > 0:
        raise ValueError(f"duration_guess must be positive, got {duration_guess}")
    return _point_to_point(robot, start, goal, None, knots, velocity_limits, effort_limits,
                           duration_guess)


def _point_to_point(
    robot: Robot | str | Path, start: ArrayLike, goal: ArrayLike, duration: float | None,
    knots: int, velocity_limits: ArrayLike | None, effort_limits: ArrayLike | None,
    duration_guess: float | None = None,
) -> PointToPointMotion:
    """Both studies: fixed ``duration`` (minimum effort) or ``None`` (minimum time)."""
    modules = modules_for(robot)
    robot = modules.robot
    if not robot.has_dynamics:
        raise ValueError(f"{robot.name}: the robot file has no inertial data (no dynamics)")
    if isinstance(knots, bool) or not isinstance(knots, int) or knots < 3:
        raise ValueError(f"knots must be an integer >= 3, got {knots!r}")
    low, high = joint_bounds(robot)
    ends = []
    for label, value in (("start", start), ("goal", goal)):
        point = np.asarray(value, dtype=float)
        if point.shape != (robot.dof,) or not np.isfinite(point).all():
            raise ValueError(f"{label} must be a finite array of shape ({robot.dof},), "
                             f"got {point.shape}")
        if np.any(point < low) or np.any(point > high):
            raise ValueError(f"{label} is outside the joint limits")
        ends.append(point)
    rate = _limits("velocity_limits", velocity_limits, modules.casadi.VELOCITY_LIMITS, robot.dof)
    effort = _limits("effort_limits", effort_limits, modules.casadi.EFFORT_LIMITS, robot.dof)
    if duration is None and not (np.isfinite(rate).any() or np.isfinite(effort).any()):
        raise ValueError("a time-optimal motion needs a finite velocity or effort limit")
    problem = _Collocation(modules, ends[0], ends[1], knots, rate, effort)
    guess = _rest_to_rest_guess(ends[0], ends[1], knots, duration or duration_guess)
    viscous, has_coulomb = _viscous_friction(modules.casadi)
    directions = None
    if has_coulomb:  # first without the Coulomb term, to find the directions of motion
        guess = problem.solve(duration, guess, viscous_only=viscous)[0]
        directions = np.where(np.abs(guess[2]) > 1e-9, np.sign(guess[2]), 0.0)
    values, cost, status = problem.solve(duration, guess, directions=directions)
    return _checked_motion(modules, values, cost, status, rate, effort)


def _limits(name: str, given: ArrayLike | None, from_file: tuple, dof: int) -> np.ndarray:
    """(DOF,) positive limits, inf where there is none: the given ones or the file's."""
    if given is None:
        return np.array([np.inf if value is None else float(value) for value in from_file])
    values = np.broadcast_to(np.asarray(given, dtype=float), (dof,)).copy()
    if not np.all(values > 0):
        raise ValueError(f"{name} must be positive (inf for none), got {values}")
    return values


def _rest_to_rest_guess(start: np.ndarray, goal: np.ndarray, knots: int, duration: float) -> tuple:
    """(duration, q, q̇, q̈), each (DOF, N): the quintic rest-to-rest blend from start to goal."""
    s = np.linspace(0.0, 1.0, knots)
    step = (goal - start)[:, None]
    return (duration, start[:, None] + step * (10 * s**3 - 15 * s**4 + 6 * s**5),
            step * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration,
            step * (60 * s - 180 * s**2 + 120 * s**3) / duration**2)


def _viscous_friction(functions: ModuleType) -> tuple[np.ndarray, bool]:
    """(b, has_coulomb): the viscous coefficients (DOF,) of the generated ``friction``, in
    N·m·s/rad or N·s per length unit, and whether it has a Coulomb term.

    derive's friction acts per joint, viscous plus Coulomb: f(q̇) = b q̇ + c(sign q̇).
    """
    ones = np.ones(functions.DOF)
    at_one, at_two, at_minus = (np.asarray(functions.friction(k * ones)).ravel()
                                for k in (1, 2, -1))
    viscous = at_two - at_one
    return viscous, bool(np.any(at_one != viscous) or np.any(at_minus != -viscous))


@dataclass(frozen=True)
class _Collocation:
    """The collocation NLP of one rest-to-rest motion; each solve builds it afresh.

    Attributes:
        start, goal: (DOF,) file units.
        rate, effort: (DOF,) velocity and effort limits, inf where none.
    """

    modules: GeneratedModules
    start: np.ndarray
    goal: np.ndarray
    knots: int
    rate: np.ndarray
    effort: np.ndarray

    def solve(self, duration: float | None, guess: tuple, *, viscous_only: np.ndarray | None = None,
              directions: np.ndarray | None = None) -> tuple[tuple, float, str]:
        """One IPOPT solve from ``guess`` = (duration, q, q̇, q̈), the arrays (DOF, N).

        Args:
            duration: fixed duration in s, or None to minimise it.
            viscous_only: (DOF,) viscous coefficients: the friction is b∘q̇ alone (no Coulomb).
            directions: (DOF, N) signs q̇ keeps at the interior knots (0: at rest).

        Returns:
            ((duration, q, q̇, q̈, τ), cost, IPOPT status); the last iterate if IPOPT failed.
        """
        robot, functions, n = self.modules.robot, self.modules.casadi, self.knots
        opti = casadi.Opti()
        q, qd, qdd = (opti.variable(robot.dof, n) for _ in range(3))
        total = opti.variable() if duration is None else duration
        h = total / (n - 1)
        tau = functions.inverse_dynamics.map(n)(q, qd, qdd)
        if viscous_only is not None:
            tau = tau - functions.friction.map(n)(qd) + casadi.DM(viscous_only) * qd
        # q̈ linear between knots; q̇ and q its exact integrals.
        opti.subject_to(qd[:, 1:] == qd[:, :-1] + h / 2 * (qdd[:, :-1] + qdd[:, 1:]))
        opti.subject_to(q[:, 1:] == q[:, :-1] + h * qd[:, :-1]
                        + h**2 / 6 * (2 * qdd[:, :-1] + qdd[:, 1:]))

        low, high = (np.repeat(bound[:, None], n, axis=1) for bound in joint_bounds(robot))
        low[:, 0], high[:, 0] = self.start, self.start
        low[:, -1], high[:, -1] = self.goal, self.goal
        rate_high = np.repeat(self.rate[:, None], n, axis=1)
        rate_high[:, [0, -1]] = 0.0
        rate_low = -rate_high
        if directions is not None:
            rate_low[:, 1:-1] = np.where(directions[:, 1:-1] >= 0, 0.0, rate_low[:, 1:-1])
            rate_high[:, 1:-1] = np.where(directions[:, 1:-1] <= 0, 0.0, rate_high[:, 1:-1])
        opti.subject_to(opti.bounded(low, q, high))
        opti.subject_to(opti.bounded(rate_low, qd, rate_high))
        for j in np.flatnonzero(np.isfinite(self.effort)):
            opti.subject_to(opti.bounded(-self.effort[j], tau[j, :], self.effort[j]))

        if duration is None:
            opti.subject_to(total >= 1e-3)
            opti.set_initial(total, guess[0])
            opti.minimize(total)
        else:  # trapezoidal ∫ ‖τ‖² dt
            weights = np.ones(n)
            weights[[0, -1]] = 0.5
            opti.minimize(h * casadi.dot(casadi.sum1(tau**2).T, weights))
        for variable, value in zip((q, qd, qdd), guess[1:4], strict=True):
            opti.set_initial(variable, value)
        opti.solver("ipopt", {**SOLVER_OPTIONS, "detect_simple_bounds": True},
                    {"tol": 1e-9, "constr_viol_tol": 1e-9, "bound_relax_factor": 0.0,
                     "max_iter": 1000})
        try:
            value = opti.solve().value
        except RuntimeError:
            value = opti.debug.value
        arrays = (np.asarray(value(x), dtype=float).reshape(robot.dof, n)
                  for x in (q, qd, qdd, tau))
        values = (duration if duration is not None else float(value(total)), *arrays)
        return values, float(value(opti.f)), opti.stats()["return_status"]


def _checked_motion(modules: GeneratedModules, values: tuple, cost: float, status: str,
                    rate: np.ndarray, effort: np.ndarray) -> PointToPointMotion:
    """The motion record, with its limits and dynamics rechecked by the NumPy module.

    ``values`` is a solve's (duration, q, q̇, q̈, τ), the arrays (DOF, N).
    """
    duration, q, qd, qdd, tau = (values[0], *(x.T.copy() for x in values[1:]))
    recomputed = modules.numpy.inverse_dynamics(q, qd, qdd)
    low, high = joint_bounds(modules.robot)
    excess = np.concatenate([  # relative to the limit; positions to the joint's range
        (np.maximum(np.maximum(q - high, low - q), 0) / (high - low)).ravel(),
        (np.maximum(np.abs(qd) - rate, 0) / rate).ravel(),
        (np.maximum(np.abs(recomputed) - effort, 0) / effort).ravel(),
    ])
    scale = max(float(np.abs(recomputed).max()), np.finfo(float).tiny)
    return PointToPointMotion(
        times=np.linspace(0.0, duration, q.shape[0]), q=q, qd=qd, qdd=qdd, tau=tau, cost=cost,
        status=status, velocity_limits=rate, effort_limits=effort,
        max_violation=float(np.nan_to_num(excess, nan=np.inf).max()),  # a NaN iterate fails
        dynamics_error=float(np.abs(recomputed - tau).max() / scale),
    )
