"""The kinematics part of the write-up: links, frames, axes, J and J̇ laid out; the generic link."""

from __future__ import annotations

from typing import Any

import sympy as sp

from derive.codegen.latex.layout import (
    Layout,
    OperationBudget,
    bmatrix,
    bmatrix_width,
    display,
    equation_width,
    name_lines,
    named_entries,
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


def tidy_matrix(matrix: sp.Matrix) -> sp.Matrix:
    """``matrix`` with its floats merged per term (:func:`merge_floats`) and ``sin² + cos²``
    folded where that shortens an entry (:func:`fold_squares`)."""
    return matrix.applyfunc(lambda entry: fold_squares(merge_floats(entry)))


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
         "displays": layout.matrix(f"A_{{{i}}}", matrix, f"{prefix}A_{i}")}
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
            displays = frame_by_columns(layout, name, frame, previous, tidy_matrix(local),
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
                                          f"{prefix}T_tool")}
    offset = 1 if robot.convention is Convention.STANDARD else 0
    columns = []
    vectors = []
    combined: dict[str, sp.Expr] = {}  # joint-form axes too long to expand: u_x x_i + …
    frame_axes: dict[sp.Symbol, str] = {}
    for k, (joint, (axis, origin)) in enumerate(
        zip(robot.moving_joints, kin.joint_axes, strict=True), start=1
    ):
        frame = str(joint.index - offset)
        z = _axis_name(robot.convention, frame)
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
    source = (r"\text{columns 3 and 4 of } H_{0}^{i}" if robot.convention.is_dh
              else r"\text{column 4 of } H_{0}^{i}")
    axes = layout.vectors(list({item[0]: item for item in vectors}.values()), source)
    if combined:  # {}^{0}u_{i} = R_0^i u_i = u_x x_i + u_y y_i + u_z z_i
        axes += layout.with_symbols(frame_axes).entry_displays(list(combined.items()))
    jacobian = {"label": f"{prefix}J",
                "displays": jacobian_displays(layout, kin.jacobian, f"{prefix}J")}
    rate = None
    if layout.budget.fits(rate_of_jacobian):
        rate = {"label": f"{prefix}Jdot", **layout.quantity(
            r"\dot{J}", rate_of_jacobian, f"{prefix}Jdot", budget=layout.budget)}
    by_columns = next((item["frame"] for item in frames if item["by_columns"]), None)
    return {"links": links, "frames": frames, "base": base, "tool": tool, "columns": columns,
            "axes": axes, "by_columns": by_columns, "jacobian": jacobian, "jacobian_rate": rate,
            "reference_point": f"o_{{{last}}}"}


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


def jacobian_displays(layout: Layout, matrix: sp.Matrix, label: str) -> list[dict[str, str]]:
    """Displays of the 6×n Jacobian ``J``, its linear block (rows 1–3) ruled off from its
    angular block: one matrix when it fits; else ``J = [J_v; J_ω]`` and each block as a
    matrix or, when too wide, entry by entry (its zero entries named in one line); when
    an entry is longer than the budget, ``J = [J_1 ⋯ J_n]``, the columns within it
    written out and the others left to the column rule ``J_k = [z × (o_n − o); z]``."""
    dof = matrix.cols
    if not layout.budget.fits(matrix):
        skeleton = [["J_{1}", r"\cdots", f"J_{{{dof}}}"]]
        definition = f"J = {bmatrix(skeleton)}"
        named = [(f"J_{{{k + 1}}}", matrix[:, k], named_entries("J", matrix, [k]))
                 for k in range(dof)]
        long = [name for name, column, _ in named if not layout.budget.fits(column)]
        which = (", ".join(f"${name}$" for name in long) if len(long) < dof
                 else "every column")
        note = rf"\text{{({which} by the rule above)}}"
        if 2.5 + bmatrix_width(skeleton) + 1.0 + latex_width(note) <= layout.width.display:
            body = f"{definition}\\quad {note}"
        else:
            if latex_width(note) > layout.width.display:  # the names on as many lines as needed
                names = [f"${name}$" for name in long]
                names[-1] += " by the rule above)"
                note = " \\\\\n".join(rf"\text{{{line}}}" for line in name_lines(
                    f"({names[0]}" + ("," if len(names) > 1 else ""), names[1:],
                    layout.width.display))
            body = f"\\begin{{gathered}}\n{definition} \\\\\n{note}\n\\end{{gathered}}"
        short = [item for item in named if layout.budget.fits(item[1])]
        return [display("equation", f"{body}\n\\label{{{label}}}"), *layout.vectors(short)]
    rows = layout.entries(matrix)
    ruled = (r"\begin{bmatrix} " + r" \\ ".join(" & ".join(row) for row in rows[:3])
             + r" \\ \hline " + r" \\ ".join(" & ".join(row) for row in rows[3:])
             + r" \end{bmatrix}")
    if equation_width("J", rows) <= layout.width.display:
        return [display("equation", f"J = {ruled}\n\\label{{{label}}}")]
    displays = [display("equation", r"J = \begin{bmatrix} J_{v} \\ \hline J_{\omega} "
                         f"\\end{{bmatrix}}\n\\label{{{label}}}")]
    for block, top in ((r"J_{v}", 0), (r"J_{\omega}", 3)):
        block_rows = rows[top:top + 3]
        if equation_width(block, block_rows) <= layout.width.line:
            displays.append(display("equation*", f"{block} = {bmatrix(block_rows)}"))
            continue
        entries = [(f"J_{{{r + 1}{',' if dof > 9 else ''}{c + 1}}}", matrix[r, c])
                   for c in range(dof) for r in range(top, top + 3)]
        displays += layout.entry_displays([item for item in entries if item[1] != 0])
        zeros = [name for name, entry in entries if entry == 0]
        if zeros:  # one line for the zero entries, as for M and C
            lines = name_lines(r"\text{zero:}", zeros, layout.width.line)
            displays.append(display("gather*", " \\\\\n".join(lines)))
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
