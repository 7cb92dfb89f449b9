"""Which joints move no inertia: the structure check that a singular mass matrix has.

A joint moves no inertia when nothing its motion moves has inertia along it: every body
outboard of it (its own row's body, the rows after it, the payload) is a point mass on its
axis, or massless, for a revolute joint; every such body is massless for a prismatic one;
and its drive adds no armature (G²·Jm = 0). Then M(q)'s row and column of that joint are zero
for every q, M is singular, and q̈ = M⁻¹(τ − …) does not exist — while τ, M, C and g do.
roboticstoolbox-python's UR3 and UR5 (point masses, the last on the last axis) and IRB 140
(massless wrist) are such robots, and so is rtb-data's AL5D URDF.

The check is numeric and cheap, before the dynamics is derived: the link transforms at a few
seeded random configurations (parameters at their defaults) place each body in the frame of
each joint before it, and the joint's diagonal entry of M, uᵀ I_r u (revolute, I_r the
bodies' inertia about a point r of the axis) or Σ m (prismatic), is compared with the
bodies' whole inertia about r (trace I_r), so rounding does not hide a zero.
"""

from __future__ import annotations

import functools

import numpy as np
import sympy as sp

from derive.model.robot import Body, Joint, JointType, Robot
from derive.symbolic.kinematics import (
    Kinematics,
    joint_axes_in_child_frames,
    link_kinematics,
    placement_matrix,
)

SAMPLES = 3  # random configurations; an entry of M that is not identically zero is not zero at all three
RELATIVE_ZERO = 1e-10  # uᵀ I_r u at most this share of trace I_r counts as zero


def joints_moving_no_inertia(kin: Kinematics) -> tuple[Joint, ...]:
    """The moving joints of ``kin.robot`` whose motion moves no inertia (see the module
    docstring), in table order; empty for a robot whose mass matrix has no zero row."""
    robot = kin.robot
    bodies = _bodies_by_row(kin)
    rng = np.random.default_rng(0)
    links = [_numeric(link, kin) for link in kin.link_transforms]
    axes = iter(joint_axes_in_child_frames(kin))
    found = []
    for row, joint in enumerate(robot.joints):
        if not joint.is_moving:
            continue
        u, r = (np.array(_floats(vector, kin), dtype=float).ravel() for vector in next(axes))
        if _float(joint.drive.gear_ratio**2 * joint.drive.motor_inertia, kin) > 0:
            continue
        if all(_moves_nothing(joint, u, r, _outboard(links, bodies, row, rng.uniform(-np.pi, np.pi, len(kin.q))))
               for _ in range(SAMPLES)):
            found.append(joint)
    return tuple(found)


def singular_mass_message(kin: Kinematics) -> str | None:
    """The reason ``kin.robot``'s mass matrix is singular (its joints that move no inertia),
    in one line, or None."""
    joints = joints_moving_no_inertia(kin)
    if not joints:
        return None
    named = ", ".join(f"{joint.index} ({joint.name})" for joint in joints)
    subject = f"joint {named} moves" if len(joints) == 1 else f"joints {named} move"
    return (f"mass matrix singular: {subject} no inertia (the bodies moved are massless or point "
            "masses on the axis, and no motor inertia)")


@functools.lru_cache(maxsize=64)
def forward_dynamics_reason(robot: Robot) -> str | None:
    """:func:`singular_mass_message` of ``robot`` from its link transforms alone (no chain
    derivation: milliseconds, for those that only need to know whether the generated code has
    ``forward_dynamics``, e.g. :func:`derive.compiled.functions.routine_names`); None also
    for a robot without inertial data."""
    if not robot.has_dynamics:
        return None
    return singular_mass_message(link_kinematics(robot))


def _moves_nothing(joint: Joint, u: np.ndarray, r: np.ndarray,
                   outboard: list[tuple[float, np.ndarray, np.ndarray]]) -> bool:
    """True when the bodies ``outboard`` (mass, com, inertia about the com, in the joint's
    frame) have no inertia along the joint's motion (axis ``u`` through ``r``)."""
    if joint.type is JointType.PRISMATIC:
        return sum(mass for mass, _, _ in outboard) == 0
    about_axis_point = np.zeros((3, 3))
    for mass, com, inertia in outboard:
        offset = com - r
        about_axis_point += inertia + mass * (offset @ offset * np.eye(3) - np.outer(offset, offset))
    return float(u @ about_axis_point @ u) <= RELATIVE_ZERO * float(np.trace(about_axis_point))


def _outboard(links: list, bodies: list[list[tuple[Body, np.ndarray]]], row: int,
              angles: np.ndarray) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Every body of rows ``row`` and after, placed in frame ``row`` at the configuration
    ``angles`` (mass kg, com and inertia about it in the file's units, frame ``row``'s axes)."""
    placed = []
    pose = np.eye(4)
    for index in range(row, len(links)):
        if index > row:
            pose = pose @ links[index](angles)
        for body_values, placement in bodies[index]:
            mass, com, inertia = body_values
            total = pose @ placement
            rotation = total[:3, :3]
            placed.append((mass, rotation @ com + total[:3, 3], rotation @ inertia @ rotation.T))
    return placed


def _bodies_by_row(kin: Kinematics) -> list[list[tuple[tuple[float, np.ndarray, np.ndarray], np.ndarray]]]:
    """Per row, its body and (last row) the payload as numbers, each with its placement in the
    row's frame."""
    robot = kin.robot
    rows: list[list] = []
    for position, joint in enumerate(robot.joints):
        bodies = [(joint.body, sp.eye(4))] if joint.body is not None else []
        if position == len(robot.joints) - 1 and robot.payload is not None:
            bodies.append((robot.payload, placement_matrix(robot.tool)))
        rows.append([((_float(body.mass, kin), np.array(_floats(body.com, kin)),
                       np.array(_floats(body.inertia_matrix(), kin)).reshape(3, 3)),
                      np.array(_floats(placement, kin)).reshape(4, 4)) for body, placement in bodies])
    return rows


def _numeric(link: sp.Matrix, kin: Kinematics):
    """The link transform as a function of the joint values (parameters at their defaults)."""
    function = sp.lambdify([kin.q], link.xreplace(kin.parameter_values), modules="numpy")
    return lambda angles: np.array(function(angles), dtype=float)


def _floats(values, kin: Kinematics) -> list[float]:
    return [_float(value, kin) for value in values]


def _float(value: sp.Expr, kin: Kinematics) -> float:
    return float(sp.sympify(value).xreplace(kin.parameter_values))
