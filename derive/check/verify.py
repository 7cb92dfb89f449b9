"""``derive verify``: a robot's kinematics along independent paths, compared pair by pair.

At K seeded random configurations within the file's limits, each path gives the transforms
H_0^1 … H_0^N, ``forward`` H_0^N and the Jacobian (rows [v; ω], base frame, at the tool
point), and each is compared with the **symbolic** reference: ``derive_kinematics``' SymPy
matrices with the numbers substituted, evaluated by SymPy's own ``lambdify`` (not derive's
printers, CSE or templates). The other paths:

- ``numpy``, ``casadi``: the generated modules, rendered in memory from one derivation
  (``import_targets``);
- ``finite differences``: central differences of the symbolic ``forward``, for the linear
  (v) and angular (ω, from Ṙ Rᵀ) rows of the Jacobian;
- ``roboticstoolbox`` (roboticstoolbox-python's ``DHRobot``; DH robots only, skipped for the
  joint form) and ``pinocchio`` (the original URDF for a robot loaded from one, its joints
  off the chain locked at 0, else the URDF export, :mod:`derive.check.urdf_export`), each only when
  installed (see :mod:`derive.check.oracles`).

Disagreements are relative: lengths (translations, linear rows of revolute columns) are
divided by the arm size L (:func:`arm_size`), everything else is unitless already. The
tolerance is ``EXACT_TOLERANCE`` = 1e-9 for the exact paths (every one but the finite
differences; they agree to ~1e-15 in practice), and ``FD_TOLERANCE`` = 1e-6 for finite
differences, whose steps (1e-5 rad, 1e-5 L) leave a truncation error O(h²) and a rounding
error O(ε/h), each about 1e-11 relative. A note says which URDF Pinocchio read.

Dynamics (a robot whose file has inertial data, once the generated modules define
``inverse_dynamics``): at the same configurations and seeded random q̇, q̈ of moderate size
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
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from types import ModuleType

import numpy as np
import sympy as sp

from derive.symbolic.kinematics import Kinematics, derive_kinematics
from derive.check.oracles import (
    NotApplicable,
    PinocchioOracle,
    ToolboxOracle,
    pinocchio_dynamics,
    toolbox_dynamics,
)
from derive.output.render import import_targets
from derive.model.robot import JointType, Robot
from derive.check.urdf_export import UrdfError

EXACT_TOLERANCE = 1e-9
FD_TOLERANCE = 1e-6
FD_STEP = 1e-5  # rad for revolute joints, × L for prismatic ones
POTENTIAL_STEP = 1e-3  # the same, for the fourth-order differences of the potential energy
DEFAULT_SAMPLES, DEFAULT_SEED = 100, 0
REFERENCE = "symbolic"
ORACLES = (("roboticstoolbox", ToolboxOracle), ("pinocchio (URDF)", PinocchioOracle))
DYNAMICS_ORACLES = (("roboticstoolbox", toolbox_dynamics), ("pinocchio (URDF)", pinocchio_dynamics))
DYNAMICS_QUANTITIES = ("inverse_dynamics", "mass_matrix", "coriolis", "gravity", "friction",
                       "forward_dynamics")
# Moderate joint rates: revolute rad/s and rad/s², prismatic m/s and m/s².
VELOCITY_RANGE = {JointType.REVOLUTE: 1.0, JointType.PRISMATIC: 0.5}
ACCELERATION_RANGE = {JointType.REVOLUTE: 2.0, JointType.PRISMATIC: 1.0}


@dataclass(frozen=True)
class Evaluation:
    """One path's results at the K configurations; lengths in the file's unit.

    Attributes:
        transforms: (K, N, 4, 4), H_0^1 … H_0^N in the base frame (tool applied to the last).
        forward: (K, 4, 4), H_0^N as the path's own ``forward`` gives it.
        jacobian: (K, 6, DOF), rows [v; ω], base frame, at the origin of the last frame.
    """

    transforms: np.ndarray
    forward: np.ndarray
    jacobian: np.ndarray


@dataclass(frozen=True)
class Comparison:
    """The largest relative disagreement of one quantity between a path and the reference."""

    pair: str
    quantity: str
    largest: float
    tolerance: float

    @property
    def ok(self) -> bool:
        return self.largest <= self.tolerance  # NaN fails


@dataclass(frozen=True)
class Verification:
    """Every comparison made for one robot, and the paths that could not be evaluated."""

    robot: Robot
    samples: int
    seed: int
    size: float
    comparisons: tuple[Comparison, ...]
    skipped: tuple[str, ...]
    seconds: float
    notes: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return all(comparison.ok for comparison in self.comparisons)

    def table(self) -> str:
        """The report: one line per comparison, then the skipped paths and a verdict."""
        robot = self.robot
        headers = ["pair", "quantity", "largest", "tolerance", "result"]
        rows = [[c.pair, c.quantity, f"{c.largest:.2e}", f"{c.tolerance:.0e}",
                 "OK" if c.ok else "FAIL"] for c in self.comparisons]
        widths = [max(len(row[i]) for row in [headers, *rows]) for i in range(len(headers))]

        def line(cells: list[str]) -> str:
            padded = (cell.ljust(width) for cell, width in zip(cells, widths, strict=True))
            return "  ".join(padded).rstrip()

        failed = sum(not c.ok for c in self.comparisons)
        total = len(self.comparisons)
        verdict = (f"FAIL: {failed} of {total} comparisons beyond tolerance" if failed
                   else f"OK: all {total} comparisons within tolerance")
        form = f"{robot.convention.value} DH" if robot.convention.is_dh else "joint form"
        return "\n".join([
            f"derive verify {robot.name}: {self.samples} configurations within limits "
            f"(seed {self.seed}), {robot.dof} DOF, {form}",
            f"disagreements are relative: lengths divided by the arm size L = {self.size:g} "
            f"{robot.length_unit}",
            "",
            line(headers),
            line(["-" * width for width in widths]),
            *(line(row) for row in rows),
            "",
            *(f"skipped: {reason}" for reason in self.skipped),
            *(f"note: {note}" for note in self.notes),
            f"{verdict} ({self.seconds:.1f} s)",
        ])


def verify(robot: Robot, samples: int = DEFAULT_SAMPLES, seed: int = DEFAULT_SEED) -> Verification:
    """Evaluate ``robot`` along every available path at ``samples`` configurations; compare.

    Returns:
        Every comparison with the symbolic reference (``Verification.table()`` prints them)
        and the oracles that were skipped (not installed, or a unit URDF cannot express).

    Raises:
        ValueError: ``samples`` < 1.
    """
    if samples < 1:
        raise ValueError(f"expected at least 1 sample, got {samples}")
    started = time.perf_counter()
    size = arm_size(robot)
    q = random_configurations(robot, samples, np.random.default_rng(seed))
    symbolic = _symbolic_function(robot, derive_kinematics(robot))
    reference = _evaluate(symbolic, q)
    modules = import_targets(robot, ["numpy", "casadi"])
    numpy_module, casadi_module = modules["numpy"], modules["casadi"]
    paths = {
        "numpy": Evaluation(numpy_module.transforms(q), numpy_module.forward(q),
                            numpy_module.jacobian(q)),
        "casadi": _evaluate(partial(_casadi, casadi_module), q),
    }
    skipped: list[str] = []
    notes: list[str] = []
    for label, oracle_type in ORACLES:
        try:
            oracle = oracle_type(robot)
        except ImportError as error:
            skipped.append(f"{label}: not installed ({error})")
        except (UrdfError, NotApplicable) as error:
            skipped.append(f"{label}: {error}")
        else:
            paths[label] = _evaluate(partial(_oracle, oracle), q)
            if isinstance(oracle, PinocchioOracle) and oracle.reads_original:
                notes.append(f"{label} reads {oracle.source}")
    comparisons = [comparison for label, path in paths.items()
                   for comparison in _compare(robot, label, path, reference, size)]
    fd = np.array([_finite_differences(robot, lambda x: symbolic(x)[1], x, size) for x in q])
    weights = _jacobian_weights(robot, size)
    pair = f"finite differences vs {REFERENCE}"
    linear = _jacobian_error(fd[:, :3], reference.jacobian[:, :3], weights[:3])
    angular = _jacobian_error(fd[:, 3:], reference.jacobian[:, 3:], weights[3:])
    comparisons += [Comparison(pair, "jacobian v", linear, FD_TOLERANCE),
                    Comparison(pair, "jacobian omega", angular, FD_TOLERANCE)]
    if robot.has_dynamics:
        modules = {"numpy": numpy_module, "casadi": casadi_module}
        comparisons += _verify_dynamics(robot, modules, q, np.random.default_rng([seed, 1]),
                                        size, skipped, notes)
    return Verification(robot=robot, samples=samples, seed=seed, size=size,
                        comparisons=tuple(comparisons), skipped=tuple(skipped),
                        seconds=time.perf_counter() - started, notes=tuple(notes))


def arm_size(robot: Robot) -> float:
    """L: the sum of the file's constant lengths (|a|, |d|, |offset| of prismatic rows, |xyz|
    of the joint form's origins, of base and tool) plus the largest |limit| of each prismatic
    joint; 1 when all are zero."""
    values = {parameter.symbol: parameter.value for parameter in robot.parameters}

    def length(value: sp.Expr | None) -> float:
        return 0.0 if value is None else abs(float(sp.sympify(value).xreplace(values)))

    total = 0.0
    placements = [robot.base, robot.tool, *(joint.origin for joint in robot.joints)]
    for joint in robot.joints:
        total += length(joint.a) + length(joint.d)
        if joint.type is JointType.PRISMATIC:
            total += length(joint.offset) + (max(map(abs, joint.limits)) if joint.limits else 0.0)
    for placement in placements:
        if placement is not None:
            total += math.hypot(*(length(value) for value in placement.xyz))
    return total or 1.0


def random_configurations(robot: Robot, count: int, rng: np.random.Generator) -> np.ndarray:
    """(count, DOF) joint vectors, uniform within the limits; where a joint has none,
    [-π, π] (revolute) or [-L, L] (prismatic, L = :func:`arm_size`)."""
    size = arm_size(robot)
    unlimited = {JointType.REVOLUTE: (-math.pi, math.pi), JointType.PRISMATIC: (-size, size)}
    bounds = [joint.limits or unlimited[joint.type] for joint in robot.moving_joints]
    low, high = np.array(bounds).T
    return rng.uniform(low, high, size=(count, robot.dof))


PathFunction = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def _symbolic_function(robot: Robot, kin: Kinematics) -> PathFunction:
    """q (DOF,) → (transforms (N, 4, 4), forward (4, 4), jacobian (6, DOF)) via ``lambdify``."""
    values = kin.parameter_values
    matrices = (*kin.transforms, kin.jacobian)
    entries = [entry.xreplace(values) for matrix in matrices for entry in matrix]
    # A long chain's recursive form: its intermediates are assigned first, in order.
    definitions = [(symbol, expression.xreplace(values)) for symbol, expression in kin.definitions]

    def shared_terms(expressions: list[sp.Expr]) -> tuple[list, list[sp.Expr]]:
        replacements, reduced = sp.cse(expressions)
        return definitions + replacements, reduced

    function = sp.lambdify(kin.q, entries, modules="math", cse=shared_terms)
    count = 16 * len(robot.joints)

    def evaluate(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        flat = np.array(function(*(float(value) for value in q)), dtype=float)
        transforms = flat[:count].reshape(-1, 4, 4)
        return transforms, transforms[-1], flat[count:].reshape(6, robot.dof)

    return evaluate


def _evaluate(path: PathFunction, q: np.ndarray) -> Evaluation:
    """A per-configuration path evaluated at every row of ``q`` (K, DOF)."""
    transforms, forward, jacobian = zip(*(path(x) for x in q), strict=True)
    return Evaluation(np.array(transforms), np.array(forward), np.array(jacobian))


def _casadi(module: ModuleType, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The CasADi module's Functions at one q; ``call`` returns a list even for one output."""
    transforms = [np.asarray(value.full()) for value in module.transforms.call([q])]
    (forward,) = module.forward.call([q])
    (jacobian,) = module.jacobian.call([q])
    return np.array(transforms), np.asarray(forward.full()), np.asarray(jacobian.full())


