"""A parsed robot document (TOML, or a URDF's joint form) → a validated, frozen ``Robot``.

Every field is type-checked, every name validated (:mod:`derive.model.names`), every
expression parsed by :mod:`derive.model.expression`, and every error names the file, the
joint, the field and what was expected. Angles become radians here (exactly: degrees × π/180);
lengths stay in the file's unit.
"""

from __future__ import annotations

import keyword
import math
import re
from collections.abc import Iterable, Mapping
from typing import Any

import sympy as sp

from derive.model.bodies import (
    BODY_FIELDS,
    DRIVE_FIELDS,
    positive_limit,
    read_body,
    read_drive,
    read_gravity,
    read_illustrative,
)
from derive.model.dh_lengths import dh_lengths
from derive.model.names import (
    IDENTIFIER,
    LATEX_SYMBOL,
    MAX_NAME,
    ROBOT_NAME,
    default_latex,
    same_symbol_key,
)
from derive.model.records import (
    AngleUnit,
    Convention,
    Joint,
    JointType,
    Placement,
    Robot,
    RobotFileError,
    Source,
)
from derive.model.text import escaped, shown
from derive.model.values import PLACEMENT_FIELDS, FieldReader

MAX_JOINTS = 64
_TOP_LEVEL_FIELDS = (
    "name title convention angle_unit length_unit latex_lengths parameters joints base tool "
    "dynamics".split()
)
_DH_FIELDS = ("theta", "d", "a", "alpha")
_JOINT_FIELDS = (*"name latex type theta d a alpha origin axis offset limits".split(), *BODY_FIELDS,
                 *DRIVE_FIELDS, "velocity_limit", "effort_limit")
_TOOL_FIELDS = (*PLACEMENT_FIELDS, *BODY_FIELDS)


def read_document(document: dict[str, Any], source: Source, notes: Iterable[str] = ()) -> Robot:
    """The robot of a parsed document; ``notes`` are what the caller changed already (a URDF's
    snaps and renames), listed before the reader's own."""
    reader = FieldReader(source, notes)
    reader.reject_unknown(document, _TOP_LEVEL_FIELDS, "")
    name = _robot_name(reader, document.get("name"))
    title = reader.text(document.get("title", name), "field 'title'")
    reader.convention = reader.choice(document.get("convention", "standard"), Convention,
                                      "field 'convention'")
    reader.angle_unit = reader.choice(document.get("angle_unit", "deg"), AngleUnit, "field 'angle_unit'")
    length_unit = reader.text(document.get("length_unit", "m"), "field 'length_unit'")
    if not re.fullmatch(r"[A-Za-z]{1,8}", length_unit):
        raise reader.fail("field 'length_unit'", f"expected a unit such as mm or m, got {shown(length_unit)}")
    parameters = reader.parameters(document.get("parameters", {}))
    joints = _joints(reader, document.get("joints"))
    tool = document.get("tool")
    return Robot(
        name=name, title=title, convention=reader.convention, angle_unit=reader.angle_unit,
        length_unit=length_unit, parameters=parameters, joints=joints,
        base=reader.placement(document.get("base"), "[base]", PLACEMENT_FIELDS),
        tool=reader.placement(tool, "[tool]", _TOOL_FIELDS), source=source,
        payload=read_body(reader, tool or {}, "[tool]"),
        gravity=read_gravity(reader, document.get("dynamics", {})),
        illustrative=read_illustrative(reader, document.get("dynamics", {})),
        symbolic_lengths=_latex_lengths(reader, document.get("latex_lengths"), joints),
        notes=tuple(reader.notes),
    )


def refuse_shared_symbols(robot: Robot) -> None:
    """Refuse two parameters or moving joints that print as the same LaTeX symbol.

    Parameters print as :func:`default_latex` of their names, joints as their ``latex``
    (whose default is the same rule); ``d_1`` and ``d_{1}`` are the same symbol.
    """
    symbols = [(default_latex(p.name), f"parameter {p.name!r}", f"parameter {p.name!r}")
               for p in robot.parameters]
    symbols += [(j.latex, f"joint {j.index} ({j.name})", f"joint {j.index} ({j.name}): field 'latex'")
                for j in robot.moving_joints]
    owners: dict[str, str] = {}
    for latex, owner, where in symbols:
        key = same_symbol_key(latex)
        if key in owners:
            raise RobotFileError(
                f"{escaped(robot.source.path, None)}: {where}: expected a symbol of its own in the write-up, "
                f"'{latex}' is already the symbol of {owners[key]}"
                + (" (set 'latex' to tell them apart)" if where.endswith("'latex'") else "")
            )
        owners[key] = owner


