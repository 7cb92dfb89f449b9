"""``derive verify``'s dynamics half: the modules' dynamics against the toolbox's and Pinocchio's,
the oracles with each other, and each module with the identities that need no oracle.

Used for a robot whose file has inertial data, once the generated modules define
``inverse_dynamics``: at the kinematics' configurations and seeded random q̇, q̈ of moderate size
(revolute ±1 rad/s and ±2 rad/s², prismatic ±0.5 m/s and ±1 m/s², in the file's units), the
NumPy and CasADi modules' ``inverse_dynamics``, ``mass_matrix``, ``coriolis``, ``gravity``,
``friction``, ``forward_dynamics`` (at the reference τ) and ``SI_SCALE`` are compared with
roboticstoolbox-python's and Pinocchio's (:func:`derive.check.oracles.toolbox_dynamics`,
:func:`derive.check.oracles.pinocchio_dynamics`), the two oracles with each other, and each
module with the identities that need no oracle: M = ∂τ/∂q̈ (τ is affine in q̈, so one step
per joint is exact), C q̇ + g = τ(q, q̇, 0) − friction(q̇), forward dynamics inverts inverse
dynamics, Ṁ − 2C skew-symmetric (Ṁ = Σ_k ∂M/∂q_k q̇_k by central differences along q̇ in
the file's units), and, where the module has them, kinetic energy = ½ (s∘q̇)ᵀ M (s∘q̇) and
g = ∂V/∂(s∘q) (central differences). Disagreements are relative to the torque scale: per
joint τ_j* = the largest |τ_j| of the reference over the samples, q̇_j*, q̈_j* likewise in SI;
a torque is divided by τ_j*, an entry M_jk by τ_j*/q̈_k*, C_jk by τ_j*/q̇_k*, q̈_j by q̈_j*.
A robot whose mass matrix is singular (a joint that moves no inertia) has no forward
dynamics: its checks are skipped, with the reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from derive.check.comparison import (
    EXACT_TOLERANCE,
    FD_STEP,
    FD_TOLERANCE,
    POTENTIAL_STEP,
    Comparison,
)
from derive.check.oracles import NotApplicable, pinocchio_dynamics, toolbox_dynamics
from derive.check.urdf_export import UrdfError
from derive.model.robot import JointType, Robot
from derive.symbolic.inertia_check import forward_dynamics_reason

DYNAMICS_ORACLES = (("roboticstoolbox", toolbox_dynamics), ("pinocchio (URDF)", pinocchio_dynamics))
DYNAMICS_QUANTITIES = ("inverse_dynamics", "mass_matrix", "coriolis", "gravity", "friction",
                       "forward_dynamics")
# Moderate joint rates: revolute rad/s and rad/s², prismatic m/s and m/s².
VELOCITY_RANGE = {JointType.REVOLUTE: 1.0, JointType.PRISMATIC: 0.5}
ACCELERATION_RANGE = {JointType.REVOLUTE: 2.0, JointType.PRISMATIC: 1.0}


@dataclass(frozen=True)
class DynamicsEvaluation:
    """One path's dynamics at the K states; forces SI, M and C of the SI coordinates.

    Attributes:
        inverse_dynamics: (K, DOF) τ(q, q̇, q̈).
        mass_matrix: (K, DOF, DOF) M(q).
        coriolis: (K, DOF, DOF) C(q, q̇).
        gravity: (K, DOF) g(q).
        friction: (K, DOF) friction(q̇).
        forward_dynamics: (K, DOF) q̈ (file units) at the reference path's τ; None for a
            singular mass matrix.
    """

    inverse_dynamics: np.ndarray
    mass_matrix: np.ndarray
    coriolis: np.ndarray
    gravity: np.ndarray
    friction: np.ndarray
    forward_dynamics: np.ndarray | None


@dataclass(frozen=True)
class _States:
    """The sampled states and the scales that make disagreements relative."""

    q: np.ndarray  # (K, DOF), file units
    qd: np.ndarray
    qdd: np.ndarray
    scale: np.ndarray  # (DOF,) SI_SCALE
    size: float  # arm size L, file units
    torque: np.ndarray | None = None  # (DOF,) τ_j*
    velocity: np.ndarray | None = None  # (DOF,) q̇_j*, SI
    acceleration: np.ndarray | None = None  # (DOF,) q̈_j*, SI


# A path's dynamics at one state: name → callable taking and returning NumPy arrays.
DynamicsPath = dict[str, Callable[..., np.ndarray]]


def verify_dynamics(
    robot: Robot, modules: dict[str, ModuleType], q: np.ndarray, rng: np.random.Generator,
    size: float, skipped: list[str], notes: list[str],
) -> list[Comparison]:
    """The dynamics comparisons (see the module docstring); appends to ``skipped``/``notes``."""
    quantities = DYNAMICS_QUANTITIES
    if (singular := forward_dynamics_reason(robot)) is not None:
        quantities = tuple(name for name in quantities if name != "forward_dynamics")
        skipped.append(f"forward_dynamics: {singular}")
    oracles: dict[str, DynamicsPath] = {}
    oracle_scales: dict[str, np.ndarray] = {}
    for label, factory in DYNAMICS_ORACLES:
        try:
            oracle = factory(robot)
        except (ImportError, NotApplicable):
            continue  # reported by the kinematics already
        except UrdfError as error:
            skipped.append(f"{label} dynamics: {error}")
            continue
        oracles[label] = {name: getattr(oracle, name) for name in quantities}
        oracle_scales[label] = np.asarray(oracle.scale, dtype=float)
    paths: dict[str, DynamicsPath] = {}
    module_scales: dict[str, np.ndarray] = {}
    for label, module in modules.items():
        missing = [name for name in (*quantities, "SI_SCALE")
                   if getattr(module, name, None) is None]
        if missing:
            notes.append(f"dynamics of the {label} module not checked: it defines no "
                         + ", ".join(missing))
            continue
        module_scales[label] = np.asarray(module.SI_SCALE, dtype=float).reshape(-1)
        paths[label] = _module_path(module, label == "casadi", robot.dof, quantities)
    if not paths and not oracles:
        return []
    # The states' units: a module's SI_SCALE, else an oracle's (compared below).
    scale = next(iter({**module_scales, **oracle_scales}.values()))
    states = _States(q=q, qd=_rates(robot, rng, q.shape[0], VELOCITY_RANGE, scale),
                     qdd=_rates(robot, rng, q.shape[0], ACCELERATION_RANGE, scale),
                     scale=scale, size=size)
    reference = next(iter({**oracles, **paths}.values()))  # an oracle's τ where there is one
    tau = np.array([reference["inverse_dynamics"](*x)
                    for x in zip(states.q, states.qd, states.qdd, strict=True)])
    states = _with_scales(states, tau)
    evaluations = {label: _evaluate_dynamics(path, states, tau)
                   for label, path in {**paths, **oracles}.items()}
    comparisons: list[Comparison] = []
    for label in paths:
        for oracle in oracles:
            pair = f"{label} vs {oracle}"
            comparisons += _compare_dynamics(pair, evaluations[label], evaluations[oracle],
                                             states)
            actual, expected = module_scales[label], oracle_scales[oracle]
            difference = (float(np.abs(actual - expected).max()) if actual.shape == expected.shape
                          else math.inf)
            comparisons.append(Comparison(pair, "SI_SCALE", difference, EXACT_TOLERANCE))
    labels = list(oracles)
    for i, first in enumerate(labels):
        for second in labels[i + 1:]:
            comparisons += _compare_dynamics(f"{first} vs {second}", evaluations[first],
                                             evaluations[second], states)
    for label, path in paths.items():
        comparisons += _identities(label, path, evaluations[label], states)
    return comparisons


def _rates(robot: Robot, rng: np.random.Generator, count: int, ranges: dict[JointType, float],
           scale: np.ndarray) -> np.ndarray:
    """(count, DOF) uniform in ±range (SI), expressed in the file's units."""
    bound = np.array([ranges[joint.type] for joint in robot.moving_joints]) / scale
    return rng.uniform(-bound, bound, size=(count, robot.dof))


