"""Whitelisted grammar for the constant expressions of robot files: text → exact SymPy value.

Robot files are untrusted input, so their expressions are never passed to ``eval`` or
``sympify``. This module tokenizes and parses them with a small recursive-descent parser
that knows exactly: numbers, named parameters, ``pi`` (where allowed), the operators
``+ - * / **``, parentheses and the functions ``sqrt``, ``sin`` and ``cos``::

    expression := term (("+" | "-") term)*
    term       := unary (("*" | "/") unary)*
    unary      := ("+" | "-") unary | power
    power      := atom ("**" unary)?
    atom       := NUMBER | NAME | FUNCTION "(" expression ")" | "(" expression ")"

Numbers become exact rationals (``0.4318`` is 2159/5000), so angles such as ``90`` degrees
give exact trigonometric values. Bounds keep hostile input cheap: at most
``MAX_EXPRESSION_LENGTH`` characters, ``MAX_NESTING`` levels, exponents of magnitude at most
``MAX_EXPONENT`` — for the effective power, so nested powers multiply (``(x**64)**64`` is
x**4096 and is refused) —, exact numbers of at most ``MAX_DIGITS`` digits (numerator or
denominator; estimated before a power is computed, so ``(1.000000000001**64)**64`` costs
nothing), and every result finite and real. :func:`expression_cost` measures the same
quantities for an expression whose symbols stand for other values (a parameter's default),
without substituting them.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass

import sympy as sp

MAX_EXPRESSION_LENGTH = 256
MAX_NESTING = 32
MAX_EXPONENT = 64
MAX_DIGITS = 400  # of an exact number's numerator or denominator (every e±300 literal fits)
# A parameter's default stays exact while written out it has at most this many operations;
# beyond (nested radicals double per parameter) it is a float of EXACT_FALLBACK_DIGITS.
MAX_EXACT_OPERATIONS = 100
EXACT_FALLBACK_DIGITS = 30
FUNCTIONS = {"sqrt": sp.sqrt, "sin": sp.sin, "cos": sp.cos}
RESERVED_NAMES = frozenset({"pi", *FUNCTIONS})

_TOKEN = re.compile(
    r"\s*(?:(?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<op>\*\*|[-+*/()]))"
)


class ExpressionError(ValueError):
    """An expression is outside the grammar or its value is not a finite real number."""


@dataclass(frozen=True)
class Cost:
    """What an expression costs once its symbols are replaced by the values they stand for.

    Attributes:
        digits: upper bound on the digits of the numerators and denominators of the exact
            numbers it holds or computes (sums and products add, an integer power multiplies
            by its magnitude).
        operations: arithmetic operations and function calls written out as a tree.
        power: its effective exponent: the largest product of exponent magnitudes along a
            path from the root to a leaf (``(x**64)**64`` has 4096).
    """

    digits: float
    operations: int
    power: float


def expression_cost(expression: sp.Expr, symbols: Mapping[sp.Symbol, Cost] | None = None) -> Cost:
    """The :class:`Cost` of ``expression`` with each symbol in ``symbols`` standing for a value
    of the given cost (a symbol not listed costs nothing), computed without substituting.

    Each distinct subexpression is measured once, so this is cheap also where the tree is
    exponentially larger than its graph (nested radicals).

    Example:
        >>> x = sp.Symbol("x")
        >>> expression_cost((x + 1) ** 64, {x: Cost(13, 0, 1)}).digits
        896.0
    """
    symbols = symbols or {}
    memo: dict[sp.Expr, Cost] = {}

    def cost(node: sp.Expr) -> Cost:
        if node in memo:
            return memo[node]
        if node.is_Symbol:
            result = symbols.get(node, _FREE)
        elif node.is_Rational:
            result = Cost(max(_digits(node.p), _digits(node.q)), 0, 1)
        elif not node.args:
            result = _FREE  # floats, pi, I: no exact digits to grow
        elif node.is_Pow and node.exp.is_Rational:
            base = cost(node.base)
            magnitude = abs(node.exp.p)  # b**(p/q): p products of q-th roots
            result = Cost(base.digits * magnitude, base.operations + 1,
                          base.power * abs(float(node.exp)))
        else:
            parts = [cost(arg) for arg in node.args]
            own = len(node.args) - 1 if node.is_Add or node.is_Mul else 1
            result = Cost(sum(part.digits for part in parts),
                          own + sum(part.operations for part in parts),
                          max(part.power for part in parts))
        memo[node] = result
        return result

    return cost(expression)


_FREE = Cost(0, 0, 1)


def _digits(integer: int) -> float:
    """log10 of ``integer``'s magnitude, 0 for 0 and ±1 (no conversion to text)."""
    return math.log10(abs(integer)) if integer else 0.0