def _robot_name(reader: FieldReader, value: Any) -> str:
    if value is None:
        raise reader.fail("field 'name'", "missing; expected a robot name matching [a-z][a-z0-9_]*")
    if not isinstance(value, str) or not ROBOT_NAME.match(value) or len(value) > 64:
        raise reader.fail("field 'name'", "expected a robot name matching [a-z][a-z0-9_]* (at most "
                          f"64 characters), got {shown(value)}")
    if keyword.iskeyword(value) or value in {"generated", "derive"}:
        raise reader.fail("field 'name'", f"expected a name usable as a Python package, got {value!r}")
    return value


def _latex_lengths(reader: FieldReader, value: Any, joints: tuple[Joint, ...]) -> bool:
    """``latex_lengths``: ``"symbols"`` (the default of a DH file) or ``"numbers"``, the
    write-up's constant DH lengths as the symbols of their table entries (a_{2}, d_{3});
    the symbols a file asks for must not be a joint variable's or a parameter's (by
    default such a length keeps its number in the write-up: the HSR's d_1 of row 1)."""
    where = "field 'latex_lengths'"
    if value is None:
        return reader.convention.is_dh
    if value not in ("numbers", "symbols"):
        raise reader.fail(where, f"expected \"numbers\" or \"symbols\", got {shown(value)}")
    if value == "numbers":
        return False
    if not reader.convention.is_dh:
        raise reader.fail(where, "\"symbols\" names DH lengths; expected a file of the "
                          "standard or modified convention")
    taken = {joint.latex: f"the variable of joint {joint.index} ({joint.name})"
             for joint in joints if joint.is_moving}
    taken.update({default_latex(name): f"the parameter {name}" for name in reader.symbols})
    for length in dh_lengths(reader.convention, joints):
        if length.latex in taken:
            raise reader.fail(where, f"the length symbol ${length.latex}$ would be "
                              f"{taken[length.latex]}; "
                              "expected distinct symbols (set that joint's latex)")
    return True


def _joints(reader: FieldReader, rows: Any) -> tuple[Joint, ...]:
    if rows is None:
        raise reader.fail("[[joints]]", "missing; expected at least one [[joints]] table")
    if not isinstance(rows, list) or not all(isinstance(row, dict) for row in rows):
        raise reader.fail("[[joints]]", "expected an array of tables ([[joints]])")
    if not rows:
        raise reader.fail("[[joints]]", "expected at least one joint, got none")
    if len(rows) > MAX_JOINTS:
        raise reader.fail("[[joints]]", f"expected at most {MAX_JOINTS} joints, got {len(rows)}")
    joints = tuple(_joint(reader, index, row) for index, row in enumerate(rows, start=1))
    if not any(joint.is_moving for joint in joints):
        raise reader.fail("[[joints]]", "expected at least one revolute or prismatic joint")
    return joints


def _joint(reader: FieldReader, index: int, row: dict[str, Any]) -> Joint:
    raw_name = row.get("name")
    named = isinstance(raw_name, str) and IDENTIFIER.match(raw_name) and len(raw_name) <= MAX_NAME
    label = f"joint {index}" + (f" ({raw_name})" if named else "")
    reader.reject_unknown(row, _JOINT_FIELDS, label)
    if raw_name is None:
        raise reader.fail(f"{label}: field 'name'", "missing; expected a joint name")
    name = reader.identifier(raw_name, f"{label}: field 'name'", "joint")
    if "type" not in row:
        raise reader.fail(f"{label}: field 'type'", "missing; expected 'revolute', 'prismatic' or 'fixed'")
    joint_type = reader.choice(row["type"], JointType, f"{label}: field 'type'")
    fields: dict[str, sp.Expr | None] = dict.fromkeys(_DH_FIELDS)
    origin, axis = None, None
    if reader.convention.is_dh:
        fields = _dh_fields(reader, row, label, joint_type)
    else:
        origin, axis = _joint_form(reader, row, label, joint_type)
    offset = sp.Integer(0)
    if "offset" in row:
        if joint_type is JointType.FIXED:
            raise reader.fail(f"{label}: field 'offset'", "a fixed joint has no variable to offset")
        offset = reader.field_value(row["offset"], f"{label}: field 'offset'",
                                    is_angle=joint_type is JointType.REVOLUTE, snap_angle=True)
    joint = Joint(
        index=index, name=name, type=joint_type, theta=fields["theta"], d=fields["d"],
        a=fields["a"], alpha=fields["alpha"], offset=offset,
        limits=_limits(reader, row.get("limits"), f"{label}: field 'limits'", joint_type),
        latex=_latex(reader, row.get("latex"), name, f"{label}: field 'latex'"),
        body=read_body(reader, row, label), drive=read_drive(reader, row, label, joint_type),
        velocity_limit=positive_limit(reader, row.get("velocity_limit"),
                                      f"{label}: field 'velocity_limit'", joint_type),
        effort_limit=positive_limit(reader, row.get("effort_limit"),
                                    f"{label}: field 'effort_limit'", joint_type),
        origin=origin, axis=axis,
    )
    reader.names[name] = f"joint {index}"
    return joint