def _with_scales(states: _States, tau: np.ndarray) -> _States:
    """``states`` with τ_j*, q̇_j*, q̈_j* (a floor keeps a joint that carries nothing finite)."""

    def floored(values: np.ndarray) -> np.ndarray:
        largest = np.abs(values).max(axis=0)
        floor = max(float(largest.max()) * 1e-6, 1e-300)
        return np.maximum(largest, floor)

    return _States(q=states.q, qd=states.qd, qdd=states.qdd, scale=states.scale,
                   size=states.size, torque=floored(tau),
                   velocity=floored(states.qd * states.scale),
                   acceleration=floored(states.qdd * states.scale))


def _module_path(module: ModuleType, casadi: bool, dof: int,
                 quantities: tuple[str, ...]) -> DynamicsPath:
    """The module's dynamics functions at one state, as NumPy arrays of the expected shapes."""

    def call(name: str, matrix: bool) -> Callable[..., np.ndarray]:
        function = getattr(module, name)
        shape = (dof, dof) if matrix else (dof,)

        def evaluate(*args: np.ndarray) -> np.ndarray:
            value = function(*args)
            if casadi and hasattr(value, "full"):
                value = value.full()
            value = np.asarray(value, dtype=float)
            return value.reshape(shape) if value.size == math.prod(shape) else value

        return evaluate

    path = {name: call(name, name in ("mass_matrix", "coriolis")) for name in quantities}
    for name in ("kinetic_energy", "potential_energy"):
        if getattr(module, name, None) is not None:
            vector = call(name, False)
            path[name] = lambda *args, vector=vector: float(vector(*args).reshape(-1)[0])
    return path


