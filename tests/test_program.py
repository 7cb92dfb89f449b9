"""The light program of recorded routines (derive.codegen.program): printed code against SymPy.

Every check evaluates the printed statements as Python (the ``math`` printer of the NumPy
target) and compares them with SymPy's own evaluation of the closed form, or counts what
interning must share.
"""

from __future__ import annotations

import math
import random

import pytest
import sympy as sp

from derive.codegen.numpy_target import MathKinematicsPrinter, NumpyKinematicsPrinter
from derive.codegen.program import MAX_INLINE_DEPTH, DivisionByZero, program_of

X = sp.symbols("x0:4", real=True)
P = sp.Symbol("p", real=True)


def run(definitions, entries, values=None, printer=None):
    """The printed program's entries evaluated at X = (0.3, -1.2, 0.7, 2.1)."""
    program = program_of(definitions, [entries], values or {}, "a test")
    printed = program.printed(printer or MathKinematicsPrinter())
    scope = {"math": math, **{symbol.name: value for symbol, value in zip(X, POINT)}}
    for name, text in printed.statements:
        scope[name] = eval(text, scope)  # noqa: S307 - text printed by the code under test
    return [eval(entry.text, scope) for entry in printed.entries[0]], printed  # noqa: S307


POINT = (0.3, -1.2, 0.7, 2.1)


def closed(definitions, entries, values=None):
    """SymPy's value of each entry with every definition substituted, at POINT."""
    substitution = dict(values or {})
    for symbol, expression in definitions:
        substitution[symbol] = expression.xreplace(substitution)
    point = dict(zip(X, POINT))
    return [float(sp.sympify(entry).xreplace(substitution).xreplace(point).evalf(30))
            for entry in entries]


def random_definitions(count: int, seed: int) -> list[tuple[sp.Symbol, sp.Expr]]:
    """Random small definitions over X and earlier ones: sums, products with negative and
    fractional coefficients, powers −1, 2, 3, ½, sin, cos, sign, tanh."""
    rng = random.Random(seed)
    pool: list[sp.Expr] = list(X)
    definitions = []
    for k in range(count):
        a, b, c = (rng.choice(pool) for _ in range(3))
        shape = rng.randrange(8)
        expression = [
            a * b - sp.Rational(3, 7) * c,
            -a + 2 * b * c,
            sp.sin(a) * sp.cos(b) - c,
            (a * a + 1) ** -1 * b,
            sp.sqrt(a * a + b * b + 1),
            sp.sign(a) * sp.Rational(1, 2) + sp.tanh(b / 3),
            (a - b) ** 3 - c**2,
            -sp.Float(0.25) * a * b * c + sp.pi,
        ][shape]
        symbol = sp.Symbol(f"_r_{k}", real=True)
        definitions.append((symbol, expression))
        pool.append(symbol)
    return definitions


@pytest.mark.parametrize("seed", range(5))
def test_printed_program_evaluates_to_the_closed_form(seed):
    definitions = random_definitions(40, seed)
    entries = [symbol for symbol, _ in definitions[-6:]] + [definitions[3][0] - definitions[7][0]]
    values, _ = run(definitions, entries)
    expected = closed(definitions, entries)
    for value, want in zip(values, expected, strict=True):
        assert value == pytest.approx(want, rel=1e-12, abs=1e-12)


def test_parameters_are_substituted_and_constants_fold():
    definitions = [(sp.Symbol("_a", real=True), P * X[0] + sp.sin(P) * sp.Integer(0)),
                   (sp.Symbol("_b", real=True), (P - 2) * X[1])]
    entries = [definitions[0][0], definitions[1][0], P**2 + 1]
    values, printed = run(definitions, entries, {P: sp.Rational(5, 2)})
    assert values == pytest.approx(closed(definitions, entries, {P: sp.Rational(5, 2)}), rel=1e-15)
    assert printed.entries[0][2].constant == 7.25  # (5/2)² + 1 folded to one number
    assert "p" not in " ".join(text for _, text in printed.statements)
    assert printed.inputs == {X[0], X[1]}


def test_repeated_subtrees_are_computed_once():
    shared = sp.sin(X[0]) * X[1] + X[2]
    definitions = [(sp.Symbol(f"_d_{k}", real=True), shared * (k + 2)) for k in range(5)]
    _, printed = run(definitions, [symbol for symbol, _ in definitions])
    # sin(x0)*x1 + x2 is one statement that the five entries use
    assert sum("math.sin" in text for _, text in printed.statements) == 1
    assert all("math.sin" not in entry.text for entry in printed.entries[0])


def test_a_long_chain_of_single_uses_is_cut_into_statements():
    definitions, previous = [], X[0]
    for k in range(5 * MAX_INLINE_DEPTH):
        symbol = sp.Symbol(f"_c_{k}", real=True)
        definitions.append((symbol, previous * X[1] + X[2]))
        previous = symbol
    values, printed = run(definitions, [previous])
    assert values == pytest.approx(closed(definitions, [previous]), rel=1e-12)
    deepest = max(text.count("(") for _, text in printed.statements)
    assert deepest <= MAX_INLINE_DEPTH
    assert len(printed.statements) >= 4


def test_a_constant_zero_divisor_is_reported():
    definitions = [(sp.Symbol("_z", real=True), 1 / (P - 1) * X[0])]
    with pytest.raises(DivisionByZero):
        program_of(definitions, [[definitions[0][0]]], {P: sp.Integer(1)}, "a test")


def test_numpy_and_math_texts_agree_but_for_the_module():
    definitions = random_definitions(30, 11)
    program = program_of(definitions, [[definitions[-1][0]]], {}, "a test")
    scalar = program.printed(MathKinematicsPrinter())
    block = program.printed(NumpyKinematicsPrinter())
    assert len(scalar.statements) == len(block.statements)
    for (name, text), (other_name, other_text) in zip(scalar.statements, block.statements,
                                                      strict=True):
        assert name == other_name
        if "sign" not in text:  # math has no sign: the printer writes copysign
            assert text.replace("math.", "numpy.") == other_text
