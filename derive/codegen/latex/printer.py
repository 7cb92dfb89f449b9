"""How the write-up prints: SymPy expressions as LaTeX math (numbers, signs, trig), text escaped."""

from __future__ import annotations

import unicodedata
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import sympy as sp
from sympy.printing.latex import LatexPrinter
from sympy.printing.precedence import PRECEDENCE

FLOAT_DIGITS = 6  # significant digits of a printed float
FRACTION_MAX_DENOMINATOR = 12  # FractionPrinter: larger denominators print as decimals

_TEXT_ESCAPES = {
    "\\": r"\textbackslash{}",
    "{": r"\{",
    "}": r"\}",
    "$": r"\$",
    "&": r"\&",
    "#": r"\#",
    "^": r"\textasciicircum{}",
    "_": r"\_",
    "%": r"\%",
    "~": r"\textasciitilde{}",
    "<": r"\textless{}",
    ">": r"\textgreater{}",
    "|": r"\textbar{}",
    '"': "''",  # OT1, the default encoding, has no straight double quote
}
_ACCENTS = {"\u0300": "`", "\u0301": "'", "\u0302": "^", "\u0303": "~", "\u0308": '"',
            "\u030a": "r", "\u0327": "c", "\u030c": "v"}
_PUNCTUATION = {"\u2013": "--", "\u2014": "---", "\u00b0": r"\ensuremath{^\circ}",
                "\u00d7": r"\ensuremath{\times}", "\u2018": "`", "\u2019": "'",
                "\u201c": "``", "\u201d": "''", "\u00a0": "~"}


def latex_text(text: str) -> str:
    """Text safe in a LaTeX document: specials escaped, accents as commands, others as ``?``.

    The result contains no control sequence other than the fixed escapes above, so no
    input can reach ``\\input``, ``\\write18``, ``\\def`` or a catcode change.

    Example:
        >>> latex_text(r"50% \\input{x} a_b")
        '50\\\\% \\\\textbackslash{}input\\\\{x\\\\} a\\\\_b'
    """
    pieces = []
    for char in text:
        if char in _TEXT_ESCAPES:
            pieces.append(_TEXT_ESCAPES[char])
        elif " " <= char <= "~":
            pieces.append(char)
        elif char in _PUNCTUATION:
            pieces.append(_PUNCTUATION[char])
        else:
            base, *marks = unicodedata.normalize("NFD", char)
            if "A" <= base <= "z" and base.isalpha() and len(marks) == 1 and marks[0] in _ACCENTS:
                pieces.append("\\" + _ACCENTS[marks[0]] + "{" + base + "}")
            else:
                pieces.append("?")
    return "".join(pieces)


