"""Dynamics fields of a robot file: bodies, drives, velocity and effort limits, gravity."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import sympy as sp

from derive.model.records import Body, Drive, JointType
from derive.model.text import shown
from derive.model.values import FieldReader

BODY_FIELDS = ("mass", "com", "inertia")
DRIVE_FIELDS = ("motor_inertia", "gear_ratio", "viscous_friction", "coulomb_friction")
INERTIA_KEYS = ("xx", "yy", "zz", "xy", "xz", "yz")
DYNAMICS_FIELDS = ("gravity", "illustrative")
# Relative slack of the physical-validity checks on inertias (rounded published values).
INERTIA_TOLERANCE = 1e-9


def read_body(reader: FieldReader, table: Mapping[str, Any], label: str) -> Body | None:
    """mass, com and inertia of a row or of [tool]; None when the table has none of them."""
    present = [key for key in BODY_FIELDS if key in table]
    if not present:
        return None
    if "mass" not in table:
        raise reader.fail(f"{label}: field 'mass'",
                          f"missing; a body with {', '.join(present)} needs a mass in kg")
    mass = reader.constant(table["mass"], f"{label}: field 'mass'")
    if reader.numeric_value(mass) < 0:
        raise reader.fail(f"{label}: field 'mass'",
                          f"expected a mass >= 0 kg, got {shown(table['mass'])}")
    raw_com = table.get("com", [0, 0, 0])
    where = f"{label}: field 'com'"
    if not isinstance(raw_com, list) or len(raw_com) != 3:
        raise reader.fail(where, f"expected [x, y, z] in the file's length unit, got {shown(raw_com)}")
    com = tuple(reader.constant(value, where) for value in raw_com)
    inertia = _inertia(reader, table.get("inertia", {}), f"{label}: field 'inertia'")
    return Body(mass=mass, com=com, inertia=inertia)  # type: ignore[arg-type]


def _inertia(reader: FieldReader, raw: Any, where: str) -> tuple[sp.Expr, ...]:
    """The six entries of a tensor about the centre of mass, checked to be physical."""
    if not isinstance(raw, dict):
        raise reader.fail(where, "expected a table { xx, yy, zz, xy, xz, yz } in "
                          f"kg·(length unit)², got {shown(raw)}")
    reader.reject_unknown(raw, INERTIA_KEYS, where)
    entries = tuple(reader.constant(raw.get(key, 0), f"{where}: entry '{key}'")
                    for key in INERTIA_KEYS)
    xx, yy, zz, xy, xz, yz = (reader.numeric_value(entry) for entry in entries)
    tensor = [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]
    problem = inertia_problem(tensor, symmetric_eigenvalues(tensor))
    if problem:
        raise reader.fail(where, problem)
    return entries


def inertia_problem(tensor: Sequence[Sequence[float]], eigenvalues: Sequence[float]) -> str:
    """Why a 3×3 inertia tensor with these eigenvalues is not a real body's (not positive
    semi-definite, or principal moments violating the triangle inequality), or ""."""
    scale = max(abs(float(value)) for row in tensor for value in row) or 1.0
    slack = INERTIA_TOLERANCE * scale
    first, second, third = sorted(float(value) for value in eigenvalues)
    if first < -slack:
        return ("expected a positive semi-definite tensor, got eigenvalues "
                f"{first:.6g}, {second:.6g}, {third:.6g}")
    if first + second < third - slack:
        return ("expected principal moments that satisfy the triangle inequality (each at most "
                f"the sum of the others), got {first:.6g}, {second:.6g}, {third:.6g}")
    return ""


def symmetric_eigenvalues(matrix: list[list[float]]) -> list[float]:
    """Eigenvalues of a symmetric 3×3 matrix (closed form; no NumPy on the loading path)."""
    (a, d, e), (_, b, f), (_, _, c) = matrix
    off = d * d + e * e + f * f
    if off == 0:
        return sorted([a, b, c])
    mean = (a + b + c) / 3
    p = math.sqrt(((a - mean) ** 2 + (b - mean) ** 2 + (c - mean) ** 2 + 2 * off) / 6)
    if p == 0:
        return [mean, mean, mean]
    shifted = [[(a - mean) / p, d / p, e / p], [d / p, (b - mean) / p, f / p],
               [e / p, f / p, (c - mean) / p]]
    (s11, s12, s13), (_, s22, s23), (_, _, s33) = shifted
    determinant = (s11 * (s22 * s33 - s23 * s23) - s12 * (s12 * s33 - s23 * s13)
                   + s13 * (s12 * s23 - s22 * s13))
    angle = math.acos(max(-1.0, min(1.0, determinant / 2))) / 3
    largest = mean + 2 * p * math.cos(angle)
    smallest = mean + 2 * p * math.cos(angle + 2 * math.pi / 3)
    return sorted([smallest, 3 * mean - largest - smallest, largest])


def read_drive(reader: FieldReader, row: Mapping[str, Any], label: str,
               joint_type: JointType) -> Drive:
    """Motor inertia, gear ratio and friction of a moving row (the default: no motor)."""
    present = [key for key in DRIVE_FIELDS if key in row]
    if not present:
        return Drive()
    if joint_type is JointType.FIXED:
        raise reader.fail(f"{label}: field '{present[0]}'", "a fixed joint has no motor")
    values: dict[str, Any] = {}
    for key in ("motor_inertia", "gear_ratio", "viscous_friction"):
        if key in row:
            values[key] = reader.constant(row[key], f"{label}: field '{key}'")
    if "motor_inertia" in values and reader.numeric_value(values["motor_inertia"]) < 0:
        raise reader.fail(f"{label}: field 'motor_inertia'", "expected a value >= 0 kg·m², "
                          f"got {shown(row['motor_inertia'])}")
    if "gear_ratio" in values and reader.numeric_value(values["gear_ratio"]) == 0:
        raise reader.fail(f"{label}: field 'gear_ratio'", "expected a non-zero gear ratio")
    if "viscous_friction" in values and reader.numeric_value(values["viscous_friction"]) < 0:
        raise reader.fail(f"{label}: field 'viscous_friction'", "expected a value >= 0, got "
                          f"{shown(row['viscous_friction'])}")
    if "coulomb_friction" in row:
        where = f"{label}: field 'coulomb_friction'"
        raw = row["coulomb_friction"]
        if not isinstance(raw, list) or len(raw) != 2:
            raise reader.fail(where, "expected [Tc+, Tc-] (motor side, as the toolbox's "
                              f"Link.Tc), got {shown(raw)}")
        positive, negative = (reader.constant(value, where) for value in raw)
        if reader.numeric_value(positive) < 0 or reader.numeric_value(negative) > 0:
            raise reader.fail(where, "expected Tc+ >= 0 (friction for positive velocity) "
                              f"and Tc- <= 0, got {shown(raw)}")
        values["coulomb_friction"] = (positive, negative)
    return Drive(**values)


def positive_limit(reader: FieldReader, raw: Any, where: str, joint_type: JointType) -> float | None:
    """A velocity or effort limit: a positive value of a moving row, or None."""
    if raw is None:
        return None
    if joint_type is JointType.FIXED:
        raise reader.fail(where, "a fixed joint has no velocity or effort limit")
    value = reader.numeric_value(reader.constant(raw, where))
    if not value > 0:
        raise reader.fail(where, f"expected a positive limit, got {shown(raw)}")
    return value


def read_illustrative(reader: FieldReader, table: Any) -> bool:
    """The [dynamics] table's ``illustrative`` (default false): the file's masses, inertias and
    limits are made up for the example, not the robot's (read after :func:`read_gravity`)."""
    value = table.get("illustrative", False)
    if not isinstance(value, bool):
        raise reader.fail("[dynamics]: field 'illustrative'", f"expected true or false, got {shown(value)}")
    return value


def read_gravity(reader: FieldReader, table: Any) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """The [dynamics] table's gravity in m/s², world frame (default [0, 0, -9.81])."""
    if not isinstance(table, dict):
        raise reader.fail("[dynamics]", f"expected a table with gravity, got {shown(table)}")
    reader.reject_unknown(table, DYNAMICS_FIELDS, "[dynamics]")
    raw = table.get("gravity", [0, 0, -9.81])
    where = "[dynamics]: field 'gravity'"
    if not isinstance(raw, list) or len(raw) != 3:
        raise reader.fail(where, f"expected [x, y, z] in m/s² (world frame), got {shown(raw)}")
    x, y, z = (reader.constant(value, where) for value in raw)
    return (x, y, z)
