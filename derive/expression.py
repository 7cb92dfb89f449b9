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
``MAX_EXPONENT``, and every result finite and real.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping

import sympy as sp

MAX_EXPRESSION_LENGTH = 256
MAX_NESTING = 32
MAX_EXPONENT = 64
FUNCTIONS = {"sqrt": sp.sqrt, "sin": sp.sin, "cos": sp.cos}
RESERVED_NAMES = frozenset({"pi", *FUNCTIONS})

_TOKEN = re.compile(
    r"\s*(?:(?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<op>\*\*|[-+*/()]))"
)


class ExpressionError(ValueError):
    """An expression is outside the grammar or its value is not a finite real number."""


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
        if not exponent.is_number or abs(float(exponent)) > MAX_EXPONENT:
            raise ExpressionError(
                f"expected a numeric exponent of magnitude at most {MAX_EXPONENT} "
                f"in {self.text!r}"
            )
        if base.is_number:
            magnitude = abs(complex(base))
            if magnitude == 0 and float(exponent) < 0:
                raise ExpressionError(f"division by zero in {self.text!r}")
            if magnitude > 0 and abs(float(exponent) * math.log10(magnitude)) > 300:
                raise ExpressionError(f"expected a finite value, {self.text!r} overflows")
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