class LatexKinematicsPrinter(LatexPrinter):
    """SymPy's LaTeX printer with the robot's symbols, readable numbers and trig notation.

    Numbers: a rational with a terminating decimal expansion (a length written as 0.4318 is
    the exact 2159/5000) prints as that exact decimal; constants with roots or π keep
    SymPy's fractions (``\\frac{\\sqrt{3}}{2}``); floats print with ``FLOAT_DIGITS``
    significant digits. Signs are pulled out of products (:meth:`sign_normalised`), sums
    come after the sines and cosines they multiply (``c_{1} (a_{2} c_{2} + a_{3} c_{23})``).

    Args:
        symbol_names: LaTeX of each symbol (joint variables and parameters).
        joint_order: the joint symbols in table order; sums of them print in that order.
        shorthand: subscript of each trig argument printed as ``c_{…}``/``s_{…}``; empty
            for the plain ``\\cos``/``\\sin`` form.
        leading: symbols written first in a product (the masses: ``m_{2} a_{1}``), in body
            order; sums start with the terms that hold one, by the earliest body they hold
            (Spong's ``m_{1} lc_{1}^{2} + m_{2} (…) + I_{1}``), then the others, a term with a
            factored sum before one without (Craig's ``c_{1} (a_{2} c_{2} + …) - d_{3} s_{1}``).
        trailing: symbols written last in a product, after its sines and cosines (the joint
            rates: ``a_{1} s_{2} \\dot{\\theta}_{1}``); sums take their terms in this order.
    """

    def __init__(
        self,
        symbol_names: Mapping[sp.Symbol, str],
        joint_order: Sequence[sp.Symbol],
        shorthand: Mapping[sp.Expr, str] | None = None,
        leading: Iterable[sp.Symbol] = (),
        trailing: Iterable[sp.Symbol] = (),
    ) -> None:
        super().__init__({"symbol_names": dict(symbol_names)})
        self.joint_order = {symbol: position for position, symbol in enumerate(joint_order)}
        self.shorthand = dict(shorthand or {})
        self.leading = {symbol: position for position, symbol in enumerate(leading)}
        self.trailing = {symbol: position for position, symbol in enumerate(trailing)}

    def with_symbols(self, names: Mapping[sp.Symbol, str]) -> LatexKinematicsPrinter:
        """This printer also naming ``names`` (vectors such as ``x_{6}``), which are written
        last in products and order the terms of sums as they are listed."""
        return LatexKinematicsPrinter({**self._settings["symbol_names"], **names},
                                      list(self.joint_order), self.shorthand, self.leading,
                                      [*self.trailing, *names])

    def with_parameters(self, names: Mapping[sp.Symbol, str]) -> LatexKinematicsPrinter:
        r"""This printer also naming ``names`` (the base parameters), which are written first
        in products and lead sums in the order listed (``\mathrm{ZZ}_{1\mathrm{R}} + …``)."""
        return LatexKinematicsPrinter({**self._settings["symbol_names"], **names},
                                      list(self.joint_order), self.shorthand,
                                      [*names, *self.leading], list(self.trailing))

    def _as_ordered_terms(self, expr: sp.Expr, order: str | None = None) -> list[sp.Expr]:
        def key(term: sp.Expr) -> tuple[bool, int, int, bool]:
            rates = [self.trailing[s] for s in term.free_symbols if s in self.trailing]
            bodies = [self.leading[s] for s in term.free_symbols if s in self.leading]
            factored = any(factor.is_Add for factor in sp.Mul.make_args(term))
            return (not bodies, min(rates, default=-1), min(bodies, default=-1), not factored)

        return sorted(super()._as_ordered_terms(expr, order=order), key=key)

    def ordered_terms(self, expr: sp.Expr) -> list[sp.Expr]:
        """The terms of ``expr`` in the order this printer writes them."""
        return self._as_ordered_terms(expr)

    # numbers

    def _print_Float(self, expr: sp.Float) -> str:
        text = f"{float(expr):.{FLOAT_DIGITS}g}"
        if "e" in text:
            mantissa, exponent = text.split("e")
            return rf"{mantissa} \cdot 10^{{{int(exponent)}}}"
        return "0" if text == "-0" else text

    def _print_Rational(self, expr: sp.Rational) -> str:
        decimal = exact_decimal(expr)
        return decimal if decimal is not None else super()._print_Rational(expr)

    def _print_Mul(self, expr: sp.Mul) -> str:
        """Products as ``constant factor factor``: the constant first (``0.4318``,
        ``\\frac{\\sqrt{2}}{2}``), then symbols, then sines and cosines in joint order;
        SymPy's form for constants alone (``\\frac{3 \\pi}{2}``) and for quotients."""
        constant, variable = expr.as_independent(*expr.free_symbols, as_Add=False)
        factors = sp.Mul.make_args(variable)
        if not expr.free_symbols or any(
            factor.is_Pow and factor.exp.is_negative for factor in factors
        ):
            return super()._print_Mul(expr)
        signed = self.sign_normalised(expr)
        if signed != expr:
            return self._print(signed)
        if self.negative(expr):  # as _print_Add decides, so signs never double
            return "- " + self.parenthesize(-expr, PRECEDENCE["Mul"], strict=True)
        text = "" if constant == 1 else self.parenthesize(constant, PRECEDENCE["Mul"], strict=True)
        for factor in sorted(factors, key=self._factor_key):
            factor_text = self.parenthesize(factor, PRECEDENCE["Mul"], strict=True)
            separator = r" \cdot " if text and factor_text[:1].isdigit() else " "
            text += (separator if text else "") + factor_text
        return text

    def _print_Add(self, expr: sp.Add, order: str | None = None) -> str:
        """Sums with a term's minus sign decided by :meth:`negative`."""
        text = ""
        for position, term in enumerate(self._as_ordered_terms(expr, order=order)):
            if position:
                text += " + "
                if self.negative(term):
                    text, term = text[:-3] + " - ", -term
            term_text = self._print(term)
            if self._needs_add_brackets(term):
                term_text = rf"\left({term_text}\right)"
            text += term_text
        return text

    def sign_normalised(self, expr: sp.Expr) -> sp.Expr:
        """A product with the minus signs of its sums pulled out, the textbook's
        ``(s_{1} s_{4} - c_{1} c_{23} c_{4}) s_{5}`` for
        ``-(-s_{1} s_{4} + c_{1} c_{23} c_{4}) s_{5}``:
        a sum whose first printed term is negative (and whose negation's is not) is negated,
        and the product's sign with it; other expressions unchanged."""
        if not expr.is_Mul:
            return expr
        factors = sp.Mul.make_args(expr)
        flipped = [factor.is_Add and self._leads_with_minus(factor)
                   and not self._leads_with_minus(-factor) for factor in factors]
        if not any(flipped):
            return expr
        sign = -1 if sum(flipped) % 2 else 1
        return sp.Mul(sign, *(-f if flip else f for f, flip in zip(factors, flipped, strict=True)))

    def _leads_with_minus(self, expr: sp.Add) -> bool:
        return self.negative(self.ordered_terms(expr)[0])

    def negative(self, term: sp.Expr) -> bool:
        """Whether ``term`` (not a sum) prints with a leading minus (after
        :meth:`sign_normalised`)."""
        normalised = self.sign_normalised(term)
        if normalised.is_Mul or normalised.is_Number:
            coefficient = normalised.as_coeff_Mul()[0]
            return bool(coefficient.is_extended_negative)
        return normalised.could_extract_minus_sign()

    def _factor_key(self, factor: sp.Expr) -> tuple[int, int, int, Any]:
        """Constants and symbols first, then sines and cosines in joint order, then sums
        (Craig's ``c_{1} (a_{2} c_{2} + …)``), then the trailing rates."""
        base = factor.base if factor.is_Pow else factor
        if factor.free_symbols and factor.free_symbols <= self.trailing.keys():
            return (3, 0, 0, sp.default_sort_key(factor))
        if isinstance(base, sp.cos | sp.sin):
            return (1, self._joint_position(base.args[0]), isinstance(base, sp.sin),
                    sp.default_sort_key(factor))
        if base.is_Add:
            return (2, 0, 0, sp.default_sort_key(factor))
        return (0, base not in self.leading, 0, sp.default_sort_key(factor))

    # trigonometry

    def _print_cos(self, expr: sp.cos, exp: str | None = None) -> str:
        return self._trig("c", r"\cos", expr.args[0], exp)

    def _print_sin(self, expr: sp.sin, exp: str | None = None) -> str:
        return self._trig("s", r"\sin", expr.args[0], exp)

    def _trig(self, letter: str, command: str, angle: sp.Expr, exp: str | None) -> str:
        power = f"^{{{exp}}}" if exp is not None else ""
        if angle in self.shorthand:
            return f"{letter}_{{{self.shorthand[angle]}}}{power}"
        if angle.is_Symbol:
            return f"{command}{power} {self._print(angle)}"
        inner = self.angle_text(angle).replace(r"\frac", r"\tfrac")
        return f"{command}{power}({inner})"

    def angle_text(self, angle: sp.Expr) -> str:
        """An angle with its joint variables first, in table order, then the constants."""
        terms = sorted(
            sp.Add.make_args(angle),
            key=lambda term: (self._joint_position(term), sp.default_sort_key(term)),
        )
        text = ""
        for position, term in enumerate(terms):
            if position and term.could_extract_minus_sign():
                text += " - " + self._print(-term)
            else:
                text += (" + " if position else "") + self._print(term)
        return text

    def ordered_position(self, term: sp.Expr) -> int:
        """Where ``term``'s first joint variable comes in the table (after all: none)."""
        return self._joint_position(term)

    def _joint_position(self, term: sp.Expr) -> int:
        symbols = [self.joint_order[s] for s in term.free_symbols if s in self.joint_order]
        return min(symbols) if symbols else len(self.joint_order)


