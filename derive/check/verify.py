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

Dynamics (a robot with inertial data): :mod:`~derive.check.verify_dynamics`.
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

from derive.check.comparison import EXACT_TOLERANCE, FD_STEP, FD_TOLERANCE, Comparison
from derive.check.oracles import NotApplicable, PinocchioOracle, ToolboxOracle
from derive.check.urdf_export import UrdfError
from derive.check.verify_dynamics import verify_dynamics
from derive.model.robot import JointType, Robot
from derive.output.render import import_targets
from derive.symbolic.kinematics import Kinematics, derive_kinematics

DEFAULT_SAMPLES, DEFAULT_SEED = 100, 0
REFERENCE = "symbolic"
ORACLES = (("roboticstoolbox", ToolboxOracle), ("pinocchio (URDF)", PinocchioOracle))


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
        comparisons += verify_dynamics(robot, modules, q, np.random.default_rng([seed, 1]),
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
