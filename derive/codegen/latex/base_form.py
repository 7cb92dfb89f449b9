"""The write-up's M, g and C in the base parameters β (τ = Y_b β): their entries, β's table."""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import sympy as sp

from derive.codegen.latex.dynamics import (
    _drop_rounding,
    _tidy_dynamics_entry,
    _TrigExpander,
    mass_symbols,
)
from derive.codegen.latex.abbreviations import TrigAbbreviations
from derive.codegen.latex.christoffel import christoffel_coriolis, reduced_trig_polynomials
from derive.codegen.latex.layout import Layout, OperationBudget, math_list, quantity
from derive.codegen.latex.measure import PageWidth
from derive.codegen.latex.printer import FractionPrinter, LatexKinematicsPrinter
from derive.symbolic.base_parameters import expressions_in_lengths
from derive.symbolic.dynamics import Dynamics, metres_per_unit
from derive.symbolic.kinematics import FLOAT_DIGITS as FLOAT_PRECISION
from derive.symbolic.kinematics import Kinematics
from derive.symbolic.regressor import Regressor, derive_regressor

if TYPE_CHECKING:
    from derive.codegen.identification_routines import Identification

BASE_MAX_OPERATIONS = 150  # an entry of M or g in β with more is not written out
BASE_WIDTH_FACTOR = 0.9  # of the column, for the displays in β (see base_parameter_context)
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
    """M, g and C written in the base parameters that are not zero for this robot.

    Attributes:
        names: LaTeX of every symbol M and g hold beyond the robot's (β and π's names).
        matrices: ``"M"`` (DOF×DOF), ``"g"`` (DOF×1) and ``"C"`` (DOF×DOF, Christoffel),
            SI coordinates, in the β symbols, each entry tidied (its shortest form).
        expanded: the same matrices, each entry an expanded polynomial (single-angle sines
            and cosines, ``sin²`` reduced; exact numbers).
        parameters: per base parameter (LaTeX name, K π in π's symbols, SI value).
        left_out: LaTeX names of the β whose value is 0 (left out of M and g).
        friction: LaTeX names of the friction β that are not zero (they act through τ_f,
            not M or g); zero ones are among the zero β.
        symbols: the β symbols M, g and C hold, in β's order.
    """

    names: dict[sp.Symbol, str]
    matrices: dict[str, sp.Matrix]
    expanded: dict[str, sp.Matrix]
    parameters: tuple[tuple[str, sp.Expr, sp.Expr], ...]
    left_out: tuple[str, ...]
    friction: tuple[str, ...]
    symbols: tuple[sp.Symbol, ...] = ()