class FractionPrinter(LatexKinematicsPrinter):
    """The printer of the base-parameter write-up, whose numbers are exact: a rational with a
    denominator of at most ``FRACTION_MAX_DENOMINATOR`` prints as a fraction (the
    Christoffel symbols' ``\\tfrac{1}{2}``), any other as a ``FLOAT_DIGITS``-digit decimal
    (gravity's 9.81, a length in mm squared)."""

    def _print_Rational(self, expr: sp.Rational) -> str:
        if expr.is_Integer:
            return super()._print_Rational(expr)
        if expr.q > FRACTION_MAX_DENOMINATOR:
            return self._print_Float(sp.Float(expr))
        sign = "- " if expr < 0 else ""
        return rf"{sign}\tfrac{{{abs(expr.p)}}}{{{expr.q}}}"


def exact_decimal(number: sp.Rational) -> str | None:
    """``2159/5000`` → ``"0.4318"``; None unless the expansion ends within 12 places."""
    numerator, denominator = int(number.p), int(number.q)
    rest, twos, fives = denominator, 0, 0
    while rest % 2 == 0:
        rest, twos = rest // 2, twos + 1
    while rest % 5 == 0:
        rest, fives = rest // 5, fives + 1
    places = max(twos, fives)
    if rest != 1 or places > 12:
        return None
    digits = str(abs(numerator) * 10**places // denominator).rjust(places + 1, "0")
    whole, fraction = digits[: len(digits) - places], digits[len(digits) - places :]
    return ("-" if numerator < 0 else "") + whole + ("." + fraction if fraction else "")