def _oracle(
    oracle: ToolboxOracle | PinocchioOracle, q: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    transforms = oracle.transforms(q)
    return transforms, transforms[-1], oracle.jacobian(q)


def _compare(
    robot: Robot, label: str, path: Evaluation, reference: Evaluation, size: float
) -> list[Comparison]:
    pair = f"{label} vs {REFERENCE}"
    jacobian = _jacobian_error(path.jacobian, reference.jacobian, _jacobian_weights(robot, size))
    return [
        Comparison(pair, "transforms", _pose_error(path.transforms, reference.transforms, size),
                   EXACT_TOLERANCE),
        Comparison(pair, "forward", _pose_error(path.forward, reference.forward, size),
                   EXACT_TOLERANCE),
        Comparison(pair, "jacobian", jacobian, EXACT_TOLERANCE),
    ]


def _pose_error(actual: np.ndarray, expected: np.ndarray, size: float) -> float:
    """Largest |Δ| of (..., 4, 4) transforms, translations divided by ``size``."""
    if actual.shape != expected.shape:
        return math.inf
    difference = np.abs(actual - expected)
    difference[..., :3, 3] /= size
    return float(difference.max())


def _jacobian_error(actual: np.ndarray, expected: np.ndarray, weights: np.ndarray) -> float:
    """Largest |Δ| × weight of (K, rows, DOF) Jacobians (see :func:`_jacobian_weights`)."""
    if actual.shape != expected.shape:
        return math.inf
    return float((np.abs(actual - expected) * weights).max())


def _jacobian_weights(robot: Robot, size: float) -> np.ndarray:
    """(6, DOF) factors that make every Jacobian entry unitless: 1/L on the linear rows of
    revolute columns (length/rad), L on the angular rows of prismatic ones (rad/length)."""
    revolute = _revolute(robot)
    weights = np.ones((6, revolute.size))
    weights[:3, revolute] = 1 / size
    weights[3:, ~revolute] = size
    return weights


def _revolute(robot: Robot) -> np.ndarray:
    return np.array([joint.type is JointType.REVOLUTE for joint in robot.moving_joints])


def _finite_differences(
    robot: Robot, forward: Callable[[np.ndarray], np.ndarray], q: np.ndarray, size: float
) -> np.ndarray:
    """(6, DOF) Jacobian from central differences of ``forward`` (q → 4×4): columns
    [ṗ; ω] with ω from the skew-symmetric part of Ṙ Rᵀ."""
    rotation = forward(q)[:3, :3]
    columns = []
    for j, revolute in enumerate(_revolute(robot)):
        step = FD_STEP if revolute else FD_STEP * size
        offset = np.zeros_like(q)
        offset[j] = step
        rate = (forward(q + offset) - forward(q - offset)) / (2 * step)
        spin = rate[:3, :3] @ rotation.T
        spin = (spin - spin.T) / 2
        columns.append(np.concatenate([rate[:3, 3], [spin[2, 1], spin[0, 2], spin[1, 0]]]))
    return np.stack(columns, axis=-1)


# -- dynamics ------------------------------------------------------------------------------


@dataclass(frozen=True)
class DynamicsEvaluation:
    """One path's dynamics at the K states; forces SI, M and C of the SI coordinates.

    Attributes:
        inverse_dynamics: (K, DOF) τ(q, q̇, q̈).
        mass_matrix: (K, DOF, DOF) M(q).
        coriolis: (K, DOF, DOF) C(q, q̇).
        gravity: (K, DOF) g(q).
        friction: (K, DOF) friction(q̇).
        forward_dynamics: (K, DOF) q̈ (file units) at the reference path's τ.
    """

    inverse_dynamics: np.ndarray
    mass_matrix: np.ndarray
    coriolis: np.ndarray
    gravity: np.ndarray
    friction: np.ndarray
    forward_dynamics: np.ndarray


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


def _verify_dynamics(
    robot: Robot, modules: dict[str, ModuleType], q: np.ndarray, rng: np.random.Generator,
    size: float, skipped: list[str], notes: list[str],
) -> list[Comparison]:
    """The dynamics comparisons (see the module docstring); appends to ``skipped``/``notes``."""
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
        oracles[label] = {name: getattr(oracle, name) for name in DYNAMICS_QUANTITIES}
        oracle_scales[label] = np.asarray(oracle.scale, dtype=float)
    paths: dict[str, DynamicsPath] = {}
    module_scales: dict[str, np.ndarray] = {}
    for label, module in modules.items():
        missing = [name for name in (*DYNAMICS_QUANTITIES, "SI_SCALE")
                   if getattr(module, name, None) is None]
        if missing:
            notes.append(f"dynamics of the {label} module not checked: it defines no "
                         + ", ".join(missing))
            continue
        module_scales[label] = np.asarray(module.SI_SCALE, dtype=float).reshape(-1)
        paths[label] = _module_path(module, label == "casadi", robot.dof)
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


def _module_path(module: ModuleType, casadi: bool, dof: int) -> DynamicsPath:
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

    path = {name: call(name, name in ("mass_matrix", "coriolis")) for name in DYNAMICS_QUANTITIES}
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
        forward_dynamics=np.array([path["forward_dynamics"](q, qd, t) for q, qd, _, t in rows]),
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
        "forward_dynamics": _acceleration_error(path.forward_dynamics,
                                                reference.forward_dynamics, states),
    }
    return [Comparison(pair, name, errors[name], EXACT_TOLERANCE) for name in DYNAMICS_QUANTITIES]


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
    # forward dynamics inverts inverse dynamics
    inverted = np.array([path["forward_dynamics"](q, qd, tau) for (q, qd, _), tau
                         in zip(rows, evaluation.inverse_dynamics, strict=True)])
    inverse = _acceleration_error(inverted, states.qdd, states)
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
        Comparison(pair, "forward_dynamics(inverse_dynamics) = qdd", inverse, EXACT_TOLERANCE),
        Comparison(pair, "Mdot - 2C skew-symmetric", skewness, FD_TOLERANCE),
    ]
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