def _evaluate_dynamics(path: DynamicsPath, states: _States, tau: np.ndarray) -> DynamicsEvaluation:
    rows = list(zip(states.q, states.qd, states.qdd, tau, strict=True))
    return DynamicsEvaluation(
        inverse_dynamics=np.array([path["inverse_dynamics"](q, qd, qdd) for q, qd, qdd, _ in rows]),
        mass_matrix=np.array([path["mass_matrix"](q) for q, *_ in rows]),
        coriolis=np.array([path["coriolis"](q, qd) for q, qd, *_ in rows]),
        gravity=np.array([path["gravity"](q) for q, *_ in rows]),
        friction=np.array([path["friction"](qd) for _, qd, *_ in rows]),
        forward_dynamics=(np.array([path["forward_dynamics"](q, qd, t) for q, qd, _, t in rows])
                          if "forward_dynamics" in path else None),
    )


def _torque_error(actual: np.ndarray, expected: np.ndarray, states: _States) -> float:
    """Largest |Δτ_j| / τ_j* of (K, DOF) forces."""
    if actual.shape != expected.shape:
        return math.inf
    return float((np.abs(actual - expected) / states.torque).max())


def _matrix_error(actual: np.ndarray, expected: np.ndarray, states: _States,
                  column_scale: np.ndarray) -> float:
    """Largest |ΔA_jk| · x_k* / τ_j* of (K, DOF, DOF) matrices multiplying a rate x."""
    if actual.shape != expected.shape:
        return math.inf
    assert states.torque is not None
    weights = column_scale[None, :] / states.torque[:, None]
    return float((np.abs(actual - expected) * weights).max())


def _acceleration_error(actual: np.ndarray, expected: np.ndarray, states: _States) -> float:
    """Largest |Δq̈_j| (file units) · s_j / q̈_j*."""
    if actual.shape != expected.shape:
        return math.inf
    return float((np.abs(actual - expected) * states.scale / states.acceleration).max())


def _compare_dynamics(pair: str, path: DynamicsEvaluation, reference: DynamicsEvaluation,
                      states: _States) -> list[Comparison]:
    assert states.velocity is not None and states.acceleration is not None
    errors = {
        "inverse_dynamics": _torque_error(path.inverse_dynamics, reference.inverse_dynamics,
                                          states),
        "mass_matrix": _matrix_error(path.mass_matrix, reference.mass_matrix, states,
                                     states.acceleration),
        "coriolis": _matrix_error(path.coriolis, reference.coriolis, states, states.velocity),
        "gravity": _torque_error(path.gravity, reference.gravity, states),
        "friction": _torque_error(path.friction, reference.friction, states),
    }
    if path.forward_dynamics is not None and reference.forward_dynamics is not None:
        errors["forward_dynamics"] = _acceleration_error(path.forward_dynamics,
                                                         reference.forward_dynamics, states)
    return [Comparison(pair, name, error, EXACT_TOLERANCE) for name, error in errors.items()]


