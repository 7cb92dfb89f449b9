"""The write-up's M, g and C in the base parameters β (τ = Y_b β): their entries, β's table."""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import sympy as sp

from derive.codegen.latex.dynamics import _TrigExpander, _tidy_dynamics_entry, mass_symbols
from derive.codegen.latex.layout import Layout, OperationBudget, math_list, quantity
from derive.codegen.latex.measure import PageWidth
from derive.codegen.latex.printer import LatexKinematicsPrinter
from derive.symbolic.dynamics import Dynamics
from derive.symbolic.kinematics import FLOAT_DIGITS as FLOAT_PRECISION
from derive.symbolic.kinematics import operation_count

if TYPE_CHECKING:
    from derive.codegen.identification_routines import Identification

BASE_MAX_OPERATIONS = 150  # an entry of M or g in β with more is not written out
BASE_WIDTH_FACTOR = 0.9  # of the column, for the displays in β (see base_parameter_context)
EXPAND_MAX_OPERATIONS = 30000  # a row of Y_b with a longer closed-form entry is not expanded
# An entry of a row not expanded: a sum longer than any budget, so it is "not written out".
_LONG = sp.Add(*sp.symbols("_long0:400"))
FRICTION = ("fv", "fcp", "fcn")  # drive parameters that act through τ_f, never through M or g
_NAME = re.compile(r"([A-Za-z]+?)(\d+)(R?)")


def parameter_latex(name: str) -> str:
    """LaTeX of a standard or base parameter's identifier: ``m2`` → ``m_{2}``, ``ZZ1R`` →
    ``\\mathrm{ZZ}_{1\\mathrm{R}}`` (Khalil & Gautier's names, the R of a regrouped one).

    Example:
        >>> parameter_latex("mx2R"), parameter_latex("Ia3")
        ('\\\\mathrm{mx}_{2\\\\mathrm{R}}', '\\\\mathrm{Ia}_{3}')
    """
    match = _NAME.fullmatch(name)
    if match is None:
        return rf"\mathrm{{{name}}}"
    letters, index, regrouped = match.groups()
    base = letters if letters == "m" else rf"\mathrm{{{letters}}}"
    return base + "_{" + index + (r"\mathrm{R}" if regrouped else "") + "}"


@dataclass(frozen=True)
class BaseForm:
    """M and g written in the base parameters that are not zero for this robot.

    Attributes:
        names: LaTeX of every symbol M and g hold beyond the robot's (β and π's names).
        matrices: ``"M"`` (DOF×DOF), ``"g"`` (DOF×1) and ``"C"`` (DOF×DOF, Christoffel),
            SI coordinates, in the β symbols.
        parameters: per base parameter (LaTeX name, K π in π's symbols, SI value).
        left_out: LaTeX names of the β whose value is 0 (left out of M and g).
        friction: LaTeX names of the friction β that are not zero (they act through τ_f,
            not M or g); zero ones are among the zero β.
    """

    names: dict[sp.Symbol, str]
    matrices: dict[str, sp.Matrix]
    parameters: tuple[tuple[str, sp.Expr, sp.Expr], ...]
    left_out: tuple[str, ...]
    friction: tuple[str, ...]


def base_form(ident: Identification, parameter_values: Mapping[sp.Symbol, sp.Expr],
              masses: Sequence[sp.Symbol] = ()) -> BaseForm:
    """M and g of ``ident``'s robot in its base parameters: M_jk = Σ_b (∂Y_b,jb/∂q̈_k) β_b / s_k
    and g_j = Σ_b Y_b,jb(q, 0, 0) β_b (``s`` the file-to-SI scale of each joint), each entry
    expanded and collected by β (:func:`~derive.codegen.latex.dynamics._tidy_dynamics_entry`).
    ``parameter_values``: the robot's ``[parameters]`` at their defaults, to decide which β
    are zero. A row of Y_b with a closed-form entry of more than ``EXPAND_MAX_OPERATIONS``
    operations is not expanded (the Panda's first two): its entries of g, and of M those
    its symmetric partner does not give, are not written out."""
    base, reg = ident.base, ident.regressor
    dof, count = len(reg.q), len(base.names)
    values = [sp.sympify(value).xreplace(dict(parameter_values)) for value in base.values]
    friction = [k for k, name in enumerate(base.names)
                if name.rstrip("R0123456789") in FRICTION and values[k] != 0]
    zero = [k for k in range(count) if k not in friction and values[k] == 0]
    used = [k for k in range(count) if k not in friction and k not in zero]
    expander = _TrigExpander()
    closed = base.regressor.closed_form()
    memo: dict[sp.Expr, int] = {}
    short = [all(operation_count(closed[j * count + k], memo) <= EXPAND_MAX_OPERATIONS
                 for k in used) for j in range(dof)]
    rest = {symbol: 0 for symbol in (*reg.qd, *reg.qdd)}
    mass = sp.zeros(dof, dof)
    gravity = sp.zeros(dof, 1)
    for j in range(dof):
        if not short[j]:  # too long to expand: not written out
            gravity[j] = _LONG
            mass[j, :] = sp.Matrix([[_LONG] * dof])
            continue
        for k in used:
            entry = expander.expand(closed[j * count + k])
            gravity[j] += entry.xreplace(rest) * base.symbols[k]
            for i in range(dof):
                mass[j, i] += (sp.expand(entry.diff(reg.qdd[i])).xreplace(rest)
                               / reg.si_scale[i] * base.symbols[k])
    for j in range(dof):  # M is symmetric: a long row's entries from the short rows
        for i in range(dof):
            if not short[j] and short[i]:
                mass[j, i] = mass[i, j]
    coriolis = _christoffel(mass, reg.q, reg.qd, reg.si_scale)
    keys = [*(base.symbols[k] for k in used), *masses]
    matrices = {name: matrix.applyfunc(lambda entry, rates=rates: entry if entry is _LONG else
                    _tidy_dynamics_entry(expander.expand(sp.expand(entry)), keys, rates))
                for name, matrix, rates in (("M", mass, ()), ("g", gravity, ()),
                                            ("C", coriolis, reg.qd))}
    names = {symbol: parameter_latex(name) for symbol, name in zip(base.symbols, base.names,
                                                                  strict=True)}
    # π's names, each β's kept parameter first: ZZ1R = ZZ1 − m1 − m2 + Ia1
    standard = [*base.kept, *(k for k in range(len(reg.parameters.names)) if k not in base.kept)]
    names |= {reg.parameters.symbols[k]: parameter_latex(reg.parameters.names[k])
              for k in standard}
    parameters = tuple((names[base.symbols[k]], _rounded(base.expressions[k]),
                        _rounded(values[k]))
                       for k in range(count) if k not in friction)
    return BaseForm(names=names, matrices=matrices, parameters=parameters,
                    left_out=tuple(names[base.symbols[k]] for k in zero),
                    friction=tuple(names[base.symbols[k]] for k in friction))


