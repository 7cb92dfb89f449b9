"""``derive show``: a robot as derive read it, in the file's units (like the toolbox's showdetails)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import sympy as sp

from derive.model.records import AngleUnit, Joint, JointType, Robot
from derive.model.text import escaped


def describe_robot(robot: Robot) -> str:
    """A readable summary like the MATLAB toolbox's ``showdetails``: table, joints, frames."""
    unit = robot.angle_unit.value
    length = robot.length_unit
    if robot.convention.is_dh:
        headers = ["Idx", "Joint", "Type", f"theta [{unit}]", f"d [{length}]", f"a [{length}]",
                   f"alpha [{unit}]", "Limits"]
        cells = [_dh_text(robot, joint) for joint in robot.joints]
    else:
        headers = ["Idx", "Joint", "Type", f"origin xyz [{length}]", f"origin rpy [{unit}]",
                   "axis", "offset", "Limits"]
        cells = [_joint_form_text(robot, joint) for joint in robot.joints]
    rows = [[str(joint.index), joint.name, joint.type.value, *cell, _limits_text(robot, joint)]
            for joint, cell in zip(robot.joints, cells, strict=True)]
    widths = [max(len(row[column]) for row in [headers, *rows]) for column in range(len(headers))]

    def line(cells: list[str]) -> str:
        return "  ".join(cell.ljust(width) for cell, width in zip(cells, widths, strict=True)).rstrip()

    moving = ", ".join(f"{joint.name} ({joint.type.value})" for joint in robot.moving_joints)
    parts = [
        f"Robot: {robot.name} ({robot.title})",
        f"Source: {escaped(robot.source.path, None)} (sha256 {robot.source.sha256[:12]}...)",
        f"Convention: {robot.convention.value}{' DH' if robot.convention.is_dh else ' (origin, axis)'}; "
        f"angles in {unit}, lengths in {length}; {_count(len(robot.joints), 'row')}, {robot.dof} DOF",
        "",
        line(headers),
        line(["-" * width for width in widths]),
        *(line(row) for row in rows),
        "",
        f"Joint variables q: {moving}",
        "Parameters: " + (", ".join(f"{p.name} = {_value_text(p.value)}" for p in robot.parameters) or "none"),
        f"Frames: 0 (base{', with [base] transform' if robot.base else ''}) -> "
        + " -> ".join(str(joint.index) for joint in robot.joints)
        + (" -> tool" if robot.tool else ""),
        f"Jacobian: 6x{robot.dof}, rows [v; omega], base frame, at the origin of the "
        + ("tool frame" if robot.tool else f"frame {len(robot.joints)}"),
        _dynamics_text(robot),
        *(f"Note: {note}" for note in robot.notes),
    ]
    return "\n".join(parts)


def _joint_form_text(robot: Robot, joint: Joint) -> list[str]:
    """origin xyz, origin rpy (the file's angle unit), axis and offset of a joint-form row."""
    assert joint.origin is not None

    def triple(values: Sequence[sp.Expr]) -> str:
        return "[" + ", ".join(_value_text(value) for value in values) + "]"

    offset = _file_angle(robot, joint.offset) if joint.type is JointType.REVOLUTE else joint.offset
    return [triple(joint.origin.xyz), triple([_file_angle(robot, value) for value in joint.origin.rpy]),
            triple(joint.axis) if joint.is_moving and joint.axis else "-",
            _value_text(offset) if joint.is_moving else "-"]


def _dynamics_text(robot: Robot) -> str:
    """One line on the inertial data: each body's mass, the payload and gravity."""
    if not robot.has_dynamics:
        return "Dynamics: none (no mass, com or inertia in the file)"
    masses = [f"{_body_name(joint)} {_value_text(joint.body.mass)}" for joint in robot.joints
              if joint.body is not None]
    if robot.payload is not None:
        masses.append(f"payload {_value_text(robot.payload.mass)}")
    gravity = ", ".join(_value_text(value) for value in robot.gravity)
    made_up = "; illustrative values, not the robot's" if robot.illustrative else ""
    return f"Dynamics: masses [kg] {', '.join(masses)}; gravity [{gravity}] m/s^2 (world){made_up}"


def _body_name(joint: Joint) -> str:
    """Which body a mass is: a URDF's link (and the joint it is the child of), else the row's
    body (frame i, named by its joint)."""
    if joint.link is not None:
        return f"{escaped(joint.link)} (child of joint {joint.name})"
    return f"body {joint.index} ({joint.name})"


def _file_angle(robot: Robot, value: sp.Expr) -> sp.Expr:
    """An angle (rad) in the file's angle unit."""
    return value * 180 / sp.pi if robot.angle_unit is AngleUnit.DEG else value


def _dh_text(robot: Robot, joint: Joint) -> list[str]:
    def variable(value: sp.Expr) -> str:
        return joint.name if value == 0 else f"{joint.name} + {_value_text(value)}"

    if joint.type is JointType.REVOLUTE:
        theta = variable(_file_angle(robot, joint.offset))
    else:
        theta = _value_text(_file_angle(robot, joint.theta))
    d = variable(joint.offset) if joint.type is JointType.PRISMATIC else _value_text(joint.d)
    return [theta, d, _value_text(joint.a), _value_text(_file_angle(robot, joint.alpha))]


def _value_text(value: sp.Expr) -> str:
    """A number as a short decimal (0.4318, not 2159/5000); an expression with its symbols."""
    if value.is_number:
        return f"{float(value):.10g}"
    return sp.sstr(value.evalf(10)).replace(".000000000", "")


def _count(number: int, noun: str) -> str:
    return f"{number} {noun}" + ("" if number == 1 else "s")


def _limits_text(robot: Robot, joint: Joint) -> str:
    """``[low, high] unit``: the file's angle unit (revolute) or length unit (prismatic)."""
    if joint.limits is None:
        return "-"
    low, high = joint.limits
    unit = robot.length_unit
    if joint.type is JointType.REVOLUTE:
        unit = robot.angle_unit.value
        if robot.angle_unit is AngleUnit.DEG:
            low, high = math.degrees(low), math.degrees(high)
    return f"[{low:g}, {high:g}] {unit}"