def base_form(ident: Identification, parameter_values: Mapping[sp.Symbol, sp.Expr],
              masses: Sequence[sp.Symbol] = (), reg: Regressor | None = None,
              lengths: Mapping[sp.Symbol, sp.Expr] | None = None) -> BaseForm:
    """M, g and C of ``ident``'s robot in its base parameters: M_jk = Σ_b (∂Y_b,jb/∂q̈_k) β_b / s_k
    and g_j = Σ_b Y_b,jb(q, 0, 0) β_b (``s`` the file-to-SI scale of each joint), each entry
    expanded and collected by β (:func:`~derive.codegen.latex.dynamics._tidy_dynamics_entry`),
    and C from M's Christoffel symbols. ``parameter_values``: the robot's ``[parameters]`` at
    their defaults, to decide which β are zero. ``reg``: the regressor of the same robot
    whose columns ``ident.base.kept`` are read (default ``ident.regressor``); with the
    kinematics' DH lengths as symbols (:func:`~derive.codegen.latex.notation.with_length_symbols`)
    the entries hold a_k, d_k. With ``lengths`` (those symbols → their values; empty when
    the lengths are numbers or ``[parameters]``), the regrouping coefficients of β = K π
    are written in them and the robot's ``[parameters]`` where they are exact polynomials
    (:func:`~derive.symbolic.base_parameters.expressions_in_lengths`; else decimals). Y_b
    is closed at q̇ = 0 before it is expanded (M and g need no more), which keeps even the
    Panda's first rows short enough to expand."""
    base = ident.base
    reg = reg or ident.regressor
    dof, count = len(reg.q), len(base.names)
    values = [sp.sympify(value).xreplace(dict(parameter_values)) for value in base.values]
    friction = [k for k, name in enumerate(base.names)
                if name.rstrip("R0123456789") in FRICTION and values[k] != 0]
    zero = [k for k in range(count) if k not in friction and values[k] == 0]
    used = [k for k in range(count) if k not in friction and k not in zero]
    expander = _TrigExpander()
    closed = _closed_at_rest(reg, [base.kept[k] for k in used])
    rest = {symbol: sp.S.Zero for symbol in reg.qdd}
    mass = sp.zeros(dof, dof)
    gravity = sp.zeros(dof, 1)
    for j in range(dof):
        for position, k in enumerate(used):
            entry = expander.expand(closed[j][position])
            gravity[j] += entry.xreplace(rest) * base.symbols[k]
            for i in range(j, dof):  # M is symmetric: the upper triangle from row j
                mass[j, i] += (sp.expand(entry.diff(reg.qdd[i]))
                               / reg.si_scale[i] * base.symbols[k])
    for j in range(dof):
        for i in range(j):
            mass[j, i] = mass[i, j]
    mass, gravity = (reduced_trig_polynomials(matrix, reg.q).applyfunc(_drop_rounding)
                     for matrix in (mass, gravity))
    coriolis = christoffel_coriolis(mass, reg.q, reg.qd, reg.si_scale).applyfunc(_drop_rounding)
    keys = [*(base.symbols[k] for k in used), *masses]
    expanded = {"M": mass, "g": gravity, "C": coriolis}
    matrices = {name: matrix.applyfunc(lambda entry, name=name: _tidy_dynamics_entry(
                    entry, keys, reg.qd if name == "C" else (), exact=True))
                for name, matrix in expanded.items()}
    names = {symbol: parameter_latex(name) for symbol, name in zip(base.symbols, base.names,
                                                                  strict=True)}
    # π's names, each β's kept parameter first: ZZ1R = ZZ1 − m1 − m2 + Ia1
    standard = [*base.kept, *(k for k in range(len(reg.parameters.names)) if k not in base.kept)]
    names |= {reg.parameters.symbols[k]: parameter_latex(reg.parameters.names[k])
              for k in standard}
    expressions = (expressions_in_lengths(base, reg, lengths) if lengths is not None else None
                   ) or base.expressions
    geometry = [*(p.symbol for p in reg.kin.robot.parameters), *(lengths or {})]
    parameters = tuple((names[base.symbols[k]], _by_lengths(_rounded(expressions[k]), geometry),
                        _rounded(values[k]))
                       for k in range(count) if k not in friction)
    return BaseForm(names=names, matrices=matrices, expanded=expanded, parameters=parameters,
                    left_out=tuple(names[base.symbols[k]] for k in zero),
                    friction=tuple(names[base.symbols[k]] for k in friction),
                    symbols=tuple(base.symbols[k] for k in used))


def _closed_at_rest(reg: Regressor, columns: Sequence[int]) -> list[list[sp.Expr]]:
    """Per row of Y, the closed form of its ``columns`` at q̇ = 0 (linear in q̈)."""
    values: dict[sp.Symbol, sp.Expr] = {symbol: sp.S.Zero for symbol in reg.qd}
    for symbol, expression in reg.matrix.definitions:
        values[symbol] = expression.xreplace(values)
    size = reg.matrix.shape[1]
    return [[sp.sympify(reg.matrix.entries[j * size + k]).xreplace(values) for k in columns]
            for j in range(len(reg.q))]


