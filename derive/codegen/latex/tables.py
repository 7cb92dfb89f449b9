"""The write-up's tables: DH or joint-form table, bodies, drives; split into parts that fit."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import sympy as sp

from derive.codegen.latex.measure import PageWidth, latex_width
from derive.codegen.latex.printer import LatexKinematicsPrinter, exact_decimal, latex_text
from derive.model.robot import AngleUnit, Body, Convention, Joint, JointType, Robot
from derive.symbolic.kinematics import FLOAT_DIGITS as FLOAT_PRECISION

# A table column: header, unit row cell, alignment (l, c, r) and one cell per row.
TableColumn = tuple[str, str, str, list[str]]
BodyGroup = tuple[list[str], list[str], list[list[str]]]  # headers, units, cells per body


def body_tables(robot: Robot, printer: LatexKinematicsPrinter,
                width: PageWidth) -> list[dict[str, Any]]:
    """Tables of the bodies' masses and centres of mass, inertias and (when any is non-zero)
    products of inertia: as many of these column groups side by side as fit the page."""
    unit = latex_text(robot.length_unit)
    bodies = [(str(joint.index), rf"\texttt{{{latex_text(joint.name)}}}", joint.body)
              for joint in robot.joints if joint.body is not None]
    if robot.payload is not None:
        bodies.append(("t", "tool", robot.payload))

    def cell(value: sp.Expr) -> str:
        return f"${printer.doprint(table_value(value))}$"

    def com(body: Body) -> str:
        return "$(" + ", ".join(printer.doprint(table_value(c)) for c in body.com) + ")$"

    inertia_unit = rf"(kg\,{unit}$^2$)"
    groups: list[BodyGroup] = [
        (["$m$", "$c$"], ["(kg)", f"({unit})"],
         [[cell(body.mass), com(body)] for _, _, body in bodies]),
        ([r"$I_{xx}$", r"$I_{yy}$", r"$I_{zz}$"], [inertia_unit] * 3,
         [[cell(value) for value in body.inertia[:3]] for _, _, body in bodies]),
    ]
    if any(value != 0 for _, _, body in bodies for value in body.inertia[3:]):
        groups.append(([r"$I_{xy}$", r"$I_{xz}$", r"$I_{yz}$"], [inertia_unit] * 3,
                       [[cell(value) for value in body.inertia[3:]] for _, _, body in bodies]))
    named = [[index, name] for index, name, _ in bodies]
    first, tables = named, _table_groups(named, groups, width)
    if any(_table_width(first, table) > width.text for table in tables):
        first = [[index] for index, _, _ in bodies]  # the index alone; the DH table names them
        groups = [single for group in groups for single in _split_group(first, group, width)]
        tables = _table_groups(first, groups, width)
    lead = ["$i$", "body"][:len(first[0])]
    return [{
        "begin": rf"\begin{{tabular}}{{{'rl'[:len(lead)]}"
                 + "c" * sum(len(headers) for headers, _, _ in table) + "}",
        "end": r"\end{tabular}",
        "header": " & ".join([*lead, *(h for headers, _, _ in table for h in headers)]),
        "units": " & ".join(["" for _ in lead]
                            + _merged_units([u for _, units, _ in table for u in units])),
        "rows": [" & ".join([*first[row], *(c for _, _, cells in table for c in cells[row])])
                 for row in range(len(bodies))],
    } for table in tables]


def _split_group(first: Sequence[Sequence[str]], group: BodyGroup,
                 width: PageWidth) -> list[BodyGroup]:
    """``group`` itself, or one group per column when it is wider than ``width`` alone."""
    if _table_width(first, [group]) <= width.text:
        return [group]
    headers, units, cells = group
    return [([header], [unit], [[row[column]] for row in cells])
            for column, (header, unit) in enumerate(zip(headers, units, strict=True))]


def _merged_units(units: Sequence[str]) -> list[str]:
    """Unit-row cells, a run of equal units as one ``\\multicolumn``."""
    cells: list[str] = []
    run = 0
    for position, unit in enumerate(units):
        run += 1
        if position + 1 < len(units) and units[position + 1] == unit:
            continue
        cells.append(unit if run == 1 else rf"\multicolumn{{{run}}}{{c}}{{{unit}}}")
        run = 0
    return cells


def _table_groups(first: Sequence[Sequence[str]], groups: Sequence[BodyGroup],
                  width: PageWidth) -> list[list[BodyGroup]]:
    """``groups`` packed into tables after the ``first`` columns, as many as fit ``width``."""
    tables: list[list[BodyGroup]] = [[]]
    for group in groups:
        if tables[-1] and _table_width(first, [*tables[-1], group]) > width.text:
            tables.append([])
        tables[-1].append(group)
    return tables


def _table_width(first: Sequence[Sequence[str]], groups: Sequence[BodyGroup]) -> float:
    """Estimated width in em of a table of the ``first`` columns and these column groups."""
    rows = [[*first[row], *(c for _, _, cells in groups for c in cells[row])]
            for row in range(len(first))]
    columns = list(zip(*rows, strict=True))
    return sum(max(_cell_width(cell) for cell in column) + 0.8 for column in columns)


def _cell_width(cell: str) -> float:
    if cell.startswith(r"\texttt{"):
        return 0.53 * (len(cell) - len(r"\texttt{}"))
    return latex_width(cell.strip("$")) if cell.startswith("$") else 0.5 * len(cell)


def drive_table(robot: Robot, printer: LatexKinematicsPrinter,
                width: PageWidth) -> list[dict[str, Any]]:
    """Jm, G, B, Tc of the joints whose drive adds armature or friction (no table if none
    does): one table, or two when one is wider than ``width``."""
    joints = [joint for joint in robot.moving_joints if not joint.drive.is_trivial]
    if not joints:
        return []

    def column(header: str, unit: str, values: Iterable[sp.Expr]) -> TableColumn:
        return (header, unit, "c", [f"${printer.doprint(table_value(v))}$" for v in values])

    drives = [joint.drive for joint in joints]
    index, joint_name = _joint_columns(joints)
    groups = [
        [joint_name,
         column("$J_{m}$", r"(kg\,m$^2$)", (drive.motor_inertia for drive in drives)),
         column("$G$", "", (drive.gear_ratio for drive in drives))],
        [column("$B$", r"(N\,m\,s/rad)", (drive.viscous_friction for drive in drives)),
         column("$T_{c}^{+}$", r"(N\,m)", (drive.coulomb_friction[0] for drive in drives)),
         column("$T_{c}^{-}$", r"(N\,m)", (drive.coulomb_friction[1] for drive in drives))],
    ]
    return [_tabular(columns, width) for columns in _table_parts(index, groups, width)]


def _joint_columns(joints: Sequence[Joint]) -> tuple[TableColumn, TableColumn]:
    """The index and name columns every joint table starts with."""
    return (("$i$", "", "r", [str(joint.index) for joint in joints]),
            ("joint", "", "l", [rf"\texttt{{{latex_text(joint.name)}}}" for joint in joints]))


def table_value(value: sp.Expr) -> sp.Expr:
    """A file value for a table: exact, or a float when its decimal expansion does not end."""
    if value.is_Rational and exact_decimal(value) is None:
        return sp.Float(value, FLOAT_PRECISION)
    return value


def dh_table(
    robot: Robot, printer: LatexKinematicsPrinter, symbols: Sequence[sp.Symbol], width: PageWidth
) -> list[dict[str, Any]]:
    """The DH table, angles in the file's unit, variables as symbols: one table, or (too wide
    for ``width``) the joints and the DH parameters as separate tables."""
    degrees = robot.angle_unit is AngleUnit.DEG
    angle_unit = "deg" if degrees else "rad"
    unit = latex_text(robot.length_unit)
    variable = dict(zip((j.name for j in robot.moving_joints), symbols, strict=True))

    def angle(value: sp.Expr) -> sp.Expr:
        return value * 180 / sp.pi if degrees else value

    def cell(value: sp.Expr) -> str:
        return f"${printer.doprint(value)}$"

    def theta(joint: Joint) -> sp.Expr:
        if joint.type is JointType.REVOLUTE:
            return variable[joint.name] + angle(joint.offset)
        return angle(joint.theta)

    def d(joint: Joint) -> sp.Expr:
        return variable[joint.name] + joint.offset if joint.type is JointType.PRISMATIC else joint.d

    joints = robot.joints
    # A column of joint variables alone has no unit; a constant angle or offset has one.
    variables_only = all(theta(joint).is_Symbol for joint in joints)
    column = {
        r"$\theta_i$": ("" if variables_only else f"({angle_unit})",
                         [cell(theta(joint)) for joint in joints]),
        "$d_i$": (f"({unit})", [cell(d(joint)) for joint in joints]),
        "$a_i$": (f"({unit})", [cell(joint.a) for joint in joints]),
        r"$\alpha_i$": (f"({angle_unit})", [cell(angle(joint.alpha)) for joint in joints]),
    }
    if robot.convention is Convention.STANDARD:
        names = [r"$\theta_i$", "$d_i$", "$a_i$", r"$\alpha_i$"]
        headers = names
    else:
        names = [r"$\alpha_i$", "$a_i$", r"$\theta_i$", "$d_i$"]
        headers = [r"$\alpha_{i-1}$", "$a_{i-1}$", r"$\theta_i$", "$d_i$"]
    index, joint_name = _joint_columns(joints)
    groups = [
        [joint_name,
         ("type", "", "l", [joint.type.value for joint in joints])],
        [(header, column[name][0], "c", column[name][1])
         for header, name in zip(headers, names, strict=True)],
    ]
    if any(joint.limits for joint in joints):
        groups.append([("limits", _motion_unit(joints, angle_unit, unit), "c",
                        [_limits_cell(joint, printer, degrees) for joint in joints])])
    return [_tabular(columns, width) for columns in _table_parts(index, groups, width)]


def _motion_unit(joints: Sequence[Joint], angle_unit: str, length_unit: str) -> str:
    """The unit of a column of joint motions or limits: the angle's for revolute joints,
    the length's for prismatic ones, both (``(deg, mm)``) for an arm with both."""
    types = {joint.type for joint in joints if joint.is_moving}
    units = [unit for kind, unit in ((JointType.REVOLUTE, angle_unit),
                                     (JointType.PRISMATIC, length_unit)) if kind in types]
    return f"({', '.join(units)})"