def _identities(label: str, path: DynamicsPath, evaluation: DynamicsEvaluation,
                states: _States) -> list[Comparison]:
    """A module's dynamics checked against itself (see the module docstring)."""
    assert states.velocity is not None and states.acceleration is not None
    pair = f"{label} (identity)"
    scale, dof = states.scale, states.scale.size
    rows = list(zip(states.q, states.qd, states.qdd, strict=True))
    # M = dτ/dq̈: τ is affine in q̈, so a step of q̈_k* (SI) in joint k gives column k exactly.
    steps = np.diag(states.acceleration / scale)  # row k: a step of q̈_k* in joint k
    columns = np.array([
        [(path["inverse_dynamics"](q, qd, qdd + step) - tau) for step in steps]
        for (q, qd, qdd), tau in zip(rows, evaluation.inverse_dynamics, strict=True)])
    derivative = np.swapaxes(columns, 1, 2) / states.acceleration  # column k / q̈_k*
    linear = _matrix_error(derivative, evaluation.mass_matrix, states, states.acceleration)
    # C q̇ + g = τ(q, q̇, 0) − friction(q̇)
    at_rest = np.array([path["inverse_dynamics"](q, qd, np.zeros(dof)) for q, qd, _ in rows])
    bias = np.einsum("kij,kj->ki", evaluation.coriolis, states.qd * scale) + evaluation.gravity
    split = _torque_error(bias, at_rest - evaluation.friction, states)
    # Ṁ − 2C skew: Ṁ = Σ_k ∂M/∂q_k q̇_k (file units) by central differences along q̇
    skew = []
    for q, qd, _ in rows:
        normalised = np.abs(qd) * np.where(scale == 1.0, 1.0, 1.0 / states.size)
        h = FD_STEP / max(float(normalised.max()), 1e-300)
        rate = (path["mass_matrix"](q + h * qd) - path["mass_matrix"](q - h * qd)) / (2 * h)
        skew.append(rate - 2 * path["coriolis"](q, qd))
    skew = np.array(skew)
    skewness = _matrix_error(skew + np.swapaxes(skew, 1, 2), np.zeros_like(skew), states,
                             states.velocity)
    comparisons = [
        Comparison(pair, "M = d tau / d qdd", linear, EXACT_TOLERANCE),
        Comparison(pair, "C qd + g = tau(q, qd, 0) - friction", split, EXACT_TOLERANCE),
        Comparison(pair, "Mdot - 2C skew-symmetric", skewness, FD_TOLERANCE),
    ]
    if "forward_dynamics" in path:  # forward dynamics inverts inverse dynamics
        inverted = np.array([path["forward_dynamics"](q, qd, tau) for (q, qd, _), tau
                             in zip(rows, evaluation.inverse_dynamics, strict=True)])
        comparisons.insert(2, Comparison(pair, "forward_dynamics(inverse_dynamics) = qdd",
                                         _acceleration_error(inverted, states.qdd, states),
                                         EXACT_TOLERANCE))
    if "kinetic_energy" in path:
        energy = np.array([path["kinetic_energy"](q, qd) for q, qd, _ in rows])
        velocity = states.qd * scale
        expected = 0.5 * np.einsum("ki,kij,kj->k", velocity, evaluation.mass_matrix, velocity)
        largest = max(float(np.abs(expected).max()), 1e-300)
        comparisons.append(Comparison(pair, "kinetic_energy = (s qd)' M (s qd) / 2",
                                      float(np.abs(energy - expected).max()) / largest,
                                      EXACT_TOLERANCE))
    if "potential_energy" in path:
        # Fourth-order central differences with a larger step: V is much larger than some
        # joints' g_j (a wrist), so the rounding error ε·V/h must stay small.
        potential = path["potential_energy"]
        gradient = []
        for q, _, _ in rows:
            derivative = []
            for k in range(dof):
                step = POTENTIAL_STEP * (1.0 if scale[k] == 1.0 else states.size)
                e = np.eye(dof)[k] * step
                difference = (8 * (potential(q + e) - potential(q - e))
                              - (potential(q + 2 * e) - potential(q - 2 * e)))
                derivative.append(difference / (12 * step) / scale[k])
            gradient.append(derivative)
        comparisons.append(Comparison(pair, "gravity = d potential_energy / d (s q)",
                                      _torque_error(np.array(gradient), evaluation.gravity, states),
                                      FD_TOLERANCE))
    return comparisons
