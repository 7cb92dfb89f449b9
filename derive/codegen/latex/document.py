"""The write-up's view model: every string ``templates/latex/*.tex.jinja`` render, assembled."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import sympy as sp

from derive.codegen.latex.base_form import base_parameter_context
from derive.codegen.latex.dynamics import (
    MAX_DYNAMICS_OPERATIONS,
    dynamics_context,
    dynamics_form,
    dynamics_matrices,
    mass_symbols,
    recursive_dynamics_matrices,
)
from derive.codegen.latex.frames import generic_link, kinematics_form, tidy_matrix
from derive.codegen.latex.inverse_kinematics import inverse_kinematics_context
from derive.codegen.latex.layout import MAX_OPERATIONS, Layout, OperationBudget
from derive.codegen.latex.measure import (
    TWO_COLUMN_MAX_WIDTH,
    WIDTH_PRESETS,
    PageWidth,
    page_width,
)
from derive.codegen.latex.notation import (
    dotted,
    numbered_symbols,
    shorthand_legend,
    shorthand_subscripts,
    symbol_clashes,
    symbol_list,
    trig_angles,
    with_length_symbols,
)
from derive.codegen.latex.printer import FLOAT_DIGITS, LatexKinematicsPrinter, latex_text
from derive.codegen.latex.tables import breakable, dh_table, joint_table
from derive.codegen.spec import PreparedRoutine
from derive.model.robot import LATEX_SYMBOL, AngleUnit, Convention, default_latex
from derive.symbolic.dynamics import Dynamics, rate_symbols
from derive.symbolic.jacobian_dot import jacobian_rate
from derive.symbolic.kinematics import Kinematics

if TYPE_CHECKING:
    from derive.codegen.identification_routines import Identification

TIDY_MAX_OPERATIONS = 600  # matrices with longer entries are not tidied (they are not printed)
# jinja2 syntax of the LaTeX templates: LaTeX's braces, % and # stay literal.
LATEX_SYNTAX = {
    "block_start_string": "<%",
    "block_end_string": "%>",
    "variable_start_string": "<<",
    "variable_end_string": ">>",
    "comment_start_string": "<#",
    "comment_end_string": "#>",
}


def latex_context(
    kin: Kinematics, routines: tuple[PreparedRoutine, ...], dyn: Dynamics | None = None,
    width: PageWidth | None = None, ident: Identification | None = None,
) -> dict[str, Any]:
    """Everything ``templates/latex/*.tex.jinja`` render, as strings (``routines`` unused),
    every display laid out for ``width`` (default: ``onecolumn``, 345 pt).

    The write-up is symbolic: it prints ``Kinematics`` and the closed forms of ``Dynamics``
    (parameters as symbols, no CSE). Each matrix is printed in two forms: ``forms.plain``
    (``\\cos\\theta_{1}``, for ``equations.tex``) and ``forms.shorthand`` (``c_{1}``,
    ``s_{23}``, listed in ``legend``; for ``derivation.tex`` and ``equations_shorthand.tex``,
    labels ``derive:<robot>:short:…``). Entries longer than ``MAX_OPERATIONS`` operations
    (M, g, C: ``MAX_DYNAMICS_OPERATIONS``) are not written out expanded. With ``ident`` (the
    regressor and base parameters of a robot with inertial data), ``base`` holds M and g
    in the base parameters and their table (:func:`base_parameter_context`).

    Raises:
        ValueError: a joint's ``latex`` is neither one symbol nor the default for its name
            (possible only for a ``Robot`` built without the loader).
    """
    del routines
    width = width or page_width()
    inverse = inverse_kinematics_context(kin, width, f"derive:{kin.robot.name}:")
    for joint in kin.robot.joints:
        if not (LATEX_SYMBOL.match(joint.latex) or joint.latex == default_latex(joint.name)):
            raise ValueError(
                f"joint {joint.index} ({joint.name}): latex {joint.latex!r} is not one symbol")
    robot = numbered_symbols(kin.robot)
    renamed = robot is not kin.robot
    if renamed:
        kin = dataclasses.replace(kin, robot=robot)
        dyn = dataclasses.replace(dyn, kin=kin) if dyn is not None else None
    lengths: dict[sp.Symbol, tuple[str, sp.Expr]] = {}
    length_kin = None
    if robot.symbolic_lengths:
        kin, lengths = with_length_symbols(kin)
        length_kin = kin if lengths else None
    symbol_names = {
        symbol: joint.latex for symbol, joint in zip(kin.q, robot.moving_joints, strict=True)}
    symbol_names.update({symbol: name for symbol, (name, _) in lengths.items()})
    symbol_names.update({p.symbol: default_latex(p.name) for p in robot.parameters})
    budget = OperationBudget()
    tidy_budget = OperationBudget(TIDY_MAX_OPERATIONS)
    for kinematics_budget in (budget, tidy_budget):
        kinematics_budget.exclude(kin.definitions)
    dynamics_budget = OperationBudget(MAX_DYNAMICS_OPERATIONS)
    dynamics: dict[str, sp.Matrix] = {}
    if dyn is not None:
        for rates, command in ((dyn.qd, r"\dot"), (dyn.qdd, r"\ddot")):
            symbol_names.update({rate: dotted(joint.latex, command)
                                 for rate, joint in zip(rates, robot.moving_joints, strict=True)})
        if kin.definitions:  # a long chain: closed forms far beyond the write-up's bound
            dynamics = recursive_dynamics_matrices(dyn)
            for quantity in (dyn.mass_matrix, dyn.gravity, dyn.coriolis):
                dynamics_budget.exclude(quantity.definitions)
        else:
            dynamics = dynamics_matrices(dyn)
    written = [sp.Matrix([entry for entry in matrix if dynamics_budget.entry_fits(entry)])
               for matrix in dynamics.values()]

    def tidy(matrix: sp.Matrix) -> sp.Matrix:
        return tidy_matrix(matrix, kin.q) if tidy_budget.fits(matrix) else matrix

    kin = dataclasses.replace(
        kin,
        link_transforms=tuple(tidy(matrix) for matrix in kin.link_transforms),
        frames=tuple(tidy(matrix) for matrix in kin.frames),
        transforms=tuple(tidy(matrix) for matrix in kin.transforms),
        joint_axes=tuple((tidy(z), tidy(o)) for z, o in kin.joint_axes),
        jacobian=tidy(kin.jacobian),
    )
    velocities = dyn.qd if dyn is not None else rate_symbols(kin, "qd")
    if dyn is None:
        symbol_names.update({rate: dotted(joint.latex, r"\dot")
                             for rate, joint in zip(velocities, robot.moving_joints, strict=True)})
    rate_form = jacobian_rate(kin, velocities)
    for kinematics_budget in (budget, tidy_budget):
        kinematics_budget.exclude(rate_form.definitions)
    rate_of_jacobian = tidy(rate_form.matrix)
    masses = mass_symbols(robot)
    rates = (*dyn.qd, *dyn.qdd) if dyn is not None else velocities
    plain = LatexKinematicsPrinter(symbol_names, kin.q, leading=masses, trailing=rates)
    standard = robot.convention is Convention.STANDARD
    last = "t" if robot.tool is not None else str(len(robot.joints))
    matrices = [matrix for matrix in (
        *kin.link_transforms, *kin.transforms, kin.jacobian,
        *(m for axis in kin.joint_axes for m in axis), rate_of_jacobian)
        if budget.fits(matrix)] + written
    subscripts = shorthand_subscripts(robot, kin.q, trig_angles(matrices, kin.q))
    short = LatexKinematicsPrinter(symbol_names, kin.q, subscripts, leading=masses,
                                   trailing=rates)
    prefix = f"derive:{robot.name}:"
    names = [latex_text(joint.name) for joint in robot.moving_joints]
    if not robot.convention.is_dh:  # URDF names are long
        names = [breakable(name) for name in names]
    legend = shorthand_legend(subscripts, plain, width)
    table = (dh_table if robot.convention.is_dh else joint_table)(robot, plain, kin.q, width)
    equations_of_motion = (dynamics_context(dyn, dynamics, plain, dynamics_budget, width)
                           if dyn else None)
    tables = [*table, *(equations_of_motion["drives"] if equations_of_motion else ())]
    return {
        "width": {"points": f"{width.points:g}", "name": width.name,
                  "options": width.documentclass_options, "geometry": width.geometry},
        "narrow": width.points < WIDTH_PRESETS["onecolumn"],
        "one_column": width.points > TWO_COLUMN_MAX_WIDTH,
        "uses_tabularx": any("tabularx" in part["begin"] for part in tables),
        "title": latex_text(robot.title),
        "robot_name": latex_text(robot.name),
        "source": breakable(latex_text(robot.source.path).replace("/", r"/\allowbreak{}")),
        "convention": robot.convention.value,
        "standard": standard,
        "joint_form": not robot.convention.is_dh,
        "rows": len(robot.joints),
        "dof": robot.dof,
        "last_frame": last,
        "length_unit": latex_text(robot.length_unit),
        "angle_unit": "degrees" if robot.angle_unit is AngleUnit.DEG else "radians",
        "has_tool": robot.tool is not None,
        "has_base": robot.base is not None,
        "table": table,
        "notes": [latex_text(note) for note in robot.notes],
        "numbered_symbols": renamed,
        "symbol_clashes": symbol_clashes(robot),
        "lengths": [f"{name} = {plain.doprint(value)}" for name, value in lengths.values()],
        "parameters": [
            f"{default_latex(p.name)} = {plain.doprint(p.value)}" for p in robot.parameters],
        "joint_symbols": symbol_list([joint.latex for joint in robot.moving_joints], width),
        "joint_names": ", ".join(rf"\texttt{{{name}}}" for name in names),
        "generic_link": generic_link(robot.convention, width) if robot.convention.is_dh else None,
        "has_floats": any(entry.atoms(sp.Float) for m in matrices for entry in m),
        "float_digits": FLOAT_DIGITS,
        "legend": legend,
        "max_operations": MAX_OPERATIONS,
        "legend_label": f"{prefix}legend",
        "label_prefix": prefix,
        "short_label_prefix": f"{prefix}short:",
        "dynamics": equations_of_motion,
        "inverse_kinematics": inverse,
        "base": (base_parameter_context(ident, dyn, short, width, prefix, length_kin,
                                        {symbol: value for symbol, (_, value) in lengths.items()})
                 if ident is not None and dyn is not None and not kin.definitions else None),
        "forms": {
            name: {**kinematics_form(kin, Layout(printer, budget, width), last, rate_of_jacobian),
                   "dynamics": dynamics_form(dynamics, Layout(printer, budget, width), prefix,
                                              dynamics_budget) if dyn else None}
            for name, printer in (("plain", plain), ("shorthand", short))
        },
    }