def _table_parts(index: TableColumn, groups: Sequence[Sequence[TableColumn]],
                 width: PageWidth) -> list[list[TableColumn]]:
    """The column ``groups`` as one table after the ``index`` column, or, when that is wider
    than ``width``, as several, each starting with ``index`` and holding as many whole
    groups as fit."""
    parts: list[list[TableColumn]] = [[index]]
    for group in groups:
        if len(parts[-1]) > 1 and _joint_table_width([*parts[-1], *group]) > width.text:
            parts.append([index])
        parts[-1].extend(group)
    return parts


def joint_table(
    robot: Robot, printer: LatexKinematicsPrinter, symbols: Sequence[sp.Symbol], width: PageWidth
) -> list[dict[str, Any]]:
    """The joint-form table: type, origin, axis, motion (variable plus offset) and limits of
    each row, angles in the file's unit; as two tables (joints, then origins and axes) when
    one is too wide for the page."""
    degrees = robot.angle_unit is AngleUnit.DEG
    angle_unit = "deg" if degrees else "rad"
    unit = latex_text(robot.length_unit)
    variable = dict(zip((j.name for j in robot.moving_joints), symbols, strict=True))

    def angle(value: sp.Expr) -> sp.Expr:
        if degrees:
            value = value * 180 / sp.pi
            if value.is_number and not value.is_Rational:
                value = value.evalf(FLOAT_PRECISION)
        return table_value(value)

    def triple(values: Iterable[sp.Expr]) -> str:
        return "$(" + ", ".join(printer.doprint(value) for value in values) + ")$"

    def motion(joint: Joint) -> str:
        if not joint.is_moving:
            return "--"
        offset = angle(joint.offset) if joint.type is JointType.REVOLUTE else joint.offset
        return f"${printer.doprint(variable[joint.name] + table_value(offset))}$"

    joints = robot.joints
    index, joint_name = _joint_columns(joints)
    described = [
        joint_name,
        ("type", "", "l", [joint.type.value for joint in joints]),
        ("motion", _motion_unit(joints, angle_unit, unit), "c", [motion(joint) for joint in joints]),
    ]
    if any(joint.limits for joint in joints):
        described.append(("limits", _motion_unit(joints, angle_unit, unit), "c",
                          [_limits_cell(joint, printer, degrees) for joint in joints]))
    placed = [
        ("origin $xyz$", f"({unit})", "c",
         [triple(table_value(value) for value in joint.origin.xyz) for joint in joints]),
        ("origin $rpy$", f"({angle_unit})", "c",
         [triple(angle(value) for value in joint.origin.rpy) for joint in joints]),
        ("axis $u$", "", "c",
         [triple(joint.axis) if joint.is_moving else "--" for joint in joints]),
    ]
    whole = [index, *described[:2], *placed, *described[2:]]
    parts = ([whole] if _joint_table_width(whole) <= width.text
             else [[index, *described], [index, *placed]])
    return [_tabular(columns, width) for columns in parts]


