"""``derive excite``: periodic excitation trajectories for identification (Swevers et al. 1997).

Each joint follows a finite Fourier series of period T = 2π/ω with H harmonics,

    q_j(t) = q0_j + Σ_k (a_jk / (ω k)) sin(ω k t) − (b_jk / (ω k)) cos(ω k t),
    q̇_j(t) = Σ_k a_jk cos(ω k t) + b_jk sin(ω k t),
    q̈_j(t) = Σ_k ω k (−a_jk sin(ω k t) + b_jk cos(ω k t)),

in the robot file's units (rad, or the length unit for prismatic joints). IPOPT chooses q0, a, b
to make W — the base regressor stacked over samples of one period — well conditioned. cond(W)
itself is not smooth (its extreme singular values cross), so the objective is the smooth
upper bound

    log tr(WᵀW) + log tr((WᵀW)⁻¹)  ≥  log cond(W)²,

tight within a factor b² (tr G ≥ λmax and tr G⁻¹ ≥ 1/λmin, each within a factor b), whose
gradient CasADi computes through the base regressor and a linear solve; IPOPT runs with a
limited-memory Hessian (the exact one would differentiate the regressor twice). Positions
stay within the file's joint limits, |q̇| within the velocity bounds and |q̈| within the
acceleration bounds at ``CONSTRAINT_SAMPLES_PER_HARMONIC`` samples per period of the highest
harmonic; the trajectory written at the output rate is checked once more and, if it crosses
a bound between those samples, shrunk about q0 (which scales q − q0, q̇ and q̈ alike).

The *dynamics model* here is a CasADi Function ``base_regressor(q, qd, qdd)`` → (DOF, b), as
the generated CasADi module ``kinematics_casadi`` has it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from derive.model.robot import JointType, Robot
from derive.studies.opti_setup import IPOPT_QUIET, OptimizationError, joint_bounds

CONSTRAINT_SAMPLES_PER_HARMONIC = 12
RANDOM_TRAJECTORIES = 5
LIMIT_MARGIN = 1e-9  # relative slack of the final bound check


class ExcitationError(ValueError):
    """The bounds of an excitation cannot be set up; the one-line message says why."""


@dataclass(frozen=True)
class Excitation:
    """An excitation trajectory (K samples at the output rate over one period).

    Attributes:
        t: (K,) s.
        q, qd, qdd: (K, DOF) file units per s⁰, s¹, s².
        q0: (DOF,), a, b: (DOF, H) the Fourier coefficients (file units per s).
        period: T in s.
        condition_number: cond(W) of the base regressor stacked over the K samples.
        random_condition_number: the median cond(W) of ``RANDOM_TRAJECTORIES`` random
            trajectories of the same period, harmonics and bounds, at the same samples.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray
    period: float
    condition_number: float
    random_condition_number: float