def _dh_fields(reader: FieldReader, row: Mapping[str, Any], label: str,
               joint_type: JointType) -> dict[str, sp.Expr | None]:
    """theta, d, a, alpha of a DH row (the joint variable's field None)."""
    for key in ("origin", "axis"):
        if key in row:
            raise reader.fail(f"{label}: field '{key}'", f"'{key}' belongs to the joint form "
                              f"(convention = \"joints\"); a {reader.convention.value} DH row "
                              "gives theta, d, a and alpha")
    variable_field = {JointType.REVOLUTE: "theta", JointType.PRISMATIC: "d"}.get(joint_type)
    fields: dict[str, sp.Expr | None] = {}
    for field in _DH_FIELDS:
        where = f"{label}: field '{field}'"
        if field == variable_field:
            if field in row:
                raise reader.fail(where, f"a {joint_type.value} joint's {field} is its variable; "
                                  f"remove '{field}' (use 'offset' for a constant shift)")
            fields[field] = None
        elif field not in row:
            raise reader.fail(where, "missing; expected a number or constant expression")
        else:
            fields[field] = reader.field_value(row[field], where, is_angle=field in ("theta", "alpha"),
                                               snap_angle=True)
    return fields


def _joint_form(reader: FieldReader, row: Mapping[str, Any], label: str,
                joint_type: JointType) -> tuple[Placement, tuple[sp.Expr, sp.Expr, sp.Expr]]:
    """origin and unit axis of a joint-form row; a non-unit axis is normalised (noted)."""
    for key in _DH_FIELDS:
        if key in row:
            raise reader.fail(f"{label}: field '{key}'", "a DH field; in the joint form "
                              "(convention = \"joints\") a row gives origin and axis")
    origin = reader.placement(row.get("origin", {}), f"{label}: field 'origin'", PLACEMENT_FIELDS)
    assert origin is not None
    where = f"{label}: field 'axis'"
    raw = row.get("axis", [0, 0, 1])
    if joint_type is JointType.FIXED and "axis" in row:
        raise reader.fail(where, "a fixed joint has no axis")
    if not isinstance(raw, list) or len(raw) != 3:
        raise reader.fail(where, f"expected [x, y, z], got {shown(raw)}")
    components = [reader.constant(value, where) for value in raw]
    if any(value.free_symbols for value in components):
        raise reader.fail(where, "expected numbers (a parameter in an axis would leave its "
                          f"length unknown in the _parametric functions), got {shown(raw)}")
    numbers = [reader.numeric_value(value) for value in components]
    length = math.sqrt(sum(value * value for value in numbers))
    if length < 1e-9:
        raise reader.fail(where, f"expected a non-zero direction, got {shown(raw)}")
    if abs(length - 1) > 1e-12:
        norm = sp.sqrt(sum(value**2 for value in components))
        components = [value / norm for value in components]
        reader.notes.append(f"{label}: axis {shown(raw)} normalised to unit length")
    x, y, z = components
    return origin, (x, y, z)


def _limits(reader: FieldReader, raw: Any, where: str, joint_type: JointType) -> tuple[float, float] | None:
    if raw is None:
        return None
    if joint_type is JointType.FIXED:
        raise reader.fail(where, "a fixed joint has no limits")
    if not isinstance(raw, list) or len(raw) != 2:
        raise reader.fail(where, f"expected [low, high], got {shown(raw)}")
    low, high = (float(reader.field_value(value, where, is_angle=joint_type is JointType.REVOLUTE)
                       .xreplace(reader.defaults)) for value in raw)
    if not low < high:
        raise reader.fail(where, f"expected low < high, got {shown(raw)}")
    return (low, high)


def _latex(reader: FieldReader, raw: Any, name: str, where: str) -> str:
    if raw is None:
        return default_latex(name)
    if not isinstance(raw, str) or not LATEX_SYMBOL.match(raw):
        raise reader.fail(where, "expected one symbol: a letter or Greek-letter command, optionally "
                          f"with a prime and a subscript (e.g. \\phi, d_1, \\theta_{{2}}), got {shown(raw)}")
    if raw == "\\pi":
        raise reader.fail(where, "expected a symbol other than \\pi, which reads as the constant π")
    return raw