def _joint_table_width(columns: Sequence[TableColumn]) -> float:
    """Estimated width in em (10 pt) of columns set in \\small with 3 pt between them."""
    return sum(0.9 * max(_cell_width(cell) for cell in (header, unit, *cells)) + 0.6
               for header, unit, _, cells in columns)


def _tabular(columns: Sequence[TableColumn], width: PageWidth) -> dict[str, Any]:
    """A table of (header, unit, alignment, cells) columns; when it is too wide, a
    ``tabularx`` whose joint names take the width the other columns leave, broken after
    their underscores."""
    headers, units, alignments, cells = zip(*columns, strict=True)
    spec = "".join(alignments)
    begin, end = rf"\begin{{tabular}}{{{spec}}}", r"\end{tabular}"
    if "joint" in headers and _joint_table_width(columns) > width.text:
        name = headers.index("joint")
        spec = spec[:name] + r">{\raggedright\arraybackslash}X" + spec[name + 1:]
        begin, end = rf"\begin{{tabularx}}{{\linewidth}}{{{spec}}}", r"\end{tabularx}"
        cells = (*cells[:name], [breakable(cell) for cell in cells[name]], *cells[name + 1:])
    return {"begin": begin, "end": end, "header": " & ".join(headers),
            "units": " & ".join(units), "rows": [" & ".join(row) for row in zip(*cells)]}


def breakable(text: str) -> str:
    """LaTeX text (a joint name, a file path) that may break after each underscore."""
    return text.replace(r"\_", r"\_\allowbreak{}")


def _limits_cell(joint: Joint, printer: LatexKinematicsPrinter, degrees: bool) -> str:
    """``[low, high]`` in the file's unit; radian limits that are ``k·π/n`` (n ≤ 12) print so."""
    if joint.limits is None:
        return "--"
    revolute = joint.type is JointType.REVOLUTE
    values = []
    for value in joint.limits:
        if revolute and degrees:
            values.append(sp.Float(value * 180 / float(sp.pi)))
            continue
        turns = sp.Rational(value / float(sp.pi)).limit_denominator(12)
        exact = revolute and turns != 0 and abs(float(turns * sp.pi) - value) < 1e-12
        values.append(turns * sp.pi if exact else sp.Float(value))
    low, high = (printer.doprint(value) for value in values)
    return f"$[{low}, {high}]$"