def fourier_trajectory(t: np.ndarray, q0: np.ndarray, a: np.ndarray, b: np.ndarray,
                       period: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, q̇, q̈ (K, DOF) at times ``t`` (K,) of the series (module docstring); q0 (DOF,),
    a, b (DOF, H)."""
    omega = 2 * math.pi / period
    harmonics = omega * np.arange(1, a.shape[1] + 1)
    sine, cosine = np.sin(np.outer(t, harmonics)), np.cos(np.outer(t, harmonics))
    q = q0 + sine @ (a / harmonics).T - cosine @ (b / harmonics).T
    qd = cosine @ a.T + sine @ b.T
    qdd = -sine @ (a * harmonics).T + cosine @ (b * harmonics).T
    return q, qd, qdd


def excitation_bounds(robot: Robot, *, period: float, harmonics: int,
                      velocity_limit: Any = None, acceleration_limit: Any = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(low, high, velocity, acceleration), each (DOF,), file units.

    Positions: the file's limits; a revolute joint without limits gets [−π, π], a prismatic
    one is refused. Velocities: ``velocity_limit`` (scalar or (DOF,)) or the file's
    ``velocity_limit`` per joint. Accelerations: ``acceleration_limit`` or, per joint,
    the velocity bound × 2πH/T (what the highest harmonic reaches at that velocity).

    Raises:
        ExcitationError: a bound is missing or not positive.
    """
    if not (period > 0 and harmonics >= 1):
        raise ExcitationError(f"expected a positive period and at least one harmonic, got "
                              f"period {period:g} s and {harmonics} harmonics")
    low, high = joint_bounds(robot)
    for j, joint in enumerate(robot.moving_joints):
        if joint.limits is None:
            if joint.type is JointType.PRISMATIC:
                raise ExcitationError(f"{robot.source.path}: joint {joint.name}: a prismatic joint "
                                      "needs limits in the robot file to be excited")
            low[j], high[j] = -math.pi, math.pi
    velocity = _per_joint(robot, "velocity", velocity_limit,
                          [joint.velocity_limit for joint in robot.moving_joints])
    if acceleration_limit is None:
        acceleration = velocity * 2 * math.pi * harmonics / period
    else:
        acceleration = _per_joint(robot, "acceleration", acceleration_limit, [None] * robot.dof)
    return low, high, velocity, acceleration


def _per_joint(robot: Robot, what: str, given: Any, from_file: list[float | None]) -> np.ndarray:
    if given is not None:
        values = np.broadcast_to(np.asarray(given, dtype=float), (robot.dof,)).astype(float)
        if not np.all(values > 0):
            raise ExcitationError(f"expected positive {what} limits, got {values.tolist()}")
        return values
    missing = [joint.name for joint, value in zip(robot.moving_joints, from_file, strict=True)
               if value is None]
    if missing:
        raise ExcitationError(f"{robot.source.path}: no {what} limit for {', '.join(missing)} in "
                              f"the robot file; give --{what}-limit")
    return np.array(from_file, dtype=float)


def condition_number(base_regressor: Any, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> float:
    """cond(W), W the (K·DOF, b) stack of ``base_regressor`` at K samples (K, DOF)."""
    return float(np.linalg.cond(_stacked(base_regressor, q, qd, qdd)))


def _stacked(base_regressor: Any, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    mapped = base_regressor.map(len(q))
    blocks = np.asarray(mapped(q.T, qd.T, qdd.T))  # (DOF, K·b)
    dof, width = blocks.shape
    count = width // len(q)
    return blocks.reshape(dof, len(q), count).transpose(1, 0, 2).reshape(-1, count)


def _random_coefficients(rng: np.random.Generator, bounds: tuple[np.ndarray, ...],
                         period: float, harmonics: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A random trajectory centred in the limits, shrunk to meet every bound."""
    low, high = bounds[0], bounds[1]
    dof = len(low)
    q0 = (low + high) / 2
    a, b = rng.normal(size=(2, dof, harmonics)) / np.arange(1, harmonics + 1)
    return q0, *_shrunk(q0, a, b, bounds, period, harmonics * CONSTRAINT_SAMPLES_PER_HARMONIC)


def _shrunk(q0: np.ndarray, a: np.ndarray, b: np.ndarray, bounds: tuple[np.ndarray, ...],
            period: float, samples: int) -> tuple[np.ndarray, np.ndarray]:
    """a, b scaled per joint (at most 1) so that the trajectory meets every bound at
    ``samples`` times over the period."""
    low, high, velocity, acceleration = bounds
    t = np.arange(samples) * period / samples
    q, qd, qdd = fourier_trajectory(t, q0, a, b, period)
    deviation = q - q0
    room = np.where(deviation > 0, (high - q0) / np.where(deviation > 0, deviation, 1),
                    np.where(deviation < 0, (low - q0) / np.where(deviation < 0, deviation, 1), np.inf))
    factor = np.minimum.reduce([
        np.min(room, axis=0),
        velocity / np.maximum(np.max(np.abs(qd), axis=0), np.finfo(float).tiny),
        acceleration / np.maximum(np.max(np.abs(qdd), axis=0), np.finfo(float).tiny),
        np.ones(len(q0))]) * (1 - LIMIT_MARGIN)
    return a * factor[:, None], b * factor[:, None]


def excite(base_regressor: Any, robot: Robot, *, period: float, harmonics: int,
           velocity_limit: Any = None, acceleration_limit: Any = None, rate_hz: float = 100.0,
           seed: int = 0) -> Excitation:
    """The optimised excitation of ``robot`` (module docstring), sampled at ``rate_hz``.

    Args:
        base_regressor: CasADi Function (q, qd, qdd) → (DOF, b), file units.
        robot: the robot (limits, velocity limits).
        period: T in s; harmonics: H.
        velocity_limit, acceleration_limit: see :func:`excitation_bounds`.
        rate_hz: output rate; the optimisation uses the same samples when there are at most
            ``CONSTRAINT_SAMPLES_PER_HARMONIC`` × H of them, else that many.
        seed: for the random start and the random comparison trajectories.

    IPOPT starts from the best of the random trajectories; its last iterate is used also when
    it stops at its iteration limit (the bounds are checked again on the output samples).

    Raises:
        ExcitationError: bad bounds or too few samples for b.
        OptimizationError: IPOPT failed.
    """
    import casadi

    bounds = excitation_bounds(robot, period=period, harmonics=harmonics,
                               velocity_limit=velocity_limit, acceleration_limit=acceleration_limit)
    low, high, velocity, acceleration = bounds
    dof = robot.dof
    count = base_regressor.size2_out(0)
    t = np.arange(0, period, 1 / rate_hz)
    if len(t) * dof < count:
        raise ExcitationError(f"expected at least {math.ceil(count / dof)} samples per period for "
                              f"{count} base parameters, got {len(t)} at {rate_hz:g} Hz")
    rng = np.random.default_rng(seed)
    randoms = [_random_coefficients(rng, bounds, period, harmonics) for _ in range(RANDOM_TRAJECTORIES)]
    random_conditions = [condition_number(base_regressor, *fourier_trajectory(t, *coefficients, period))
                         for coefficients in randoms]
    start = randoms[int(np.argmin(random_conditions))]

    fit_samples = max(min(len(t), CONSTRAINT_SAMPLES_PER_HARMONIC * harmonics), math.ceil(count / dof) + 1)
    fit_t = np.arange(fit_samples) * period / fit_samples
    check_t = np.arange(CONSTRAINT_SAMPLES_PER_HARMONIC * harmonics) * period / (
        CONSTRAINT_SAMPLES_PER_HARMONIC * harmonics)
    q0 = casadi.MX.sym("q0", dof)
    a = casadi.MX.sym("a", dof, harmonics)
    b = casadi.MX.sym("b", dof, harmonics)

    def series(times: np.ndarray) -> tuple[Any, Any, Any]:
        omega = 2 * math.pi / period
        k = omega * np.arange(1, harmonics + 1)
        sine, cosine = np.sin(np.outer(k, times)), np.cos(np.outer(k, times))  # (H, K)
        q = casadi.repmat(q0, 1, len(times)) + (a / np.tile(k, (dof, 1))) @ sine - (b / np.tile(k, (dof, 1))) @ cosine
        qd = a @ cosine + b @ sine
        qdd = -(a * np.tile(k, (dof, 1))) @ sine + (b * np.tile(k, (dof, 1))) @ cosine
        return q, qd, qdd

    q, qd, qdd = series(fit_t)
    blocks = base_regressor.map(fit_samples)(q, qd, qdd)
    smooth = _smooth_columns(base_regressor, dof, rng)
    stacked = casadi.vertcat(*casadi.horzsplit(blocks, count))[:, smooth]
    gram = stacked.T @ stacked
    objective = (casadi.log(casadi.trace(gram))
                 + casadi.log(casadi.trace(casadi.solve(gram, casadi.DM.eye(len(smooth))))))
    cq, cqd, cqdd = series(check_t)
    constraints = casadi.vertcat(casadi.vec(cq), casadi.vec(cqd), casadi.vec(cqdd))
    samples = len(check_t)
    lower = np.concatenate([np.tile(low, samples), np.tile(-velocity, samples), np.tile(-acceleration, samples)])
    upper = np.concatenate([np.tile(high, samples), np.tile(velocity, samples), np.tile(acceleration, samples)])
    variables = casadi.vertcat(q0, casadi.vec(a), casadi.vec(b))
    solver = casadi.nlpsol("excite", "ipopt", {"x": variables, "f": objective, "g": constraints},
                           {**IPOPT_QUIET, "ipopt.hessian_approximation": "limited-memory",
                            "ipopt.max_iter": 500, "ipopt.tol": 1e-6, "ipopt.acceptable_tol": 1e-4})
    initial = np.concatenate([start[0], start[1].ravel(order="F"), start[2].ravel(order="F")])
    result = solver(x0=initial, lbg=lower, ubg=upper)
    status = solver.stats()["return_status"]
    if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Maximum_Iterations_Exceeded"):
        raise OptimizationError(f"the excitation optimisation failed (IPOPT: {status})")
    x = np.asarray(result["x"], dtype=float).ravel()
    best_q0 = x[:dof]
    best_a = x[dof:dof + dof * harmonics].reshape(dof, harmonics, order="F")
    best_b = x[dof + dof * harmonics:].reshape(dof, harmonics, order="F")
    best_q0 = np.clip(best_q0, low, high)
    best_a, best_b = _shrunk(best_q0, best_a, best_b, bounds, period, len(t))
    trajectory = fourier_trajectory(t, best_q0, best_a, best_b, period)
    return Excitation(t, *trajectory, best_q0, best_a, best_b, period,
                      condition_number(base_regressor, *trajectory),
                      float(np.median(random_conditions)))


def _smooth_columns(base_regressor: Any, dof: int, rng: np.random.Generator) -> list[int]:
    """The columns of the base regressor whose derivative in (q, q̇, q̈) is not 0 at a few
    random states: all but the piecewise constant ones, the Coulomb friction's [q̇ > 0] and
    [q̇ < 0] and a constant torque (a vertical prismatic joint's m·g). Those are left out of
    the objective (the Coulomb ones would make it jump where a sample's q̇ changes sign);
    any motion both ways excites them."""
    import casadi

    state = casadi.SX.sym("state", 3 * dof)
    columns = base_regressor(state[:dof], state[dof:2 * dof], state[2 * dof:])
    rates = casadi.Function("rates", [state], [casadi.jacobian(casadi.vec(columns), state)])
    rows, count = base_regressor.size_out(0)
    moving = np.zeros(count, dtype=bool)
    for point in rng.uniform(-2, 2, (3, 3 * dof)):
        derivative = np.asarray(casadi.densify(rates(point)), dtype=float).reshape(count, rows, -1)
        moving |= np.any(derivative != 0, axis=(1, 2))
    return [int(j) for j in np.flatnonzero(moving)]


def write_excitation_csv(excitation: Excitation, path: str | Path) -> None:
    """CSV ``t, q1…qn, qd1…qdn, qdd1…qddn`` (file units), one row per sample."""
    dof = excitation.q.shape[1]
    header = ",".join(["t", *(f"{name}{i}" for name in ("q", "qd", "qdd") for i in range(1, dof + 1))])
    np.savetxt(path, np.column_stack([excitation.t, excitation.q, excitation.qd, excitation.qdd]),
               delimiter=",", header=header, comments="", fmt="%.17g")


def excite_command(robot: str, out: str, *, period: float, harmonics: int,
                   velocity_limit: float | None = None, acceleration_limit: float | None = None,
                   rate: float = 100.0, seed: int = 0, base: str | None = None,
                   tip: str | None = None) -> int:
    """``derive excite ROBOT --period T --harmonics H [--velocity-limit V]
    [--acceleration-limit A] [--rate HZ] -o FILE.csv``: writes the CSV, prints cond(W) against
    random trajectories. Returns 0.

    Raises:
        RobotFileError: the robot cannot be loaded or has no inertial data.
        ExcitationError, OptimizationError: see :func:`excite`.
    """
    from derive.model.robot import RobotFileError, load_robot
    from derive.studies.opti_setup import modules_for

    loaded = load_robot(robot, base=base, tip=tip)
    if not loaded.has_dynamics:
        raise RobotFileError(f"{loaded.source.path}: derive excite needs a robot file with "
                             "inertial data (mass, com, inertia per row): the base regressor "
                             "comes from them")
    excitation_bounds(loaded, period=period, harmonics=harmonics, velocity_limit=velocity_limit,
                      acceleration_limit=acceleration_limit)  # refused before the derivation
    excitation = excite(modules_for(loaded).casadi.base_regressor, loaded, period=period,
                        harmonics=harmonics, velocity_limit=velocity_limit,
                        acceleration_limit=acceleration_limit, rate_hz=rate, seed=seed)
    if not np.isfinite(excitation.condition_number):
        raise OptimizationError("the excitation leaves some base parameters unexcited "
                                "(cond(W) = inf); try more harmonics or a longer period")
    write_excitation_csv(excitation, out)
    print(f"cond(W) = {excitation.condition_number:.4g} over {len(excitation.t)} samples "
          f"({period:g} s at {rate:g} Hz, {harmonics} harmonics); random trajectories of the same "
          f"bounds: {excitation.random_condition_number:.4g} (median of {RANDOM_TRAJECTORIES})")
    print(f"wrote {out}")
    return 0