def _christoffel(mass: sp.Matrix, q: Sequence[sp.Symbol], qd: Sequence[sp.Symbol],
                 scale: Sequence[sp.Expr]) -> sp.Matrix:
    """C of ``mass`` as the derivation builds it, C_kj = Σ_i Γ_ijk (s_i q̇_i) with
    Γ_ijk = ½ (∂M_kj/∂q_i + ∂M_ki/∂q_j − ∂M_ij/∂q_k) in the SI coordinates s∘q (``q``, ``qd``
    in the file's units); an entry that needs an entry of M not expanded is not either."""
    dof = len(q)
    derivative = {(r, c, i): sp.expand(mass[r, c].diff(q[i])) / scale[i]
                  for r in range(dof) for c in range(dof) for i in range(dof)
                  if mass[r, c] is not _LONG}
    coriolis = sp.zeros(dof, dof)
    for k in range(dof):
        for j in range(dof):
            needed = [(k, j, i) for i in range(dof)] + [(k, i, j) for i in range(dof)] + [
                (i, j, k) for i in range(dof)]
            if any(key not in derivative for key in needed):
                coriolis[k, j] = _LONG
                continue
            coriolis[k, j] = sum(
                (derivative[k, j, i] + derivative[k, i, j] - derivative[i, j, k])
                * scale[i] * qd[i] / 2 for i in range(dof))
    return coriolis


def _rounded(expr: sp.Expr) -> sp.Expr:
    """Coefficients as ``FLOAT_PRECISION``-digit floats, integers kept (``ZZ1 + 0.186451 m2``)."""
    return expr.xreplace({number: number.evalf(FLOAT_PRECISION)
                          for number in expr.atoms(sp.Rational) if not number.is_Integer})


def base_parameter_context(ident: Identification, dyn: Dynamics, printer: LatexKinematicsPrinter,
                           width: PageWidth, prefix: str) -> dict[str, Any]:
    """The write-up's base-parameter part: the regrouped β as equations in the standard
    parameters, every β's value, and M and g in β, laid out for ``width`` (labels
    ``<prefix>M_base``, ``<prefix>g_base``)."""
    robot = dyn.kin.robot
    form = base_form(ident, {p.symbol: p.value for p in robot.parameters}, mass_symbols(robot))
    budget = OperationBudget(BASE_MAX_OPERATIONS)
    # The estimate (calibrated on the kinematics) takes m as 0.55 em; cmmi10's is 0.88 and
    # these sums are full of masses and roman capitals: laid out 10 % narrower.
    narrower = PageWidth(BASE_WIDTH_FACTOR * width.points, width.name)
    layout = Layout(printer.with_parameters(form.names), budget, narrower)
    regrouped = [(name, expression) for name, expression, _ in form.parameters
                 if r"\mathrm{R}" in name]
    values = [f"${name} = {layout.printer.doprint(value)}$"
              for name, _, value in form.parameters if value != 0]
    return {
        "count": len(ident.base.names),
        "regrouped": layout.entry_displays(regrouped) if regrouped else [],
        "value_list": ", ".join(values),
        "left_out": math_list(form.left_out),
        "friction": math_list(form.friction),
        "M": quantity(layout, "M", form.matrices["M"], f"{prefix}M_base", budget=budget,
                      symmetric=True),
        "g": quantity(layout, "g", form.matrices["g"], f"{prefix}g_base", budget=budget),
        "C": quantity(layout, "C", form.matrices["C"], f"{prefix}C_base", budget=budget),
        "max_operations": BASE_MAX_OPERATIONS,
    }
