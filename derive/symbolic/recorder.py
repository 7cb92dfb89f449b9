"""Recording a recursion: every non-trivial intermediate named by a fresh symbol.

The Newton–Euler recursions (:mod:`derive.symbolic.dynamics`, :mod:`derive.symbolic.regressor`)
build their results through a :class:`Recorder`, so each shared term is written once and the
generated code evaluates it once; ``definitions`` are (symbol, expression) in evaluation order.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from derive.symbolic.vectors import Vector

Definition = tuple[sp.Symbol, sp.Expr]


def is_trivial(expression: sp.Expr) -> bool:
    """A number, a symbol, or a number times one of them: not worth an intermediate."""
    if expression.is_Atom:
        return True
    if expression.is_Mul and len(expression.args) == 2:
        number, other = expression.args
        return number.is_Number and other.is_Atom
    return False


class Recorder:
    """Names every non-trivial expression it is given: ``_<prefix>_<k>`` = expression."""

    def __init__(self, prefix: str) -> None:
        self.prefix = prefix
        self.definitions: list[Definition] = []

    def record(self, expression: sp.Expr) -> sp.Expr:
        """``expression`` itself if it is a number, a symbol or ± one; else a new symbol."""
        expression = sp.sympify(expression)
        if is_trivial(expression):
            return expression
        symbol = sp.Symbol(f"_{self.prefix}_{len(self.definitions)}", real=True)
        self.definitions.append((symbol, expression))
        return symbol

    def vector(self, values: Sequence[sp.Expr]) -> Vector:
        """A 3-vector of recorded entries."""
        x, y, z = (self.record(value) for value in values)
        return (x, y, z)
