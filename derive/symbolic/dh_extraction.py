"""Standard and modified DH tables equivalent to a serial chain of any convention.

The moving joints' axes at q = 0 (lines in the world frame, parameters at their defaults)
are joined by their common normals, as in Spong §3.2 and Craig §3.4, with the world z axis
before the first joint and the chain's last frame's z axis after the last one:

- skew axes: the unique common normal, x from the earlier axis towards the later one;
- intersecting axes (a = 0): the normal through the intersection, x = ±z_k × z_{k+1}, the
  sign closer to the previous x (a smaller θ offset);
- parallel axes: the normal through the previous normal's foot, so d = 0 (or, after the
  world z axis, through the world origin);
- coincident axes (a = 0, α = 0 or π): as parallel, x kept from the previous normal.

Each DH frame is rigidly attached to its link, so ``base · A_1(q) ⋯ A_n(q) · tool`` equals
the chain's forward kinematics for every q; fixed rows disappear into the links, the base
and the tool. Numbers are floats: radians and the robot's length unit.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

from derive.model.robot import Convention, Joint, JointType, Placement, Robot

ANGLE_TOLERANCE = 1e-9  # rad: axes closer to parallel than this are parallel
LENGTH_TOLERANCE = 1e-9  # × the chain's size: shorter distances are zero
CLEAN_TOLERANCE = 1e-12  # × the chain's size (or rad): values this small are printed as 0
CHECK_TOLERANCE = 1e-8  # × the chain's size: the tables must reproduce the chain this well
CHECK_SAMPLES = 4  # random configurations the tables are checked at (besides q = 0)


class DhExtractionError(ValueError):
    """A chain whose DH tables cannot be computed (the message says why)."""


@dataclass(frozen=True)
class DhRow:
    """One moving joint's DH parameters (radians, length unit).

    The joint variable's field holds its constant offset: θ = q + ``theta`` for a revolute
    row, d = q + ``d`` for a prismatic one. In a modified table ``a`` and ``alpha`` are
    a_{i-1} and α_{i-1}, as in a robot file.
    """

    name: str
    type: JointType
    theta: float
    d: float
    a: float
    alpha: float


@dataclass(frozen=True, eq=False)
class DhTable:
    """A DH table with ``base · A_1(q) ⋯ A_n(q) · tool`` = the chain's forward(q).

    ``base`` (4×4) places DH frame 0 in the world frame; ``tool`` (4×4) places the chain's
    last frame (its tool frame, if any) in DH frame n. Lengths in the robot's unit.
    """

    convention: Convention
    rows: tuple[DhRow, ...]
    base: np.ndarray
    tool: np.ndarray

    def forward(self, q: Sequence[float]) -> np.ndarray:
        """4×4 pose of the chain's last frame in the world frame at joint positions ``q`` (n,)."""
        pose = self.base
        for row, value in zip(self.rows, q, strict=True):
            theta = row.theta + value if row.type is JointType.REVOLUTE else row.theta
            d = row.d + value if row.type is JointType.PRISMATIC else row.d
            pose = pose @ dh_matrix(self.convention, theta, d, row.a, row.alpha)
        return pose @ self.tool


@dataclass(frozen=True)
class DhExtraction:
    """Both DH tables of ``robot`` (see :func:`dh_tables`)."""

    robot: Robot
    standard: DhTable
    modified: DhTable


def dh_tables(robot: Robot) -> DhExtraction:
    """The standard (Spong) and modified (Craig) DH tables of ``robot``'s chain.

    Each table is checked against the chain's own forward kinematics at q = 0 and at a few
    random configurations before it is returned.

    Example:
        >>> from derive.model.robot import load_robot
        >>> row = dh_tables(load_robot("planar_2r")).standard.rows[1]
        >>> round(row.a, 6), row.alpha
        (1.0, 0.0)

    Raises:
        DhExtractionError: the chain has no moving joint, or nearly parallel axes make the
            common normals too far away to reproduce the chain to ``CHECK_TOLERANCE``.
    """
    if robot.dof == 0:
        raise DhExtractionError(f"{robot.name}: no moving joint, so no DH table")
    axes, last = _chain(robot, [0.0] * robot.dof)
    scale = max(1.0, float(np.abs(last[:3, 3]).max()),
                *(float(np.abs(point).max()) for _, point in axes))
    # The lines L_0 … L_{n+1}: the world z axis, the joint axes, the last frame's z axis.
    lines = [(np.zeros(3), np.array([0.0, 0.0, 1.0])), *((point, direction) for direction, point in axes),
             (last[:3, 3], last[:3, 2])]
    normals = _common_normals(lines, LENGTH_TOLERANCE * scale)
    # Standard frame k lies on L_{k+1} at the foot of normal k; modified frame k on L_k.
    standard = [_frame(g, lines[k + 1][1], x) for k, (_, g, x) in enumerate(normals)]
    modified = [_frame(f, lines[k][1], x) for k, (f, _, x) in enumerate(normals)]
    tables = (_table(robot, Convention.STANDARD, standard, last, scale),
              _table(robot, Convention.MODIFIED, modified, last, scale))
    for table in tables:
        _check(robot, table, scale)
    return DhExtraction(robot, *tables)


