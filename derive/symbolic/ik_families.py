"""The arms with a closed-form inverse kinematics, and their solutions as straight-line programs.

Each family is recognised from a :class:`derive.symbolic.ik_geometry.Chain`'s lines (tested
on their numbers: at two values of a fixed joint, if any) and solved by subproblems
(:mod:`derive.symbolic.ik_program`) in the product-of-exponentials form
H = e_1(q_1) ⋯ e_n(q_n) M; G = H M⁻¹ is the motion the joints must make.

- Spherical wrist (Pieper): 6 joints, the last three revolute axes meeting at the wrist
  centre w, so e_1 e_2 e_3 w = G w: three joints place w, then the wrist turns. The first
  three are solved when axes 2 and 3 are parallel (Puma, IRB 140, KR 210: θ1 from the
  height of w along axis 2, θ3 from the law of cosines, θ2 from the plane) or axes 1 and 2
  meet (θ3, or a prismatic d3 as the Stanford arm's, from the distance to their meeting
  point, then θ1 and θ2). 8 branches: shoulder × elbow × wrist.
- Three parallel axes (the UR family): joints 2, 3, 4 parallel, axes 5 and 6 meeting. θ1
  from the height of that meeting point along axis 2, θ5 from the tool axis' height, θ6 and
  θ2 + θ3 + θ4 from the orientation, then a planar 2R problem for θ2 and θ3. 8 branches.
- Parallel axes (SCARA and planar arms of up to 4 joints): every axis along one direction,
  2 or 3 revolute joints and at most one prismatic one along it. The prismatic joint sets
  the height, the revolute ones reach the position in the plane (2 branches: elbow) and,
  with 3 of them, the yaw.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np
import sympy as sp

from derive.model.robot import JointType
from derive.symbolic.ik_geometry import (
    Chain,
    Line,
    meeting_point,
    off_line,
    parallel,
    rigid_inverse,
)
from derive.symbolic.ik_program import Program

# A chain's lines as numbers, (direction, point) per joint: one list per sampled fixed value.
Samples = list[list[tuple[np.ndarray, np.ndarray]]]


class Family(Enum):
    """The kinds of arm solved in closed form."""

    SPHERICAL_WRIST = "spherical wrist (Pieper)"
    THREE_PARALLEL = "three consecutive parallel axes"
    PARALLEL_AXES = "all axes parallel (SCARA, planar)"


@dataclass(frozen=True)
class Branch:
    """One solution of a chain: per line (in the chain's order) its joint value, the
    conditions (each ≥ 0 where the branch is real) and the signs of the branch choices."""

    values: tuple[sp.Expr, ...]
    conditions: tuple[sp.Expr, ...]
    signs: tuple[int, ...]


@dataclass(frozen=True)
class Solver:
    """A family's solution of one chain: ``solve(program, chain, target)`` with ``target``
    (4×4) the pose H the chain must reach; ``branch_names`` name the ``signs``."""

    family: Family
    branch_names: tuple[str, ...]
    controls: str
    solve: Callable[[Program, Chain, sp.Matrix], list[Branch]]


SIGNS = (1, -1)


def spherical_wrist(chain: Chain, samples: Samples) -> Solver | None:
    """The Pieper solver of a 6-joint ``chain`` whose last three axes meet, or None."""
    kinds = [line.type for line in chain.lines]
    if len(kinds) != 6 or any(kind is not JointType.REVOLUTE for kind in kinds[3:]):
        return None
    for lines in samples:
        if (
            meeting_point(lines[3:], chain.size) is None
            or parallel(lines[3][0], lines[4][0])
            or parallel(lines[4][0], lines[5][0])
        ):
            return None
    if _two_parallel(kinds, samples, chain.size):
        position = _position_two_parallel
    elif _two_intersecting(kinds, samples, chain.size):
        position = _position_two_intersecting
    else:
        return None

    def solve(program: Program, chain: Chain, target: sp.Matrix) -> list[Branch]:
        lines = chain.lines
        motion = program.vector(target * rigid_inverse(chain.home))
        centre = program.vector(_meeting(lines[3], lines[4]))
        reached = program.vector(_apply(motion, centre))
        h4, h5, h6 = (line.direction for line in lines[3:])
        branches = []
        for first, conditions, signs in position(program, lines, centre, reached):
            arm = sp.eye(3)
            for line, value in zip(lines[:3], first, strict=True):
                if line.type is JointType.REVOLUTE:
                    arm = program.vector(arm * program.turn(line.direction, value))
            wrist = program.vector(arm.T * motion[:3, :3])  # R_3^6 = rot(h4) rot(h5) rot(h6)
            fifth, condition = program.cosine_angles(h4, h5, h6, h4.dot(wrist * h6))
            for sign, theta5 in zip(SIGNS, fifth, strict=True):
                turn5 = program.turn(h5, theta5)
                theta4 = program.rotation_angle(h4, turn5 * h6, wrist * h6)
                turn45 = program.vector(program.turn(h4, theta4) * turn5)
                # θ6 turns h5 (not parallel to h6) to where the wrist must take it.
                theta6 = program.rotation_angle(h6, h5, turn45.T * wrist * h5)
                branches.append(
                    Branch(
                        (*first, theta4, theta5, theta6), (*conditions, condition), (*signs, sign)
                    )
                )
        return branches

    return Solver(
        Family.SPHERICAL_WRIST, ("shoulder", "elbow", "wrist"), "position and orientation", solve
    )


def _two_parallel(kinds: list[JointType], samples: Samples, size: float) -> bool:
    """Joints 1–3 revolute, axes 2 and 3 parallel and apart, axis 1 across them, and the
    wrist centre off axis 3."""
    if any(kind is not JointType.REVOLUTE for kind in kinds[:3]):
        return False
    for lines in samples:
        centre = meeting_point(lines[3:], size)
        if (
            not parallel(lines[1][0], lines[2][0])
            or parallel(lines[0][0], lines[1][0])
            or not off_line(lines[1][1], lines[2], size)
            or not off_line(centre, lines[2], size)
        ):
            return False
    return True


def _two_intersecting(kinds: list[JointType], samples: Samples, size: float) -> bool:
    """Joints 1 and 2 revolute with axes meeting; a revolute joint 3 neither through that
    point nor through the wrist centre (a prismatic one may be anywhere)."""
    if any(kind is not JointType.REVOLUTE for kind in kinds[:2]):
        return False
    for lines in samples:
        shoulder, centre = meeting_point(lines[:2], size), meeting_point(lines[3:], size)
        if shoulder is None:
            return False
        if kinds[2] is JointType.REVOLUTE and not (
            off_line(shoulder, lines[2], size) and off_line(centre, lines[2], size)
        ):
            return False
    return True


Position = Callable[
    [Program, Sequence[Line], sp.Matrix, sp.Matrix],
    list[tuple[tuple[sp.Expr, ...], tuple[sp.Expr, ...], tuple[int, ...]]],
]


def _position_two_parallel(
    program: Program, lines: Sequence[Line], centre: sp.Matrix, reached: sp.Matrix
) -> list[tuple[tuple[sp.Expr, ...], tuple[sp.Expr, ...], tuple[int, ...]]]:
    """θ1–θ3 placing the wrist centre ``centre`` (at q = 0) at ``reached``; axes 2 ∥ 3.

    Rotations about axes 2 and 3 keep heights along h2, so h2ᵀ e_1⁻¹(reached) = h2ᵀ centre
    fixes θ1 (subproblem 4); the distance from axis 2 fixes θ3 (subproblem 3), the direction
    θ2 (subproblem 1).
    """
    (h1, p1), (h2, p2), (h3, p3) = ((line.direction, line.point) for line in lines[:3])
    first, condition1 = program.cosine_angles(reached - p1, h1, h2, h2.dot(centre - p1))
    results = []
    for sign1, theta1 in zip(SIGNS, first, strict=True):
        local = program.vector(p1 + program.turn(h1, theta1).T * (reached - p1))  # e_1⁻¹(reached)
        offset = local - p2
        third, condition3 = program.distance_angles(h3, centre - p3, p2 - p3, offset.dot(offset))
        for sign3, theta3 in zip(SIGNS, third, strict=True):
            elbow = program.vector(p3 + program.turn(h3, theta3) * (centre - p3))
            theta2 = program.rotation_angle(h2, elbow - p2, offset)
            results.append(((theta1, theta2, theta3), (condition1, condition3), (sign1, sign3)))
    return results


def _position_two_intersecting(
    program: Program, lines: Sequence[Line], centre: sp.Matrix, reached: sp.Matrix
) -> list[tuple[tuple[sp.Expr, ...], tuple[sp.Expr, ...], tuple[int, ...]]]:
    """θ1, θ2 and joint 3 placing the wrist centre at ``reached``; axes 1 and 2 meet at s.

    e_1 e_2 keep distances to s, so ‖e_3(centre) − s‖ = ‖reached − s‖ fixes joint 3
    (subproblem 3, or a quadratic for a prismatic joint); then subproblem 2 (4 and 1) turns
    e_3(centre) − s into reached − s.
    """
    (h1, _), (h2, _), (h3, p3) = ((line.direction, line.point) for line in lines[:3])
    shoulder = program.vector(_meeting(lines[0], lines[1]))
    goal = program.vector(reached - shoulder)
    distance = goal.dot(goal)
    if lines[2].type is JointType.REVOLUTE:
        third, condition3 = program.distance_angles(h3, centre - p3, shoulder - p3, distance)
    else:
        lever = centre - shoulder
        third, condition3 = program.quadratic_roots(h3.dot(lever), lever.dot(lever) - distance)
    results = []
    for sign3, value3 in zip(SIGNS, third, strict=True):
        if lines[2].type is JointType.REVOLUTE:
            placed = p3 + program.turn(h3, value3) * (centre - p3)
        else:
            placed = centre + h3 * value3
        arm = program.vector(placed - shoulder)
        first, condition1 = program.cosine_angles(goal, h1, h2, h2.dot(arm))
        for sign1, theta1 in zip(SIGNS, first, strict=True):
            theta2 = program.rotation_angle(h2, arm, program.turn(h1, theta1).T * goal)
            results.append(((theta1, theta2, value3), (condition3, condition1), (sign1, sign3)))
    return results


def three_parallel(chain: Chain, samples: Samples) -> Solver | None:
    """The solver of a 6R ``chain`` with axes 2, 3, 4 parallel and axes 5, 6 meeting, or None."""
    if len(chain.lines) != 6 or any(line.type is not JointType.REVOLUTE for line in chain.lines):
        return None
    size = chain.size
    for lines in samples:
        (h1, _), (h2, _), (h3, _), (h4, _), (h5, _), (h6, _) = lines
        if (
            not (parallel(h2, h3) and parallel(h3, h4))
            or parallel(h1, h2)
            or parallel(h5, h2)
            or parallel(h5, h6)
            or meeting_point(lines[4:], size) is None
            or not off_line(lines[1][1], lines[2], size)
            or not off_line(lines[3][1], lines[2], size)
        ):
            return None
    signs = [float(np.sign(np.dot(samples[0][1][0], samples[0][k][0]))) for k in (2, 3)]

    def solve(program: Program, chain: Chain, target: sp.Matrix) -> list[Branch]:
        lines = chain.lines
        (h1, p1), (h2, p2), (h3, p3), (_, p4), (h5, p5), (h6, p6) = (
            (line.direction, line.point) for line in lines
        )
        motion = program.vector(target * rigid_inverse(chain.home))
        rotation = motion[:3, :3]
        meeting = program.vector(_meeting(lines[4], lines[5]))
        reached = program.vector(_apply(motion, meeting))
        first, condition1 = program.cosine_angles(reached - p1, h1, h2, h2.dot(meeting - p1))
        branches = []
        for sign1, theta1 in zip(SIGNS, first, strict=True):
            turn1 = program.turn(h1, theta1)
            lifted = program.vector(turn1 * h2)  # R1 h2: h2ᵀ R1ᵀ R h6 = h2ᵀ R5 h6
            fifth, condition5 = program.cosine_angles(h2, h5, h6, lifted.dot(rotation * h6))
            for sign5, theta5 in zip(SIGNS, fifth, strict=True):
                turn5 = program.turn(h5, theta5)
                theta6 = program.rotation_angle(h6, rotation.T * lifted, turn5.T * h2)
                turn6 = program.turn(h6, theta6)
                planar = program.vector(turn1.T * rotation * turn6.T * turn5.T)  # rot(h2, θ2+θ3+θ4)
                total = program.rotation_angle(h2, h1, planar * h1)  # h1 is across h2
                # z = e_1⁻¹ G e_6⁻¹ e_5⁻¹ p4 = e_2 e_3 p4
                back5 = p5 + turn5.T * (p4 - p5)
                back6 = program.vector(p6 + turn6.T * (back5 - p6))
                local = program.vector(p1 + turn1.T * (_apply(motion, back6) - p1))
                offset = local - p2
                third, condition3 = program.distance_angles(
                    h3, p4 - p3, p2 - p3, offset.dot(offset)
                )
                for sign3, theta3 in zip(SIGNS, third, strict=True):
                    elbow = program.vector(p3 + program.turn(h3, theta3) * (p4 - p3))
                    theta2 = program.rotation_angle(h2, elbow - p2, offset)
                    theta4 = program.name(signs[1] * (total - theta2 - signs[0] * theta3))
                    branches.append(
                        Branch(
                            (theta1, theta2, theta3, theta4, theta5, theta6),
                            (condition1, condition5, condition3),
                            (sign1, sign3, sign5),
                        )
                    )
        return branches

    return Solver(
        Family.THREE_PARALLEL, ("shoulder", "elbow", "wrist"), "position and orientation", solve
    )


def parallel_axes(chain: Chain, samples: Samples) -> Solver | None:
    """The solver of a chain of up to 4 joints whose axes are all parallel (2 or 3 revolute,
    at most one prismatic), or None."""
    lines = samples[0]
    revolute = [k for k, line in enumerate(chain.lines) if line.type is JointType.REVOLUTE]
    if (
        len(lines) > 4
        or len(revolute) not in (2, 3)
        or len(lines) - len(revolute) > 1
        or not all(parallel(lines[0][0], direction) for direction, _ in lines)
    ):
        return None
    first, second = revolute[0], revolute[1]
    reference = (
        lines[revolute[2]][1]
        if len(revolute) == 3
        else np.array([float(value) for value in chain.home[:3, 3]])
    )
    if not (
        off_line(reference, lines[second], chain.size)
        and off_line(lines[first][1], lines[second], chain.size)
    ):
        return None

    def solve(program: Program, chain: Chain, target: sp.Matrix) -> list[Branch]:
        h = chain.lines[0].direction
        (h1, p1), (h2, p2) = (
            (chain.lines[k].direction, chain.lines[k].point) for k in (first, second)
        )
        signs = [sp.Integer(round(float(h.dot(chain.lines[k].direction)))) for k in revolute]
        motion = program.vector(target * rigid_inverse(chain.home))
        if len(revolute) == 3:  # a point on the last revolute axis
            point = chain.lines[revolute[2]].point
            moved = program.vector(_apply(motion, point))
        else:  # the tool origin
            point, moved = chain.home[:3, 3], target[:3, 3]
        height = program.name(h.dot(moved - point))  # the prismatic joint's travel along h
        reached = program.vector(moved - h * height)
        offset = reached - p1
        elbow_angles, condition = program.distance_angles(
            h2, point - p2, p1 - p2, offset.dot(offset)
        )
        branches = []
        for sign, theta2 in zip(SIGNS, elbow_angles, strict=True):
            elbow = program.vector(p2 + program.turn(h2, theta2) * (point - p2))
            theta1 = program.rotation_angle(h1, elbow - p1, offset)
            values = {first: theta1, second: theta2}
            if len(revolute) == 3:
                across = _perpendicular(h)
                yaw = program.rotation_angle(h, across, motion[:3, :3] * across)
                values[revolute[2]] = program.name(
                    signs[2] * (yaw - signs[0] * theta1 - signs[1] * theta2)
                )
            for k, line in enumerate(chain.lines):
                if line.type is JointType.PRISMATIC:
                    values[k] = program.name(height * h.dot(line.direction))
            branches.append(
                Branch(tuple(values[k] for k in range(len(chain.lines))), (condition,), (sign,))
            )
        return branches

    controls = "position and yaw" if len(revolute) == 3 else "position"
    return Solver(Family.PARALLEL_AXES, ("elbow",), controls, solve)


def _meeting(first: Line, second: Line) -> sp.Matrix:
    """The point where two lines that are not parallel meet (3×1): p_a + t h_a with
    t = ((p_b − p_a) × h_b) · (h_a × h_b) / ‖h_a × h_b‖²."""
    normal = first.direction.cross(second.direction)
    t = (second.point - first.point).cross(second.direction).dot(normal) / normal.dot(normal)
    return first.point + first.direction * t


def _apply(motion: sp.Matrix, point: sp.Matrix) -> sp.Matrix:
    """A 4×4 rigid motion applied to a point (3×1)."""
    return motion[:3, :3] * point + motion[:3, 3]


def _perpendicular(direction: sp.Matrix) -> sp.Matrix:
    """A constant unit vector across the numeric unit ``direction`` (3×1)."""
    values = np.array([float(entry) for entry in direction])
    seed = np.eye(3)[int(np.argmin(np.abs(values)))]
    across = np.cross(values, seed)
    return sp.Matrix((across / np.linalg.norm(across)).tolist())
