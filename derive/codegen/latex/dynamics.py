"""The dynamics part of the write-up: M, g and C tidied for print and laid out; bodies, drives."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import sympy as sp
from sympy.simplify.fu import TR10i

from derive.codegen.latex.layout import Layout, OperationBudget, quantity
from derive.codegen.latex.measure import PageWidth
from derive.codegen.latex.notation import dotted
from derive.codegen.latex.printer import LatexKinematicsPrinter
from derive.codegen.latex.tables import body_tables, drive_table, table_value
from derive.model.robot import Robot
from derive.symbolic.dynamics import Dynamics, Quantity
from derive.symbolic.kinematics import (
    EXPAND_MAX_TERMS,
    TIDY_MAX_TERMS,
    expanded_terms_bound,
    operation_count,
)
from derive.symbolic.kinematics import FLOAT_DIGITS as FLOAT_PRECISION

MAX_DYNAMICS_OPERATIONS = 60  # an entry of M, g or C with more is not written out
SIMPLIFY_MAX_OPERATIONS = 4000  # closed-form entries of M and C longer than this stay as they are
GRAVITY_SIMPLIFY_MAX_OPERATIONS = 10000  # for g, whose expansion is cheap (finds a Panda's g_1 = 0)
FOLD_MAX_OPERATIONS = 3 * MAX_DYNAMICS_OPERATIONS  # longer expanded entries are not tidied further
ROUNDING = 1e-10  # relative size of the float terms of an entry that are dropped as rounding


def dynamics_matrices(dyn: Dynamics) -> dict[str, sp.Matrix]:
    """M (DOF×DOF), g (DOF×1) and C (DOF×DOF) of ``dyn`` in closed form, small entries tidied.

    An entry whose closed form has at most ``SIMPLIFY_MAX_OPERATIONS`` operations
    (``GRAVITY_SIMPLIFY_MAX_OPERATIONS`` for g) is rebuilt
    from its definitions with each step expanded into sines and cosines of single angles and
    ``sin^k x`` reduced by ``sin² x = 1 − cos² x``, so that cancellations are exact (a
    vertical first joint's g_1 is 0); then the shortest of a few equivalent forms is kept
    (:func:`_tidy_dynamics_entry`) and its constants become decimals. Longer entries keep
    the closed form, which the write-up does not print.
    """
    masses = mass_symbols(dyn.kin.robot)
    dof = dyn.kin.robot.dof
    expander = _TrigExpander()  # C's definitions include M's: expanded once
    return {
        "M": sp.Matrix(dof, dof, expander.tidy(dyn.mass_matrix, masses)),
        "g": sp.Matrix(dof, 1, expander.tidy(dyn.gravity, masses,
                                             limit=GRAVITY_SIMPLIFY_MAX_OPERATIONS)),
        "C": sp.Matrix(dof, dof, expander.tidy(dyn.coriolis, masses, dyn.qd)),
    }


def recursive_dynamics_matrices(dyn: Dynamics) -> dict[str, sp.Matrix]:
    """M, g and C of ``dyn`` as their entries in the recursion's intermediates, for a chain
    in the kinematics' recursive form: their closed forms are exponentially long (building
    them alone would take minutes), so the write-up states the recursion instead."""
    dof = dyn.kin.robot.dof
    return {"M": sp.Matrix(dof, dof, dyn.mass_matrix.entries),
            "g": sp.Matrix(dof, 1, dyn.gravity.entries),
            "C": sp.Matrix(dof, dof, dyn.coriolis.entries)}


def mass_symbols(robot: Robot) -> list[sp.Symbol]:
    """The parameters the bodies' masses are written in (the planar 2R's m_1, m_2), in the
    order of the bodies (a body's own symbols sorted), the payload's last."""
    bodies = [joint.body for joint in robot.joints if joint.body is not None]
    if robot.payload is not None:
        bodies.append(robot.payload)
    symbols = (symbol for body in bodies
               for symbol in sorted(body.mass.free_symbols, key=sp.default_sort_key))
    return list(dict.fromkeys(symbols))


class _TrigExpander:
    """Expands intermediate symbols' definitions into single-angle trig polynomials, once each."""

    def __init__(self) -> None:
        self.values: dict[sp.Symbol, sp.Expr] = {}
        self.angles: dict[sp.Expr, sp.Expr] = {}

    def tidy(self, quantity: Quantity, masses: Sequence[sp.Symbol],
             rates: Sequence[sp.Symbol] = (),
             limit: int = SIMPLIFY_MAX_OPERATIONS) -> list[sp.Expr]:
        """The closed-form entries of ``quantity``, those within ``limit`` operations
        expanded and tidied (:func:`_tidy_dynamics_entry`)."""
        closed = quantity.closed_form()
        memo: dict[sp.Expr, int] = {}
        small = [operation_count(entry, memo) <= limit for entry in closed]
        definitions = dict(quantity.definitions)
        needed: set[sp.Symbol] = set()
        pending = [symbol for entry, fits in zip(quantity.entries, small, strict=True) if fits
                   for symbol in entry.free_symbols if symbol in definitions]
        while pending:
            symbol = pending.pop()
            if symbol not in needed:
                needed.add(symbol)
                pending.extend(s for s in definitions[symbol].free_symbols if s in definitions)
        for symbol, expression in quantity.definitions:
            if symbol in needed and symbol not in self.values:
                self.values[symbol] = self.expand(expression.xreplace(self.values))
        return [_tidy_dynamics_entry(self.expand(entry.xreplace(self.values)), masses, rates)
                if fits else raw
                for entry, raw, fits in zip(quantity.entries, closed, small, strict=True)]

    def expand(self, expr: sp.Expr) -> sp.Expr:
        """``expr`` expanded into single-angle sines and cosines, ``sin^k`` reduced to
        ``k < 2``; unchanged when the expansion could exceed ``EXPAND_MAX_TERMS`` terms."""
        if expanded_terms_bound(expr, EXPAND_MAX_TERMS) > EXPAND_MAX_TERMS:
            return expr
        for function in expr.atoms(sp.sin, sp.cos):
            if function not in self.angles:
                self.angles[function] = sp.expand_trig(function)
        expr = _expand(expr.xreplace(self.angles))
        while squares := {power: sp.sin(power.base.args[0]) ** (power.exp - 2)
                          * (1 - sp.cos(power.base.args[0]) ** 2)
                          for power in expr.atoms(sp.Pow) if isinstance(power.base, sp.sin)
                          and power.exp.is_Integer and power.exp >= 2}:
            expr = _expand(expr.xreplace(squares))
        return expr


def _expand(expr: sp.Expr) -> sp.Expr:
    return sp.expand(expr, power_base=False, power_exp=False, log=False)


def _tidy_dynamics_entry(expanded: sp.Expr, masses: Sequence[sp.Symbol],
                         rates: Sequence[sp.Symbol], exact: bool = False) -> sp.Expr:
    """The shortest of ``expanded``, its angle-sum fold, their collections by ``masses``
    (the textbook's ``m_2 (a_1² + …)``) and by ``rates`` (C's ``h (\\dot{q}_1 + \\dot{q}_2)``);
    the first of equals. Its rational constants become decimals unless ``exact``."""
    expanded = _drop_rounding(expanded)
    if operation_count(expanded) > FOLD_MAX_OPERATIONS:
        return expanded  # far too long to be written out
    candidates = [expanded]
    if len(sp.Add.make_args(expanded)) <= TIDY_MAX_TERMS:
        candidates.append(TR10i(expanded))
    sums = list(candidates)
    if masses:
        candidates += [_collect(candidate, masses, symbols=False) for candidate in sums]
    if rates:
        candidates += [_collect(candidate, rates, symbols=True) for candidate in sums]
        candidates += [sp.Mul(*_common_factor(candidate, symbols=True)) for candidate in sums]
    shortest = min(candidates, key=operation_count)
    return shortest if exact else _decimal_constants(shortest)


def _drop_rounding(expr: sp.Expr) -> sp.Expr:
    """A sum holding floats without its terms below ``ROUNDING`` of its largest coefficient
    (what floats leave of terms that cancel exactly)."""
    terms = sp.Add.make_args(expr)
    if not expr.has(sp.Float) or len(terms) < 2:
        return expr
    sizes = [abs(term.as_coeff_Mul()[0]) for term in terms]
    largest = max(sizes)
    return sp.Add(*(term for term, size in zip(terms, sizes, strict=True)
                    if size >= ROUNDING * largest))


def _collect(expr: sp.Expr, keys: Sequence[sp.Symbol], symbols: bool) -> sp.Expr:
    """``expr`` collected by ``keys``, each coefficient's common factor taken out."""
    return sp.Add(*(sp.Mul(*_common_factor(coefficient, symbols), key)
                    for key, coefficient in sp.collect(expr, keys, evaluate=False).items()))


def _common_factor(expr: sp.Expr, symbols: bool) -> tuple[sp.Expr, sp.Expr]:
    """(common, rest) with ``expr = common · rest``, ``common`` what all its terms share:
    their coefficient when it is the same up to sign (``9.81 (a_1 c_1 + ℓ_2 c_{12})``), the
    sign when all are negative and, with ``symbols``, each factor's lowest power."""
    terms = sp.Add.make_args(expr)
    if len(terms) < 2:
        return sp.Integer(1), expr
    coefficients, rests = zip(*(term.as_coeff_Mul() for term in terms), strict=True)
    common = abs(coefficients[0]) if len({abs(c) for c in coefficients}) == 1 else sp.Integer(1)
    if all(c < 0 for c in coefficients):
        common = -common
    if symbols:
        powers = [rest.as_powers_dict() for rest in rests]
        for base in powers[0]:
            exponents = [sp.sympify(power.get(base, 0)) for power in powers]
            if all(exponent.is_Integer and exponent > 0 for exponent in exponents):
                common *= base ** min(exponents)
    return common, sp.Add(*(term / common for term in terms))


def _decimal_constants(expr: sp.Expr) -> sp.Expr:
    """Numeric factors (not exponents, not angles) as floats: ``4961/40000`` → ``0.124025``."""
    if expr.is_number and not expr.is_Integer:
        return expr.evalf(FLOAT_PRECISION)
    if not expr.args or isinstance(expr, sp.cos | sp.sin):
        return expr
    if expr.is_Pow:
        return _decimal_constants(expr.base) ** expr.exp
    return expr.func(*(_decimal_constants(arg) for arg in expr.args))


def dynamics_context(dyn: Dynamics, matrices: Mapping[str, sp.Matrix],
                     printer: LatexKinematicsPrinter, budget: OperationBudget,
                     width: PageWidth) -> dict[str, Any]:
    """The equations-of-motion part of the view model that does not depend on the notation."""
    robot = dyn.kin.robot
    drives = [joint.drive for joint in robot.moving_joints]
    scaled = [joint.latex for joint, scale in zip(robot.moving_joints, dyn.si_scale, strict=True)
              if scale != 1]
    return {
        "rates": ", ".join(dotted(joint.latex, r"\dot") for joint in robot.moving_joints),
        "bodies": body_tables(robot, printer, width),
        "drives": drive_table(robot, printer, width),
        "gravity": "(" + ", ".join(printer.doprint(table_value(g)) for g in robot.gravity) + ")",
        "si_scale": ("(" + ", ".join(printer.doprint(s) for s in dyn.si_scale) + ")"
                     if scaled else None),
        "scaled_joints": ", ".join(scaled),
        "armature": any(drive.motor_inertia != 0 for drive in drives),
        "friction": any(value != 0 for drive in drives
                        for value in (drive.viscous_friction, *drive.coulomb_friction)),
        "friction_rate": r"s_{k} \dot{q}_{k}" if scaled else r"\dot{q}_{k}",
        "payload": robot.payload is not None,
        "recursion": not all(budget.fits(matrix) for matrix in matrices.values()),
        "max_operations": budget.limit,
    }


def dynamics_form(matrices: Mapping[str, sp.Matrix], layout: Layout, prefix: str,
                  budget: OperationBudget) -> dict[str, Any]:
    """Displays of M, g and C in one notation, labelled ``<prefix>M``, ``…g``, ``…C``."""
    return {name: {"label": f"{prefix}{name}",
                   **quantity(layout, name, matrix, f"{prefix}{name}", symmetric=name == "M",
                              budget=budget)}
            for name, matrix in matrices.items()}
