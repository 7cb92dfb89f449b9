"""The joint axes of a chain as lines at q = 0, for closed-form inverse kinematics.

A chain is read in the product-of-exponentials form (Murray, Li and Sastry, *A Mathematical
Introduction to Robotic Manipulation*, ch. 3; the form ik-geo and Paden–Kahan subproblems
use): every moving joint i is a line in the world frame at q = 0, a unit direction h_i and a
point p_i on it, and

    H(q) = e_1(q_1) ⋯ e_n(q_n) · M,

with M = H(0) the last frame (tool included) and e_i the rotation about the line by q_i
(revolute) or the translation by q_i h_i (prismatic). The lines come from the derived frames
(:class:`derive.symbolic.kinematics.Kinematics`: ``joint_axes`` and ``transforms`` at q = 0,
parameters at their defaults), so every convention (standard or modified DH, the joint form,
URDF) reads the same. Joint offsets are in M and the lines, so q here is the file's joint
variable. Lengths in the robot's unit.

Two rewrites keep the solvers few: fixing a joint at a value ``f`` (a 7-joint arm with one
joint given) and reversing the chain (an arm whose spherical wrist is at the base). Both give
another :class:`Chain` and the target it must reach, so the solvers only see 6-joint chains.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from derive.model.robot import JointType
from derive.symbolic.kinematics import Kinematics, substitute

ANGLE_TOLERANCE = 1e-9  # rad: directions closer than this are parallel (as dh_extraction)
LENGTH_TOLERANCE = 1e-9  # × the chain's size: lines closer than this meet
CLEAN_TOLERANCE = 1e-12  # × the chain's size: coordinates this small are exactly 0


@dataclass(frozen=True)
class Line:
    """One moving joint at q = 0: its type, unit ``direction`` h and a ``point`` p (3×1
    SymPy matrices, world frame; numbers, or expressions in a fixed joint's value)."""

    name: str
    type: JointType
    direction: sp.Matrix
    point: sp.Matrix


@dataclass(frozen=True)
class Chain:
    """H(q) = e_1(q_1) ⋯ e_n(q_n) · ``home``: the ``lines`` in joint order, ``home`` (4×4) the
    last frame at q = 0 (tool and base included), ``size`` the chain's length scale."""

    lines: tuple[Line, ...]
    home: sp.Matrix
    size: float


def chain_of(kin: Kinematics) -> Chain:
    """The lines of ``kin``'s moving joints and its last frame at q = 0 (numbers, parameters at
    their defaults), coordinates below ``CLEAN_TOLERANCE`` × size made exactly 0."""
    values: dict[sp.Expr, sp.Expr] = {symbol: sp.Integer(0) for symbol in kin.q}
    values.update(kin.parameter_values)
    memo: dict[sp.Expr, sp.Expr] = {}
    for symbol, expression in kin.definitions:
        values[symbol] = sp.Float(substitute(expression, values, memo).evalf(), 17)
        memo.clear()

    def numbers(matrix: sp.Matrix) -> np.ndarray:
        return np.array(
            [float(substitute(entry, values, memo).evalf()) for entry in matrix], dtype=float
        ).reshape(matrix.shape)

    home = numbers(kin.transforms[-1])
    axes = [
        (numbers(direction).ravel(), numbers(point).ravel()) for direction, point in kin.joint_axes
    ]
    size = max(1.0, float(np.abs(home[:3, 3]).max()), *(float(np.abs(p).max()) for _, p in axes))

    def clean(array: np.ndarray) -> sp.Matrix:
        return sp.Matrix(np.where(np.abs(array) < CLEAN_TOLERANCE * size, 0.0, array).tolist())

    lines = []
    for joint, (direction, point) in zip(kin.robot.moving_joints, axes, strict=True):
        direction = direction / np.linalg.norm(direction)
        # The point of the line nearest the origin: the same line, smaller numbers.
        point = point - np.dot(point, direction) * direction
        lines.append(Line(joint.name, joint.type, clean(direction), clean(point)))
    return Chain(tuple(lines), clean(home), size)


def rotation(direction: sp.Matrix, cosine: sp.Expr, sine: sp.Expr) -> sp.Matrix:
    """3×3 rotation about the unit ``direction`` by the angle of ``cosine`` and ``sine``
    (Rodrigues: c I + s [h]× + (1 − c) h hᵀ)."""
    x, y, z = direction
    cross = sp.Matrix([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return cosine * sp.eye(3) + sine * cross + (1 - cosine) * direction * direction.T


def motion(line: Line, value: sp.Expr) -> sp.Matrix:
    """4×4 e_i(value): rotation about ``line`` by ``value`` rad, or translation along it."""
    matrix = sp.eye(4)
    if line.type is JointType.PRISMATIC:
        matrix[:3, 3] = line.direction * value
        return matrix
    turn = rotation(line.direction, sp.cos(value), sp.sin(value))
    matrix[:3, :3] = turn
    matrix[:3, 3] = line.point - turn * line.point
    return matrix


def rigid_inverse(matrix: sp.Matrix) -> sp.Matrix:
    """Inverse of a 4×4 rigid transform: [Rᵀ, −Rᵀ p]."""
    inverse = sp.eye(4)
    inverse[:3, :3] = matrix[:3, :3].T
    inverse[:3, 3] = -matrix[:3, :3].T * matrix[:3, 3]
    return inverse


def with_joint_fixed(chain: Chain, index: int, value: sp.Symbol) -> Chain:
    """The chain without joint ``index`` (0-based), that joint held at ``value``.

    e_j(f) e_k = e'_k e_j(f), with e'_k the motion about the line e_j(f) moves line k to, so
    H = e_1 ⋯ e_{j−1} e'_{j+1} ⋯ e'_n · (e_j(f) M): the later lines move with the fixed
    joint, and so does the home frame; the target stays the same.
    """
    fixed = motion(chain.lines[index], value)
    moved = [
        Line(
            line.name,
            line.type,
            fixed[:3, :3] * line.direction,
            fixed[:3, :3] * line.point + fixed[:3, 3],
        )
        for line in chain.lines[index + 1 :]
    ]
    return Chain((*chain.lines[:index], *moved), fixed * chain.home, chain.size)


def reversed_chain(chain: Chain) -> Chain:
    """The chain read from the tip, with home I.

    G = H M⁻¹ = e_1(q_1) ⋯ e_n(q_n), so G⁻¹ = e_n(−q_n) ⋯ e_1(−q_1): the lines in reverse
    order with their directions negated (a motion by −q about h is one by q about −h) take
    the same joint values to the target G⁻¹ = M H⁻¹ from home I (see :func:`reversed_target`).
    """
    lines = tuple(
        Line(line.name, line.type, -line.direction, line.point) for line in reversed(chain.lines)
    )
    return Chain(lines, sp.eye(4), chain.size)


def reversed_target(chain: Chain, target: sp.Matrix) -> sp.Matrix:
    """The target (4×4) of :func:`reversed_chain` for the pose ``target`` of ``chain``."""
    return chain.home * rigid_inverse(target)


def numeric(chain: Chain, values: dict[sp.Symbol, float]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per line, (direction, point) as float arrays (3,), ``values`` given to fixed joints."""

    def array(matrix: sp.Matrix) -> np.ndarray:
        return np.array([float(entry.xreplace(values).evalf()) for entry in matrix])

    return [(array(line.direction), array(line.point)) for line in chain.lines]


def parallel(first: np.ndarray, second: np.ndarray) -> bool:
    """Whether two unit directions (3,) are parallel or antiparallel."""
    return bool(np.linalg.norm(np.cross(first, second)) < ANGLE_TOLERANCE)


def meeting_point(lines: list[tuple[np.ndarray, np.ndarray]], size: float) -> np.ndarray | None:
    """The point (3,) all ``lines`` (direction, point) pass through, or None; lines that are
    all parallel have no single point."""
    directions = [direction for direction, _ in lines]
    if all(parallel(directions[0], direction) for direction in directions[1:]):
        return None
    # Least squares: Σ (I − h hᵀ)(x − p) = 0.
    projectors = [np.eye(3) - np.outer(h, h) for h in directions]
    point = np.linalg.solve(
        sum(projectors), sum(proj @ p for proj, (_, p) in zip(projectors, lines))
    )
    distance = max(
        float(np.linalg.norm(proj @ (point - p))) for proj, (_, p) in zip(projectors, lines)
    )
    return point if distance < LENGTH_TOLERANCE * size else None


def off_line(point: np.ndarray, line: tuple[np.ndarray, np.ndarray], size: float) -> bool:
    """Whether ``point`` (3,) is off the line (direction, point) by more than the tolerance."""
    direction, on_line = line
    offset = point - on_line
    return bool(
        np.linalg.norm(offset - np.dot(offset, direction) * direction) >= LENGTH_TOLERANCE * size
    )