def _by_lengths(expr: sp.Expr, lengths: Sequence[sp.Symbol]) -> sp.Expr:
    """``expr`` (linear in π) collected by the monomials of the DH ``lengths`` it holds:
    ``ZZ2 + Ia2 + a_2² (m_2 + m_3)``."""
    symbols = [symbol for symbol in lengths if expr.has(symbol)]
    if not symbols:
        return expr
    return sp.Add(*(monomial * coefficient for monomial, coefficient in
                    sp.collect(expr, symbols, evaluate=False).items()))


def _rounded(expr: sp.Expr) -> sp.Expr:
    """Coefficients as ``FLOAT_PRECISION``-digit floats, integers kept (``ZZ1 + 0.186451 m2``)."""
    return expr.xreplace({number: number.evalf(FLOAT_PRECISION)
                          for number in expr.atoms(sp.Rational) if not number.is_Integer})


def base_parameter_context(ident: Identification, dyn: Dynamics, printer: LatexKinematicsPrinter,
                           width: PageWidth, prefix: str,
                           length_kin: Kinematics | None = None,
                           lengths: Mapping[sp.Symbol, sp.Expr] | None = None) -> dict[str, Any]:
    """The write-up's base-parameter part: the regrouped β as equations in the standard
    parameters, every β's value, and M, g and C in β, laid out for ``width`` (labels
    ``<prefix>M_base``, ``<prefix>g_base``, ``<prefix>C_base``). ``length_kin``: the
    kinematics with the DH lengths as symbols (``lengths``: symbol → value), whose regressor
    the entries are read from (a_k, d_k in M, g, C and the regrouping) when the file's
    lengths are in metres; else the numbers stay.
    An entry longer than ``BASE_MAX_OPERATIONS`` is written as Σ β_b · (coefficient) with
    its trig sums named (:class:`~derive.codegen.latex.abbreviations.TrigAbbreviations`),
    listed after C."""
    robot = dyn.kin.robot
    reg = None
    metres = metres_per_unit(robot) == 1
    if length_kin is not None and metres:
        reg = derive_regressor(length_kin)
    form = base_form(ident, {p.symbol: p.value for p in robot.parameters}, mass_symbols(robot),
                     reg, (lengths or {}) if reg is not None else {} if metres else None)
    budget = OperationBudget(BASE_MAX_OPERATIONS)
    abbreviations = TrigAbbreviations()
    rates = reg.qd if reg is not None else ident.regressor.qd
    matrices = {name: sp.Matrix(*matrix.shape, [
        entry if budget.entry_fits(entry) else abbreviations.abbreviated(
            expanded, form.symbols, rates if name == "C" else ())
        for entry, expanded in zip(matrix, form.expanded[name], strict=True)])
        for name, matrix in form.matrices.items()}
    # The estimate (calibrated on the kinematics) takes m as 0.55 em; cmmi10's is 0.88 and
    # these sums are full of masses and roman capitals: laid out 10 % narrower.
    narrower = PageWidth(BASE_WIDTH_FACTOR * width.points, width.name)
    named = printer.with_parameters(form.names)  # κ before the rates: a_{2} κ_{19} q̇_{2}
    named = FractionPrinter({**named._settings["symbol_names"], **abbreviations.names},
                            list(named.joint_order), named.shorthand, list(named.leading),
                            [*abbreviations.names, *named.trailing])
    layout = Layout(named, budget, narrower)
    everything = OperationBudget(10**9)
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
        "M": quantity(layout, "M", matrices["M"], f"{prefix}M_base", budget=everything,
                      symmetric=True),
        "g": quantity(layout, "g", matrices["g"], f"{prefix}g_base", budget=everything),
        "C": quantity(layout, "C", matrices["C"], f"{prefix}C_base", budget=everything),
        "abbreviations": layout.entry_displays(
            [(abbreviations.names[symbol], definition)
             for symbol, definition in abbreviations.definitions]
            ) if abbreviations.definitions else [],
        "symbolic_lengths": reg is not None,
        "max_operations": BASE_MAX_OPERATIONS,
    }
