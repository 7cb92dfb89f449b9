"""The kinematics part of the write-up: links, frames, axes, J and J̇ laid out; the generic link."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import sympy as sp

from derive.codegen.latex.factoring import trig_factored
from derive.codegen.latex.layout import (
    EQUALS,
    Layout,
    OperationBudget,
    bmatrix,
    bmatrix_width,
    display,
    equation_width,
    gathered,
    math_list,
    quantity,
    text_note,
)
from derive.codegen.latex.measure import PageWidth, latex_width
from derive.codegen.latex.printer import LatexKinematicsPrinter
from derive.model.robot import Convention, Joint, JointType
from derive.symbolic.kinematics import (
    EXPAND_MAX_TERMS,
    Kinematics,
    expanded_terms_bound,
    fold_squares,
    placement_matrix,
)
from derive.symbolic.kinematics import FLOAT_DIGITS as FLOAT_PRECISION


def tidy_matrix(matrix: sp.Matrix, joint_order: Sequence[sp.Symbol] = ()) -> sp.Matrix:
    """``matrix`` with its floats merged per term (:func:`merge_floats`), ``sin² + cos²``
    folded where that shortens an entry (:func:`fold_squares`) and its shared sines and
    cosines taken out as Craig does (:func:`trig_factored`, joints in ``joint_order``)."""
    return matrix.applyfunc(
        lambda entry: trig_factored(fold_squares(merge_floats(entry)), joint_order))


def merge_floats(expr: sp.Expr) -> sp.Expr:
    """An entry holding floats, expanded with each term's constant evaluated to one float.

    A base or tool rotation by 37.5° leaves ``(0.0868 - 0.168 \\sqrt{3}) (l_1 + …)``; the
    write-up prints ``-0.204874 l_{1} + …``. Entries without floats stay exact and as they are,
    and so do entries whose expansion could exceed ``EXPAND_MAX_TERMS`` terms.
    """
    if not expr.has(sp.Float) or expanded_terms_bound(expr, EXPAND_MAX_TERMS) > EXPAND_MAX_TERMS:
        return expr
    terms = []
    for term in sp.Add.make_args(sp.expand(expr)):
        constant, rest = term.as_independent(*term.free_symbols, as_Add=False)
        terms.append(constant.evalf(FLOAT_PRECISION) * rest)
    return sp.Add(*terms)


def kinematics_form(kin: Kinematics, layout: Layout, last: str, rate_of_jacobian: sp.Matrix
                    ) -> dict[str, Any]:
    """All matrices of the write-up in one notation, laid out for the page; J̇
    (``rate_of_jacobian``, 6×DOF in q and q̇) only when every entry is within the budget.

    An entry over the budget is not printed expanded: its frame is written by its columns
    from the previous frame's (:func:`frame_by_columns`), a joint-form axis as
    ``u_x x_i + u_y y_i + u_z z_i``, a column of J by its rule from the printed z and o."""
    robot = kin.robot
    prefix = f"derive:{robot.name}:"
    rows = len(robot.joints)
    frame_names = [str(i) for i in range(1, rows)] + [last]

    def homogeneous(name: str, frame: str, matrix: sp.Matrix, label: str) -> list[dict[str, str]]:
        columns = [f"{axis}_{{{frame}}}" for axis in "xyzo"]
        return layout.matrix(name, matrix, label, columns, constant_rows=1)

    def frame_definition(row: int) -> str:
        """H_0^row as a product: ``H_{0}^{row-1} A_{row}``, the tool applied to the last row."""
        before = f"H_{{0}}^{{{row - 1}}} " if row > 1 or robot.base is not None else ""
        tool = r" T_{\mathrm{tool}}" if row == rows and robot.tool is not None else ""
        return f"{before}A_{{{row}}}{tool}"

    links = [
        {"index": i, "name": f"A_{{{i}}}", "label": f"{prefix}A_{i}",
         "displays": layout.matrix(f"A_{{{i}}}", matrix, f"{prefix}A_{i}",
                                   blocks=(f"R_{{{i}}}", f"p_{{{i}}}"))}
        for i, matrix in enumerate(kin.link_transforms, start=1)
    ]
    def frame(row: int, frame: str, matrix: sp.Matrix) -> dict[str, Any]:
        """H_0^frame expanded, or by its columns when its entries exceed the budget."""
        name, label = f"H_{{0}}^{{{frame}}}", f"{prefix}H_0_{frame}"
        previous = "0" if row == 1 else frame_names[row - 2]
        by_columns = not layout.budget.fits(matrix) and (previous != "0" or robot.base is not None)
        if by_columns:
            local = kin.link_transforms[row - 1]
            if row == rows and robot.tool is not None:
                local = local * placement_matrix(robot.tool)
            displays = frame_by_columns(layout, name, frame, previous, tidy_matrix(local, kin.q),
                                        label, frame_definition(row))
        else:
            displays = homogeneous(name, frame, matrix, label)
        return {"frame": frame, "name": name, "label": label, "displays": displays,
                "by_columns": by_columns}

    frames = [frame(row, name, matrix) for row, (name, matrix)
              in enumerate(zip(frame_names, kin.transforms, strict=True), start=1)]
    base = tool = None
    if robot.base is not None:
        base = {"name": "H_{0}^{0}", "label": f"{prefix}H_0_0",
                "displays": homogeneous("H_{0}^{0}", "0", kin.frames[0], f"{prefix}H_0_0")}
    if robot.tool is not None:
        tool = {"name": r"T_{\mathrm{tool}}", "label": f"{prefix}T_tool",
                "displays": layout.matrix(r"T_{\mathrm{tool}}", placement_matrix(robot.tool),
                                          f"{prefix}T_tool", blocks=(r"R_{\mathrm{tool}}",
                                                                     r"p_{\mathrm{tool}}"))}
    offset = 1 if robot.convention is Convention.STANDARD else 0
    columns = []
    vectors = []
    combined: dict[str, sp.Expr] = {}  # joint-form axes too long to expand: u_x x_i + …
    frame_axes: dict[sp.Symbol, str] = {}
    joint_axis_names: list[str] = []
    origin_names: list[str] = []
    for k, (joint, (axis, origin)) in enumerate(
        zip(robot.moving_joints, kin.joint_axes, strict=True), start=1
    ):
        frame = str(joint.index - offset)
        z = _axis_name(robot.convention, frame)
        joint_axis_names.append(z)
        origin_names.append(f"o_{{{frame}}}")
        columns.append({
            "index": k,
            "joint": joint.latex,
            "type": joint.type.value,
            "rule": _column_rule(joint, z, frame, last),
        })
        if not robot.convention.is_dh and not layout.budget.fits(axis):
            basis = [sp.Symbol(f"derive_vector_{name}{frame}") for name in "xyz"]
            frame_axes.update({symbol: f"{name}_{{{frame}}}"
                               for symbol, name in zip(basis, "xyz", strict=True)})
            combined[z] = sum((u * e for u, e in zip(joint.axis, basis, strict=True)),
                              sp.Integer(0))
        else:
            vectors.append((z, axis, None))
        vectors.append((f"o_{{{frame}}}", origin, None))
    vectors.append((f"o_{{{last}}}", kin.transforms[-1][:3, 3], None))
    source = ("columns 3 and 4 of $H_{0}^{i}$" if robot.convention.is_dh
              else "column 4 of $H_{0}^{i}$")
    axes = layout.vectors(list({item[0]: item for item in vectors}.values()), source)
    if combined:  # {}^{0}u_{i} = R_0^i u_i = u_x x_i + u_y y_i + u_z z_i
        axes += layout.with_symbols(frame_axes).entry_displays(list(combined.items()))
    reference = f"o_{{{last}}}"
    jacobian_axes = [axis if joint.type is JointType.REVOLUTE else None
                     for joint, axis in zip(robot.moving_joints, joint_axis_names, strict=True)]
    rules = [rf"{axis} \times ({reference} - {origin})" if joint.type is JointType.REVOLUTE
             else axis for joint, axis, origin
             in zip(robot.moving_joints, joint_axis_names, origin_names, strict=True)]
    jacobian = {"label": f"{prefix}J",
                "displays": jacobian_displays(layout, kin.jacobian, f"{prefix}J",
                                              jacobian_axes, rules)}
    jacobian["note"] = (_jacobian_note(robot, layout.printer, reference)
                        if len(jacobian["displays"]) > 1 else None)
    rate = None
    if layout.budget.fits(rate_of_jacobian):
        rate = {"label": f"{prefix}Jdot", **quantity(
            layout, r"\dot{J}", rate_of_jacobian, f"{prefix}Jdot", budget=layout.budget)}
    by_columns = next((item["frame"] for item in frames if item["by_columns"]), None)
    return {"links": links, "frames": frames, "base": base, "tool": tool, "columns": columns,
            "axes": axes, "by_columns": by_columns, "jacobian": jacobian, "jacobian_rate": rate,
            "reference_point": reference}


def _jacobian_note(robot: Any, printer: LatexKinematicsPrinter, reference: str) -> str:
    """Text for a fragment that writes J in the names of the axes and origins: what they
    are, and the column rule (``derivation.tex`` states both in its own sections)."""
    z = "z" if robot.convention.is_dh else "{}^{0}u"
    rule = (rf"column~$k$ of $J$ is $[{z} \times (o_{{n}} - o);\ {z}]$ for a revolute joint "
            rf"and $[{z};\ 0]$ for a prismatic one, ${z}$ and $o$ its axis and origin, "
            rf"$o_{{n}} = {reference}$")
    if not robot.convention.is_dh:
        axes = ", ".join(f"$u_{{{joint.index}}} = ("
                         + ", ".join(printer.doprint(value) for value in joint.axis) + ")$"
                         for joint in robot.moving_joints)
        return (r"Here ${}^{0}u_{i} = R_{0}^{i} u_{i}$ is the axis of the joint of row~$i$ in "
                r"the base frame, $R_{0}^{i}$ the rotation of $H_{0}^{i}$ and $u_{i}$ the axis "
                f"in frame~$i$ ({axes}), and $o_{{i}}$ is the fourth column of $H_{{0}}^{{i}}$; "
                + rule + ".")
    first = (r"$z_{0}$, $o_{0}$ those of $H_{0}^{0}$" if robot.base is not None
             else r"$z_{0} = (0, 0, 1)$, $o_{0} = 0$")
    row = ("$z_{i-1}$, $o_{i-1}$" if robot.convention is Convention.STANDARD
           else "$z_{i}$, $o_{i}$")
    return (r"Here $z_{i}$ and $o_{i}$ are the third and fourth columns of $H_{0}^{i}$ "
            f"({first}); {rule} ({row} for the joint of row~$i$).")


def _axis_name(convention: Convention, frame: str) -> str:
    """The joint axis in the base frame: DH's ``z_{i}``; the joint form's ``{}^{0}u_{i}``,
    which is not column 3 of H_0^i (``z_{i}`` when that matrix is written by its columns)."""
    return f"z_{{{frame}}}" if convention.is_dh else f"{{}}^{{0}}u_{{{frame}}}"


def _column_rule(joint: Joint, z: str, frame: str, last: str) -> str:
    o = f"o_{{{frame}}}"
    if joint.type is JointType.REVOLUTE:
        return rf"\begin{{bmatrix}} {z} \times (o_{{{last}}} - {o}) \\ {z} \end{{bmatrix}}"
    return rf"\begin{{bmatrix}} {z} \\ 0 \end{{bmatrix}}"


def frame_by_columns(layout: Layout, name: str, frame: str, previous: str, local: sp.Matrix,
                     label: str, definition: str) -> list[dict[str, str]]:
    """``H_0^i = H_0^{i-1} A_i`` written by its columns in terms of frame i-1's, for a
    frame whose expanded entries are longer than the budget: ``x_{i} = c_{i} x_{i-1} +
    s_{i} y_{i-1}``, …, ``o_{i} = o_{i-1} + a_{i} c_{i} x_{i-1} + …``.

    Args:
        name: LaTeX of the frame's matrix (``H_{0}^{7}``).
        frame, previous: names of frame i and frame i-1 (``"7"``, ``"6"``).
        local: the 4x4 transform from frame i-1 to frame i (A_i, the tool applied).
        label: the ``\\label`` of the first display.
        definition: LaTeX of the product (``H_{0}^{6} A_{7}``).
    """
    axes = {axis: sp.Symbol(f"derive_vector_{axis}{previous}") for axis in "oxyz"}
    by_previous = layout.with_symbols(
        {symbol: f"{axis}_{{{previous}}}" for axis, symbol in axes.items()})
    basis = [axes["x"], axes["y"], axes["z"]]
    columns = [sum((local[k, j] * basis[k] for k in range(3)), sp.Integer(0))
               for j in range(3)]
    columns.append(axes["o"] + sum((local[k, 3] * basis[k] for k in range(3)), sp.Integer(0)))
    cells = [[f"{axis}_{{{frame}}}" for axis in "xyzo"], ["0", "0", "0", "1"]]
    skeleton = bmatrix(cells)
    if latex_width(f"{name} = {definition} = ") + bmatrix_width(cells) <= layout.width.display:
        first = f"{name} = {definition} = {skeleton}"
    else:
        first = f"\\begin{{split}}\n{name} &= {definition} \\\\\n&= {skeleton}\n\\end{{split}}"
    entries = [(f"{axis}_{{{frame}}}", column)
               for axis, column in zip("xyzo", columns, strict=True)]
    return [display("equation", f"{first}\n\\label{{{label}}}"),
            *by_previous.entry_displays(entries)]


def jacobian_displays(layout: Layout, matrix: sp.Matrix, label: str,
                      axes: Sequence[str | None], rules: Sequence[str]) -> list[dict[str, str]]:
    """Displays of the 6×n Jacobian ``J``, its linear block (rows 1–3) ruled off from its
    angular block: one matrix when it fits; else ``J = [J_v; J_ω]`` with
    ``J_ω = [z_0 ⋯ z_{n-1}]`` in the names of the axes printed above (``axes``, None for a
    prismatic joint's 0) and ``J_v`` by its columns ``J_{v,k} = z × (o_n − o) = […]``
    (``rules``), each written out, entry by entry when too wide, or (over the budget)
    named in a line of text."""
    dof = matrix.cols
    if layout.budget.fits(matrix):
        rows = layout.entries(matrix)
        ruled = (r"\begin{bmatrix} " + r" \\ ".join(" & ".join(row) for row in rows[:3])
                 + r" \\ \hline " + r" \\ ".join(" & ".join(row) for row in rows[3:])
                 + r" \end{bmatrix}")
        if equation_width("J", rows) <= layout.width.display:
            return [display("equation", f"J = {ruled}\n\\label{{{label}}}")]
    displays = [display("equation", r"J = \begin{bmatrix} J_{v} \\ \hline J_{\omega} "
                         f"\\end{{bmatrix}}\n\\label{{{label}}}")]
    cells = [axis or "0" for axis in axes]
    if equation_width(r"J_{\omega}", [cells]) > layout.width.line:
        cells = [cells[0], r"\cdots", cells[-1]]
    displays.append(display("equation*", rf"J_{{\omega}} = {bmatrix([cells])}"))
    texts: list[tuple[str, float]] = []
    long = []
    for k in range(dof):
        name, column, rule = f"J_{{v,{k + 1}}}", matrix[:3, k], rules[k]
        if axes[k] is None:  # prismatic: the axis itself
            texts.append((f"{name} = {rule}", latex_width(name) + EQUALS + latex_width(rule)))
            continue
        if not layout.budget.fits(column):
            long.append(name)
            continue
        if column.is_zero_matrix:  # the axis passes through o_n (a wrist centre)
            stated = f"{name} = {rule} = 0"
            texts.append((stated, latex_width(stated)))
            continue
        rows = layout.entries(column)
        width = equation_width(name, rows)
        stated = f"{name} = {rule} = "
        if latex_width(stated) + bmatrix_width(rows) <= layout.width.line:
            texts.append((stated + bmatrix(rows), latex_width(stated) + bmatrix_width(rows)))
        elif width <= layout.width.line:
            texts.append((f"{name} = {bmatrix(rows)}", width))
        else:
            displays += gathered(texts, layout.width.line)
            texts = []
            displays += layout.scalars(
                [(f"J_{{{r + 1}{',' if dof > 9 else ''}{k + 1}}}", column[r]) for r in range(3)])
    displays += gathered(texts, layout.width.line)
    if long:
        displays.append(text_note(
            f"{math_list(long)}: over {layout.budget.limit} operations each, not written out; "
            r"each is $z \times (o_{n} - o)$ of its joint's axis and origin above."))
    return displays


def generic_link(convention: Convention, width: PageWidth) -> dict[str, Any]:
    """The convention's A_i in symbols, e.g. Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i), multiplied out;
    in the shorthand ``c_{\\theta_{i}}`` (``shorthand`` true) when the cos/sin form is wider
    than ``width``."""
    # Symbol names only fix the factor order (θ before α); the LaTeX comes from ``names``.
    theta, d, a, alpha = sp.symbols("g1 g2 g3 g4", real=True)
    if convention is Convention.STANDARD:
        matrix = _rz(theta) * _translation(0, 0, d) * _translation(a, 0, 0) * _rx(alpha)
        names = {theta: r"\theta_{i}", d: "d_{i}", a: "a_{i}", alpha: r"\alpha_{i}"}
    else:
        matrix = _rx(alpha) * _translation(a, 0, 0) * _rz(theta) * _translation(0, 0, d)
        names = {theta: r"\theta_{i}", d: "d_{i}", a: "a_{i-1}", alpha: r"\alpha_{i-1}"}
    order = (theta, d, a, alpha)
    rows = Layout(LatexKinematicsPrinter(names, order), OperationBudget()).entries(matrix)
    if equation_width("A_{i}", rows) <= width.line:
        return {"body": bmatrix(rows), "shorthand": False}
    printer = LatexKinematicsPrinter(names, order, {theta: names[theta], alpha: names[alpha]})
    return {"body": bmatrix(Layout(printer, OperationBudget()).entries(matrix)),
            "shorthand": True}


def _translation(x: sp.Expr, y: sp.Expr, z: sp.Expr) -> sp.Matrix:
    matrix = sp.eye(4)
    matrix[:3, 3] = sp.Matrix([x, y, z])
    return matrix


def _rz(angle: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])


def _rx(angle: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])