def number_from_toml(value: int | float) -> sp.Rational:
    """Exact rational for a TOML number (floats by their shortest decimal form)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ExpressionError(f"expected a number, got {type(value).__name__}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ExpressionError(f"expected a finite number, got {value}")
    return sp.Integer(value) if isinstance(value, int) else sp.Rational(repr(value))


def parse_expression(
    text: str, names: Mapping[str, sp.Expr], *, allow_pi: bool
) -> sp.Expr:
    """Parse one constant expression.

    Args:
        text: the expression as written in the robot file, e.g. ``"a1 + 10"`` or ``"pi/2"``.
        names: parameter names usable in the expression, mapped to their SymPy symbols.
        allow_pi: whether ``pi`` may appear (only in files whose angles are in radians).

    Returns:
        An exact SymPy expression in the parameter symbols.

    Raises:
        ExpressionError: with a message saying what was expected where.

    Example:
        >>> parse_expression("2*(a1 + 10)", {"a1": sp.Symbol("a1")}, allow_pi=False)
        2*a1 + 20
    """
    if len(text) > MAX_EXPRESSION_LENGTH:
        raise ExpressionError(
            f"expected an expression of at most {MAX_EXPRESSION_LENGTH} characters, "
            f"got {len(text)}"
        )
    return _Parser(text, names, allow_pi).parse()


class _Parser:
    def __init__(self, text: str, names: Mapping[str, sp.Expr], allow_pi: bool) -> None:
        self.text = text
        self.names = names
        self.allow_pi = allow_pi
        self.tokens = _tokenize(text)
        self.position = 0
        self.depth = 0

    def parse(self) -> sp.Expr:
        if not self.tokens:
            raise ExpressionError("expected an expression, got an empty string")
        value = self.expression()
        if self.position != len(self.tokens):
            raise ExpressionError(f"unexpected {self._describe()} in {self.text!r}")
        digits = expression_cost(value).digits
        if digits > MAX_DIGITS:
            raise ExpressionError(
                f"expected exact numbers of at most {MAX_DIGITS} digits, {self.text!r} needs "
                f"about {digits:.0f}"
            )
        return value

    def _peek(self) -> tuple[str, str] | None:
        return self.tokens[self.position] if self.position < len(self.tokens) else None

    def _describe(self) -> str:
        token = self._peek()
        return "end of expression" if token is None else repr(token[1])

    def _take(self, text: str) -> bool:
        token = self._peek()
        if token is not None and token[0] == "op" and token[1] == text:
            self.position += 1
            return True
        return False

    def _enter(self) -> None:
        self.depth += 1
        if self.depth > MAX_NESTING:
            raise ExpressionError(f"expected at most {MAX_NESTING} levels of nesting")

    def expression(self) -> sp.Expr:
        self._enter()
        value = self.term()
        while True:
            if self._take("+"):
                value = value + self.term()
            elif self._take("-"):
                value = value - self.term()
            else:
                break
        self.depth -= 1
        return value

    def term(self) -> sp.Expr:
        value = self.unary()
        while True:
            if self._take("*"):
                value = value * self.unary()
            elif self._take("/"):
                divisor = self.unary()
                if divisor.is_zero:
                    raise ExpressionError(f"division by zero in {self.text!r}")
                value = value / divisor
            else:
                return value

    def unary(self) -> sp.Expr:
        self._enter()
        if self._take("-"):
            value = -self.unary()
        elif self._take("+"):
            value = self.unary()
        else:
            value = self.power()
        self.depth -= 1
        return value

    def power(self) -> sp.Expr:
        base = self.atom()
        if not self._take("**"):
            return base
        exponent = self.unary()
        value = _real_value(exponent) if exponent.is_number else None
        if value is None:
            raise ExpressionError(
                f"expected a real numeric exponent of magnitude at most {MAX_EXPONENT} "
                f"in {self.text!r}"
            )
        if abs(value) > MAX_EXPONENT:
            raise ExpressionError(
                f"expected a numeric exponent of magnitude at most {MAX_EXPONENT} "
                f"in {self.text!r}"
            )
        if base.is_number:
            magnitude = _magnitude(base)
            if magnitude is None:
                raise ExpressionError(f"expected a finite real value in {self.text!r}")
            if magnitude == 0 and value < 0:
                raise ExpressionError(f"division by zero in {self.text!r}")
            if magnitude > 0 and abs(value * math.log10(magnitude)) > 300:
                raise ExpressionError(f"expected a finite value, {self.text!r} overflows")
        # Before computing the power: its digits and its effective exponent.
        base_cost = expression_cost(base)
        magnitude = abs(exponent.p) if exponent.is_Rational else math.ceil(abs(value))
        if not base.is_number and base_cost.power * abs(value) > MAX_EXPONENT:
            raise ExpressionError(
                f"expected a numeric exponent of magnitude at most {MAX_EXPONENT} in "
                f"{self.text!r}: nested powers multiply, giving "
                f"{base_cost.power * abs(value):g}"
            )
        if base_cost.digits * magnitude > MAX_DIGITS:
            raise ExpressionError(
                f"expected exact numbers of at most {MAX_DIGITS} digits, {self.text!r} needs "
                f"about {base_cost.digits * magnitude:.0f}"
            )
        return base**exponent

    def atom(self) -> sp.Expr:
        token = self._peek()
        if token is None:
            raise ExpressionError(f"expected a number, name or '(' at the end of {self.text!r}")
        kind, text = token
        self.position += 1
        if kind == "number":
            return _exact_number(text)
        if kind == "name":
            return self._name(text)
        if text == "(":
            value = self.expression()
            if not self._take(")"):
                raise ExpressionError(f"expected ')' in {self.text!r}, got {self._describe()}")
            return value
        raise ExpressionError(f"unexpected {text!r} in {self.text!r}")

    def _name(self, name: str) -> sp.Expr:
        if name in FUNCTIONS:
            if not self._take("("):
                raise ExpressionError(f"expected '(' after {name} in {self.text!r}")
            argument = self.expression()
            if not self._take(")"):
                raise ExpressionError(f"expected ')' in {self.text!r}, got {self._describe()}")
            return FUNCTIONS[name](argument)
        if name == "pi":
            if not self.allow_pi:
                raise ExpressionError(
                    "'pi' is only allowed when angle_unit = \"rad\"; write degrees (e.g. 90)"
                )
            return sp.pi
        if name in self.names:
            return self.names[name]
        known = ", ".join(sorted(self.names)) or "none defined"
        raise ExpressionError(f"unknown name {name!r}; expected a parameter ({known})")


def _real_value(number: sp.Expr) -> float | None:
    """``number`` as a float when it is a finite real number, else None (e.g. ``sqrt(0-1)``)."""
    try:
        value = complex(sp.N(number, 20))
    except (TypeError, ValueError, OverflowError, ArithmeticError):
        return None
    if value.imag != 0 or not math.isfinite(value.real):
        return None
    return value.real


def _magnitude(number: sp.Expr) -> float | None:
    """``abs(number)`` (also of a complex one) when it is finite, else None."""
    try:
        value = abs(complex(sp.N(number, 20)))
    except (TypeError, ValueError, OverflowError, ArithmeticError):
        return None
    return value if math.isfinite(value) else None


def _tokenize(text: str) -> list[tuple[str, str]]:
    tokens: list[tuple[str, str]] = []
    position = 0
    stripped_end = len(text.rstrip())
    while position < stripped_end:
        match = _TOKEN.match(text, position)
        if match is None or match.end() == position:
            raise ExpressionError(
                f"unexpected character {text[position:].lstrip()[:1]!r} in {text!r}; "
                "expected numbers, names, + - * / ** and parentheses"
            )
        kind = match.lastgroup
        assert kind is not None
        tokens.append((kind, match.group(kind)))
        position = match.end()
    return tokens


def _exact_number(text: str) -> sp.Rational:
    mantissa, _, exponent = text.lower().partition("e")
    if exponent and abs(int(exponent)) > 300:
        raise ExpressionError(f"expected a finite number, got {text}")
    return sp.Rational(text if exponent else mantissa)