def dh_matrix(convention: Convention, theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """4×4 A_i of one row: Rz Tz Tx Rx (standard) or Rx Tx Rz Tz (modified)."""
    if convention is Convention.STANDARD:
        return _rotation(2, theta) @ _translation([0, 0, d]) @ _translation([a, 0, 0]) @ _rotation(0, alpha)
    return _rotation(0, alpha) @ _translation([a, 0, 0]) @ _rotation(2, theta) @ _translation([0, 0, d])


def xyz_rpy(matrix: np.ndarray) -> tuple[list[float], list[float]]:
    """``(xyz, rpy)`` of a 4×4 rigid transform, ``Trans(xyz) · Rz(yaw) · Ry(pitch) · Rx(roll)``.

    Radians; at pitch ±90° (gimbal lock) roll is 0. Values below ``CLEAN_TOLERANCE`` are 0.
    """
    rotation = matrix[:3, :3]
    pitch = math.atan2(-rotation[2, 0], math.hypot(rotation[0, 0], rotation[1, 0]))
    if math.hypot(rotation[0, 0], rotation[1, 0]) < ANGLE_TOLERANCE:
        roll, yaw = 0.0, math.atan2(-rotation[0, 1], rotation[1, 1])
    else:
        roll = math.atan2(rotation[2, 1], rotation[2, 2])
        yaw = math.atan2(rotation[1, 0], rotation[0, 0])
    xyz = [_clean(float(value), CLEAN_TOLERANCE) for value in matrix[:3, 3]]
    return xyz, [_clean_angle(angle) for angle in (roll, pitch, yaw)]


def describe_dh(extraction: DhExtraction) -> str:
    """Both tables as text, angles in degrees and lengths in the robot's unit, with the base
    and tool transforms as xyz + rpy (Rz(yaw)·Ry(pitch)·Rx(roll))."""
    robot = extraction.robot
    length = robot.length_unit
    parts = ["Equivalent DH tables: H = base * A_1 ... A_n * tool, from the joint axes at q = 0"
             + (" (parameters at their defaults)" if robot.parameters else ""),
             "Common normals: d = 0 where consecutive axes are parallel"]
    titles = {Convention.STANDARD: "Standard DH (Spong): A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha)",
              Convention.MODIFIED: "Modified DH (Craig): A_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta) Tz(d)"}
    for table in (extraction.standard, extraction.modified):
        previous = "" if table.convention is Convention.STANDARD else "_{i-1}"
        headers = ["Idx", "Joint", "Type", "theta [deg]", f"d [{length}]", f"a{previous} [{length}]",
                   f"alpha{previous} [deg]"]
        rows = [[str(index), row.name, row.type.value, *_row_text(row)]
                for index, row in enumerate(table.rows, start=1)]
        parts += ["", titles[table.convention], *_columns([headers, *rows]),
                  f"Base (world <- frame 0): {_placement_text(table.base, length)}",
                  f"Tool (frame {len(table.rows)} <- last frame): {_placement_text(table.tool, length)}"]
    return "\n".join(parts)


def _columns(rows: list[list[str]]) -> list[str]:
    """Lines of left-aligned columns, a rule of dashes under the first (the headers)."""
    widths = [max(len(row[column]) for row in rows) for column in range(len(rows[0]))]
    return ["  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)).rstrip()
            for row in [rows[0], ["-" * width for width in widths], *rows[1:]]]


def _row_text(row: DhRow) -> list[str]:
    """theta [deg], d, a, alpha [deg] of a row; the joint variable's field as ``q + offset``."""
    def variable(offset: float) -> str:
        if offset == 0:
            return row.name
        return f"{row.name} {'-' if offset < 0 else '+'} {_number(abs(offset))}"

    theta, alpha = math.degrees(row.theta), math.degrees(row.alpha)
    return [variable(theta) if row.type is JointType.REVOLUTE else _number(theta),
            variable(row.d) if row.type is JointType.PRISMATIC else _number(row.d),
            _number(row.a), _number(alpha)]


def _placement_text(matrix: np.ndarray, length: str) -> str:
    xyz, rpy = xyz_rpy(matrix)
    return (f"xyz [{', '.join(_number(value) for value in xyz)}] {length}, "
            f"rpy [{', '.join(_number(math.degrees(value)) for value in rpy)}] deg")


def _number(value: float) -> str:
    return f"{value + 0.0:.10g}"  # + 0.0: no "-0"


def _chain(robot: Robot, q: Sequence[float]) -> tuple[list[tuple[np.ndarray, np.ndarray]], np.ndarray]:
    """The chain evaluated at joint positions ``q`` (n,), parameters at their defaults.

    Returns per moving joint its axis ``(unit direction, a point)`` in the world frame
    (length unit), and the 4×4 pose of the chain's last frame (the tool, if any) in it.
    """
    defaults = {parameter.symbol: parameter.value for parameter in robot.parameters}

    def number(value: sp.Expr) -> float:
        return float(sp.sympify(value).xreplace(defaults))

    pose = _placement_matrix(robot.base, number)
    axes = []
    values = iter(q)
    for joint in robot.joints:
        value = number(joint.offset) + next(values) if joint.is_moving else 0.0
        parent, pose = pose, pose @ _link(joint, value, robot.convention, number)
        if robot.convention is Convention.STANDARD:
            direction, point = parent[:3, 2], parent[:3, 3]
        elif robot.convention is Convention.MODIFIED:
            direction, point = pose[:3, 2], pose[:3, 3]
        else:
            direction, point = pose[:3, :3] @ _vector(joint.axis, number), pose[:3, 3]
        if joint.is_moving:
            axes.append((direction, point))
    return axes, pose @ _placement_matrix(robot.tool, number)


def _link(joint: Joint, value: float, convention: Convention,
          number: Callable[[sp.Expr], float]) -> np.ndarray:
    """4×4 of one row (frame i-1 ← frame i) with its joint at ``value`` (offset included)."""
    if convention is Convention.JOINTS:
        origin = _placement_matrix(joint.origin, number)
        if joint.type is JointType.REVOLUTE:
            return origin @ _rotation_about(_vector(joint.axis, number), value)
        if joint.type is JointType.PRISMATIC:
            return origin @ _translation(_vector(joint.axis, number) * value)
        return origin
    theta = value if joint.type is JointType.REVOLUTE else number(joint.theta)
    d = value if joint.type is JointType.PRISMATIC else number(joint.d)
    return dh_matrix(convention, theta, d, number(joint.a), number(joint.alpha))


def _common_normals(lines: list[tuple[np.ndarray, np.ndarray]],
                    tolerance: float) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per pair of consecutive lines ``(point, unit direction)``, the common normal
    ``(foot on the first, foot on the second, unit x)``; ``tolerance`` in length unit."""
    normals = []
    previous_foot, previous_x = lines[0][0], np.array([1.0, 0.0, 0.0])
    for (point, z), (next_point, next_z) in itertools.pairwise(lines):
        cross = np.cross(z, next_z)
        if np.linalg.norm(cross) < ANGLE_TOLERANCE:  # parallel: through the previous foot
            foot = point + np.dot(previous_foot - point, z) * z
            next_foot = next_point + np.dot(foot - next_point, next_z) * next_z
        else:
            w, sine_squared = point - next_point, np.dot(cross, cross)  # 1 − (z · z')², accurately
            b, c, e = np.dot(z, next_z), np.dot(z, w), np.dot(next_z, w)
            s, t = (b * e - c) / sine_squared, (e - b * c) / sine_squared
            foot, next_foot = point + s * z, next_point + t * next_z
        gap = next_foot - foot
        if np.linalg.norm(gap) >= tolerance:
            x = gap / np.linalg.norm(gap)
        elif np.linalg.norm(cross) >= ANGLE_TOLERANCE:  # intersecting: θ within ±90° if possible
            next_foot, x = foot, cross / np.linalg.norm(cross)
            x = -x if np.dot(x, previous_x) < 0 else x
        else:  # coincident
            next_foot = foot
            x = previous_x - np.dot(previous_x, next_z) * next_z
            x /= np.linalg.norm(x)
        normals.append((foot, next_foot, x))
        previous_foot, previous_x = next_foot, x
    return normals


def _frame(origin: np.ndarray, z: np.ndarray, x: np.ndarray) -> np.ndarray:
    """4×4 world ← the frame at ``origin`` with unit axes ``x`` and ``z`` (orthogonal)."""
    frame = np.eye(4)
    frame[:3, 0], frame[:3, 1], frame[:3, 2], frame[:3, 3] = x, np.cross(z, x), z, origin
    return frame


def _table(robot: Robot, convention: Convention, frames: list[np.ndarray], last: np.ndarray,
           scale: float) -> DhTable:
    """The table whose DH frames 0 … n at q = 0 are ``frames`` (4×4 each, world frame)."""
    rows = []
    for joint, parent, child in zip(robot.moving_joints, frames, frames[1:]):
        step = np.linalg.solve(parent, child)
        rotation, (px, py, pz) = step[:3, :3], step[:3, 3]
        if convention is Convention.STANDARD:  # Rz(θ) Rx(α), p = (a cos θ, a sin θ, d)
            theta = math.atan2(rotation[1, 0], rotation[0, 0])
            alpha = math.atan2(rotation[2, 1], rotation[2, 2])
            a, d = px * math.cos(theta) + py * math.sin(theta), pz
        else:  # Rx(α) Rz(θ), p = (a, −d sin α, d cos α)
            theta = math.atan2(-rotation[0, 1], rotation[0, 0])
            alpha = math.atan2(-rotation[1, 2], rotation[2, 2])
            a, d = px, -py * math.sin(alpha) + pz * math.cos(alpha)
        rows.append(DhRow(joint.name, joint.type, _clean_angle(theta),
                          _clean(d, CLEAN_TOLERANCE * scale), _clean(a, CLEAN_TOLERANCE * scale),
                          _clean_angle(alpha)))
    return DhTable(convention, tuple(rows), frames[0], np.linalg.solve(frames[-1], last))


def _check(robot: Robot, table: DhTable, scale: float) -> None:
    """Raise unless ``table`` reproduces the chain at q = 0 and ``CHECK_SAMPLES`` random q."""
    rng = np.random.default_rng(0)
    samples = [np.zeros(robot.dof), *rng.uniform(-math.pi, math.pi, (CHECK_SAMPLES, robot.dof))]
    for q in samples:
        error = np.abs(table.forward(q) - _chain(robot, q)[1])
        if not (error[:3, :3].max() <= CHECK_TOLERANCE and error[:3, 3].max() <= CHECK_TOLERANCE * scale):
            raise DhExtractionError(
                f"{robot.name}: the {table.convention.value} DH table reproduces the chain only to "
                f"{error.max():.3g} at q = {np.round(q, 3).tolist()}; nearly parallel axes put "
                "their common normal too far away for a DH table in floating point")


def _clean(value: float, tolerance: float) -> float:
    return 0.0 if abs(value) < tolerance else float(value)


def _clean_angle(angle: float) -> float:
    """An angle in (−π, π] (atan2's −π made π), 0 below ``CLEAN_TOLERANCE``."""
    return math.pi if angle < CLEAN_TOLERANCE - math.pi else _clean(angle, CLEAN_TOLERANCE)


def _vector(values: Sequence[sp.Expr] | None, number: Callable[[sp.Expr], float]) -> np.ndarray:
    assert values is not None
    return np.array([number(value) for value in values])


def _placement_matrix(placement: Placement | None, number: Callable[[sp.Expr], float]) -> np.ndarray:
    """4×4 of ``Trans(xyz) · Rz(yaw) · Ry(pitch) · Rx(roll)``; identity for None."""
    if placement is None:
        return np.eye(4)
    roll, pitch, yaw = (number(value) for value in placement.rpy)
    return (_translation(_vector(placement.xyz, number)) @ _rotation(2, yaw) @ _rotation(1, pitch)
            @ _rotation(0, roll))


def _translation(xyz: Sequence[float]) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, 3] = xyz
    return matrix


def _rotation(axis: int, angle: float) -> np.ndarray:
    """4×4 rotation about the x (0), y (1) or z (2) axis by ``angle`` rad."""
    unit = np.zeros(3)
    unit[axis] = 1.0
    return _rotation_about(unit, angle)


def _rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """4×4 rotation about the unit ``axis`` by ``angle`` rad (Rodrigues)."""
    x, y, z = axis
    cross = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    matrix = np.eye(4)
    matrix[:3, :3] = np.eye(3) + math.sin(angle) * cross + (1 - math.cos(angle)) * cross @ cross
    return matrix
