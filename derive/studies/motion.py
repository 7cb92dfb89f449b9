"""Rest-to-rest point-to-point motions by direct collocation on the generated CasADi
``inverse_dynamics`` (IPOPT): minimum effort in a given time, or minimum time under limits."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import casadi
import numpy as np
from numpy.typing import ArrayLike

from derive.model.robot import Robot
from derive.studies.opti_setup import (SOLVER_OPTIONS, GeneratedModules, joint_bounds, limits_array,
                                       modules_for)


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
    rate = limits_array("velocity_limits", velocity_limits, modules.casadi.VELOCITY_LIMITS, robot.dof)
    effort = limits_array("effort_limits", effort_limits, modules.casadi.EFFORT_LIMITS, robot.dof)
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
