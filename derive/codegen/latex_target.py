"""LaTeX target: a SymPy printer, page layout of matrices, the view model of ``templates/latex/``.

The write-up is symbolic: it prints ``Kinematics`` and the closed forms of ``Dynamics``
directly (parameters as symbols, no CSE), so the prepared numeric routines are not used.
Every string the templates need is made here; the templates only lay out the document.

Notation. Each matrix is printed in two forms, and each template picks one:
- ``plain``: ``\\cos\\theta_{1}``, ``\\sin(\\phi + \\theta)``;
- ``shorthand``: the textbook abbreviations ``c_{1} = \\cos\\theta_{1}``,
  ``s_{23} = \\sin(\\theta_{2} + \\theta_{3})`` (``c_{\\phi+\\theta-\\psi}`` when the joint symbols
  carry no common numbered stem), listed in a legend; angles that are not a sum or
  difference of joint variables (e.g. with an offset) stay in the plain form.
``derivation.tex`` and ``equations_shorthand.tex`` use ``forms.shorthand`` (the fragments'
legend is ``equations_legend.tex``, their labels ``derive:<robot>:short:…``) and
``equations.tex`` uses ``forms.plain``, whose fragments need no legend. Signs are pulled out
of products (:meth:`LatexKinematicsPrinter.sign_normalised`), a vector equal to one written
before is written ``o_{5} = o_{4}``, and with the robot option ``latex_lengths = "symbols"``
constant DH lengths print as ``a_{2}``, ``d_{3}`` (:func:`_with_length_symbols`).

Numbers: a rational with a terminating decimal expansion (a length written as 0.4318 is
the exact 2159/5000) is printed as that exact decimal; constants with roots or π keep
SymPy's fractions (``\\frac{\\sqrt{3}}{2}``, ``\\frac{\\pi}{6}``); floats (cosines of angles
such as 37.5°) are merged per term and rounded to ``FLOAT_DIGITS`` significant digits. The
write-up folds ``sin²x + cos²x`` (left by the Jacobian's cross products) where that
shortens an entry; the values are those of ``Kinematics``.

Layout: pdflatex is not needed to generate, so widths are estimated (:func:`latex_width`,
calibrated against pdflatex, erring wide) for the column the user names with
``--latex-width`` (:class:`PageWidth`: 345 pt by default, 221 pt for the article's two
columns, 252 pt for IEEE's, or any width in pt). A matrix that fits is one display;
otherwise a transform is written as its columns ``x_i, y_i, z_i, o_i`` and the Jacobian as
its blocks ``J_v``, ``J_ω``, each a matrix or entry by entry, an entry too wide for a line is
broken between terms (pages may break between entries: ``\\displaybreak[0]``), and tables
are split into parts. Every matrix carries one
``\\label``, ``derive:<robot>:A_<i>``, ``derive:<robot>:H_0_<i>`` (``H_0_t`` for the tool
frame, ``H_0_0`` for the base) or ``derive:<robot>:J``.

Size: the closed form of an arm without parallel axes grows exponentially with its length,
so an entry of more than ``MAX_OPERATIONS`` operations
(:func:`derive.symbolic.kinematics.operation_count`) is not printed expanded: such a frame is written
by its columns in terms of the previous frame's (``H_{0}^{7} = H_{0}^{6} A_{7}``,
``x_{7} = c_{7} x_{6} + s_{7} y_{6}``: :meth:`Layout.frame_by_columns`), a joint-form axis
as ``u_x x_i + u_y y_i + u_z z_i`` and a column of J by its rule from the printed z and o.

Joint form (``Convention.JOINTS``, URDF): the DH table becomes a table of each row's type,
motion (variable plus offset), limits, origin and axis u_i (:func:`_joint_table`; two tables
when one is too wide, long names broken after underscores), and the Jacobian's axes are
``{}^{0}u_{i} = R_0^i u_i``. Joint names that are no single symbol (``shoulder_pan_joint``)
print as ``q_{1}`` … ``q_{n}`` (:func:`numbered_symbols`); the loader's notes are listed.

Dynamics (robots with inertial data): M, g and C are printed entry by entry from their
closed forms (:func:`dynamics_matrices`), each entry written out only within
``MAX_DYNAMICS_OPERATIONS`` operations; the others are named in one line, and the write-up
then states the Newton–Euler recursion instead. Labels ``derive:<robot>:M``, ``…:g`` and
``…:C`` sit on the first display of each, written out or not.
"""

from __future__ import annotations

import dataclasses
import re
import unicodedata
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import sympy as sp
from sympy.printing.latex import LatexPrinter
from sympy.printing.precedence import PRECEDENCE
from sympy.simplify.fu import TR10i

from derive.codegen.routine import PreparedRoutine
from derive.symbolic.dynamics import Dynamics, Quantity, rate_symbols
from derive.symbolic.jacobian_dot import jacobian_rate
from derive.symbolic.kinematics import (
    EXPAND_MAX_TERMS,
    TIDY_MAX_TERMS,
    Kinematics,
    derive_kinematics,
    expanded_terms_bound,
    fold_squares,
    operation_count,
    placement_matrix,
)
from derive.symbolic.kinematics import FLOAT_DIGITS as FLOAT_PRECISION
from derive.model.robot import (
    LATEX_SYMBOL,
    AngleUnit,
    Body,
    Convention,
    Joint,
    JointType,
    Robot,
    default_latex,
    length_symbols,
)

FLOAT_DIGITS = 6
MAX_OPERATIONS = 40  # an entry of a frame, axis or Jacobian longer than this is not expanded
TIDY_MAX_OPERATIONS = 600  # matrices with longer entries are not tidied (they are not printed)
MAX_DYNAMICS_OPERATIONS = 60  # an entry of M, g or C with more is not written out
SIMPLIFY_MAX_OPERATIONS = 4000  # closed-form entries of M and C longer than this stay as they are
GRAVITY_SIMPLIFY_MAX_OPERATIONS = 10000  # for g, whose expansion is cheap (finds a Panda's g_1 = 0)
FOLD_MAX_OPERATIONS = 3 * MAX_DYNAMICS_OPERATIONS  # longer expanded entries are not tidied further
ROUNDING = 1e-10  # relative size of the float terms of an entry that are dropped as rounding
# jinja2 syntax of the LaTeX templates: LaTeX's braces, % and # stay literal.
LATEX_SYNTAX = {
    "block_start_string": "<%",
    "block_end_string": "%>",
    "variable_start_string": "<<",
    "variable_end_string": ">>",
    "comment_start_string": "<#",
    "comment_end_string": "#>",
}
# Text widths (pt) of the layouts papers use: the article class's text and two-column
# column (10 pt, a4paper), and IEEEtran's column.
WIDTH_PRESETS = {"onecolumn": 345.0, "twocolumn": 221.0, "ieee": 252.0}
DEFAULT_WIDTH = "onecolumn"
MIN_WIDTH, MAX_WIDTH = 180.0, 540.0  # pt: a 4x4 matrix of short entries; an A4 page
TWO_COLUMN_MAX_WIDTH = 265.0  # pt: derivation.tex of a narrower width is set in two columns
TWO_COLUMN_SEPARATION = 12.0  # pt, IEEEtran's \columnsep


@dataclasses.dataclass(frozen=True)
class PageWidth:
    """The column width the write-up is laid out for, and its widths in em (10 pt).

    ``display`` leaves room for an equation number, ``line`` a margin for the estimate of
    :func:`latex_width` (unnumbered lines).
    """

    points: float
    name: str  # a preset name or the width as given in pt ("300")

    @property
    def text(self) -> float:
        return self.points / 10

    @property
    def display(self) -> float:
        return self.text - 4.5

    @property
    def line(self) -> float:
        return self.text - 3.5

    @property
    def documentclass_options(self) -> str:
        """``\\documentclass`` options of derivation.tex set at this width."""
        return "a4paper,twocolumn" if self.points <= TWO_COLUMN_MAX_WIDTH else "a4paper"

    @property
    def geometry(self) -> str | None:
        """``geometry`` options that give derivation.tex this column width; None for the
        article's own (345 pt one column, 221 pt two columns)."""
        if self.points in (WIDTH_PRESETS["onecolumn"], WIDTH_PRESETS["twocolumn"]):
            return None
        if self.points <= TWO_COLUMN_MAX_WIDTH:
            total = 2 * self.points + TWO_COLUMN_SEPARATION
            return f"textwidth={total:g}pt,columnsep={TWO_COLUMN_SEPARATION:g}pt"
        return f"textwidth={self.points:g}pt"


def page_width(text: str | float | None = None) -> PageWidth:
    """The width ``--latex-width`` names: a preset (``onecolumn``, ``twocolumn``, ``ieee``) or
    a length in pt (``300`` or ``300pt``), from ``MIN_WIDTH`` to ``MAX_WIDTH``.

    Raises:
        ValueError: anything else (one line saying what was expected).

    Example:
        >>> page_width("twocolumn").points, page_width("300pt").name
        (221.0, '300')
    """
    if text is None:
        text = DEFAULT_WIDTH
    if isinstance(text, str) and text in WIDTH_PRESETS:
        return PageWidth(WIDTH_PRESETS[text], text)
    expected = (f"expected {', '.join(WIDTH_PRESETS)} or a width in pt from "
                f"{MIN_WIDTH:g} to {MAX_WIDTH:g}")
    number = text.removesuffix("pt") if isinstance(text, str) else text
    try:
        points = float(number)
    except ValueError:
        raise ValueError(f"LaTeX width {text!r}: {expected}") from None
    if not MIN_WIDTH <= points <= MAX_WIDTH:  # also refuses nan
        raise ValueError(f"LaTeX width {text!r}: {expected}")
    preset = next((name for name, value in WIDTH_PRESETS.items() if value == points), None)
    return PageWidth(points, preset or f"{points:g}")

# A table column: header, unit row cell, alignment (l, c, r) and one cell per row.
TableColumn = tuple[str, str, str, list[str]]

# -- text ------------------------------------------------------------------------------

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


# -- printer ---------------------------------------------------------------------------


class LatexKinematicsPrinter(LatexPrinter):
    """SymPy's LaTeX printer with the robot's symbols, readable numbers and trig notation.

    Args:
        symbol_names: LaTeX of each symbol (joint variables and parameters).
        joint_order: the joint symbols in table order; sums of them print in that order.
        shorthand: subscript of each trig argument printed as ``c_{…}``/``s_{…}``; empty
            for the plain ``\\cos``/``\\sin`` form.
        leading: symbols written first in a product (the masses: ``m_{2} a_{1}``); sums
            start with the terms that hold one.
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
        self.leading = frozenset(leading)
        self.trailing = {symbol: position for position, symbol in enumerate(trailing)}

    def with_symbols(self, names: Mapping[sp.Symbol, str]) -> LatexKinematicsPrinter:
        """This printer also naming ``names`` (vectors such as ``x_{6}``), which are written
        last in products and order the terms of sums as they are listed."""
        return LatexKinematicsPrinter({**self._settings["symbol_names"], **names},
                                      list(self.joint_order), self.shorthand, self.leading,
                                      [*self.trailing, *names])

    def _as_ordered_terms(self, expr: sp.Expr, order: str | None = None) -> list[sp.Expr]:
        def key(term: sp.Expr) -> tuple[bool, int]:
            rates = [self.trailing[s] for s in term.free_symbols if s in self.trailing]
            return (not term.free_symbols & self.leading, min(rates, default=-1))

        return sorted(super()._as_ordered_terms(expr, order=order), key=key)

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
        return self.negative(self._as_ordered_terms(expr)[0])

    def negative(self, term: sp.Expr) -> bool:
        """Whether ``term`` (not a sum) prints with a leading minus (after
        :meth:`sign_normalised`)."""
        normalised = self.sign_normalised(term)
        if normalised.is_Mul or normalised.is_Number:
            coefficient = normalised.as_coeff_Mul()[0]
            return bool(coefficient.is_extended_negative)
        return normalised.could_extract_minus_sign()

    def _factor_key(self, factor: sp.Expr) -> tuple[int, int, int, Any]:
        base = factor.base if factor.is_Pow else factor
        if factor.free_symbols and factor.free_symbols <= self.trailing.keys():
            return (2, 0, 0, sp.default_sort_key(factor))
        if isinstance(base, sp.cos | sp.sin):
            return (1, self._joint_position(base.args[0]), isinstance(base, sp.sin),
                    sp.default_sort_key(factor))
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

    def _joint_position(self, term: sp.Expr) -> int:
        symbols = [self.joint_order[s] for s in term.free_symbols if s in self.joint_order]
        return min(symbols) if symbols else len(self.joint_order)

    # breaking

    def pieces(self, expr: sp.Expr, width: float) -> list[str]:
        """LaTeX of ``expr`` cut where a line may break: before a term of a sum and, in a
        product wider than ``width`` (em), inside and between its sums in ``\\bigl( … \\bigr)``."""
        text = self._print(expr)
        if latex_width(text) <= width:
            return [text]
        if expr.is_Add:
            return self._term_pieces(expr, width)
        expr = self.sign_normalised(expr)
        if expr.is_Mul and self.negative(expr):
            part = self.pieces(-expr, width)
            return ["- " + part[0], *part[1:]]
        sums = [factor for factor in expr.args if factor.is_Add] if expr.is_Mul else []
        if not sums:
            return [text]
        others = [factor for factor in expr.args if not factor.is_Add]
        tail = sp.Mul(*(f for f in others
                       if f.free_symbols and f.free_symbols <= self.trailing.keys()))
        others = sp.Mul(*others) / tail
        head = {1: "", -1: "- "}.get(others)
        if head is None:
            head = self.parenthesize(others, PRECEDENCE["Mul"], strict=True) + " "
        result = []
        for factor in sums:  # a sum too wide beside the other factors is cut between terms
            part = self._term_pieces(factor, width - 1.0)
            part[0] = r"\bigl(" + part[0]
            part[-1] += r"\bigr)"
            result += part
        result[0] = head + result[0]
        if tail != 1:
            result[-1] += " " + self._print(tail)
        return result

    def _term_pieces(self, expr: sp.Add, width: float) -> list[str]:
        """Pieces of a sum: one or more per term, each after its sign."""
        result: list[str] = []
        for position, term in enumerate(self._as_ordered_terms(expr)):
            sign = ""
            if position:
                sign = " + "
                if self.negative(term):
                    sign, term = " - ", -term
            part = self.pieces(term, width)
            result += [sign + part[0], *part[1:]]
        return result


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


# -- widths ----------------------------------------------------------------------------

_TOKEN = re.compile(r"\\[A-Za-z]+|\\.|[{}_^]|\s+|.")
_COMMAND_WIDTH = {
    "cos": 1.67, "sin": 1.56, "pi": 0.6, "cdot": 0.78, "times": 1.22, "quad": 1.0,
    "qquad": 2.0, "cdots": 1.4, "ldots": 1.4, "left": 0.0, "right": 0.0, "bigl": 0.1,
    "bigr": 0.1, ",": 0.17, ";": 0.28, "!": -0.17, "mathrm": 0.0, "prime": 0.3, " ": 0.34,
    "dot": 0.0, "ddot": 0.0,
}
_CHAR_WIDTH = {"M": 0.97, "W": 1.05, "+": 1.22, "-": 1.22, "=": 1.34, ",": 0.45, ".": 0.28,
               "(": 0.39, ")": 0.39,
               "[": 0.28, "]": 0.28, "'": 0.3, "&": 0.0}


def latex_width(text: str) -> float:
    """Estimated width in em of inline math ``text`` in 10 pt Computer Modern (generous)."""
    width, _ = _measure(_TOKEN.findall(text), 0, 1.0)
    return width


def _measure(tokens: list[str], position: int, scale: float) -> tuple[float, int]:
    """Width of tokens from ``position`` up to the closing brace of this group."""
    width = 0.0
    while position < len(tokens):
        token = tokens[position]
        position += 1
        if token == "}":
            break
        if token == "{":
            part, position = _measure(tokens, position, scale)
        elif token in ("_", "^"):
            part, position = _argument(tokens, position, scale * 0.7)
        elif token in (r"\frac", r"\tfrac"):
            top, position = _argument(tokens, position, scale)
            bottom, position = _argument(tokens, position, scale)
            part = max(top, bottom) + 0.24 * scale
        elif token == r"\sqrt":
            part, position = _argument(tokens, position, scale)
            part += 0.85 * scale
        elif token.startswith("\\"):
            part = _COMMAND_WIDTH.get(token[1:], 0.6) * scale
        elif token.isspace():
            part = 0.0
        elif token.isdigit():
            part = 0.5 * scale
        else:
            part = _CHAR_WIDTH.get(token, 0.8 if token.isupper() else 0.55) * scale
        width += part
    return width, position


def _argument(tokens: list[str], position: int, scale: float) -> tuple[float, int]:
    """Width of one macro argument: a braced group or a single token."""
    if position < len(tokens) and tokens[position] == "{":
        return _measure(tokens, position + 1, scale)
    return _measure(tokens[position : position + 1], 0, scale)[0], position + 1


# -- layout ----------------------------------------------------------------------------


def _display(environment: str, body: str) -> dict[str, str]:
    return {"environment": environment, "body": body}


def _bmatrix(rows: Sequence[Sequence[str]]) -> str:
    return r"\begin{bmatrix} " + r" \\ ".join(" & ".join(row) for row in rows) + r" \end{bmatrix}"


def _bmatrix_width(rows: Sequence[Sequence[str]]) -> float:
    columns = range(len(rows[0]))
    return sum(max(latex_width(row[c]) for row in rows) for c in columns) + len(rows[0]) - 1 + 1.0


class OperationBudget:
    """Which matrices and entries the write-up writes out: those within ``limit`` operations."""

    def __init__(self, limit: int = MAX_OPERATIONS) -> None:
        self.limit = limit
        self.memo: dict[sp.Expr, int] = {}

    def exclude(self, definitions: Iterable[tuple[sp.Symbol, sp.Expr]]) -> None:
        """Let no entry fit that holds one of the symbols ``definitions`` define: the
        intermediates of a long chain's recursive form, whose closed forms are far longer."""
        self.memo.update((symbol, self.limit + 1) for symbol, _ in definitions)

    def largest(self, matrix: sp.Matrix) -> int:
        """Operation count of the longest entry of ``matrix``."""
        return max(operation_count(entry, self.memo) for entry in matrix)

    def fits(self, matrix: sp.Matrix) -> bool:
        return self.largest(matrix) <= self.limit

    def entry_fits(self, entry: sp.Expr) -> bool:
        return operation_count(entry, self.memo) <= self.limit


class Layout:
    """Typesets named matrices as displays that fit the page; one printer, one form."""

    def __init__(self, printer: LatexKinematicsPrinter, budget: OperationBudget,
                 width: PageWidth | None = None) -> None:
        self.printer = printer
        self.budget = budget
        self.width = width or page_width()
        self.printed: dict[tuple[sp.Expr, ...], str] = {}  # vectors written out, by value
        self.stated: set[str] = set()  # names of the vectors written out or equated

    def entries(self, matrix: sp.Matrix) -> list[list[str]]:
        return [[self.printer.doprint(matrix[r, c]) for c in range(matrix.cols)]
                for r in range(matrix.rows)]

    def matrix(
        self,
        name: str,
        matrix: sp.Matrix,
        label: str,
        columns: Sequence[str] = (),
        constant_rows: int = 0,
    ) -> list[dict[str, str]]:
        """Displays of ``name = matrix``; the first is numbered and carries ``label``.

        Args:
            name: LaTeX of the matrix's symbol.
            matrix: the SymPy matrix.
            label: its ``\\label``.
            columns: LaTeX names of its columns; when the whole matrix is too wide it is
                written as a row of these names, then column by column.
            constant_rows: trailing rows that stay in that first display ([0 0 0 1]).
        """
        rows = self.entries(matrix)
        if latex_width(name) + 1.34 + _bmatrix_width(rows) <= self.width.display:
            return [_display("equation", f"{name} = {_bmatrix(rows)}\n\\label{{{label}}}")]
        if not columns:
            return self._entry_displays(_entries(name, matrix, range(matrix.cols)), label)
        top = matrix.rows - constant_rows
        skeleton = [list(columns), *rows[top:]]
        displays = [_display("equation", f"{name} = {_bmatrix(skeleton)}\n\\label{{{label}}}")]
        # Entries of a too wide column are named after the matrix when it is one letter (J_{21}).
        owner = name if re.fullmatch(r"[A-Za-z]", name) else None
        named = [
            (column_name, matrix[:top, column],
             _entries(owner, matrix[:top, :], [column]) if owner else None)
            for column, column_name in enumerate(columns)
        ]
        return displays + self.vectors(named)

    def vectors(
        self,
        named: Sequence[tuple[str, sp.Matrix, list[tuple[str, sp.Expr]] | None]],
        definition: str | None = None,
    ) -> list[dict[str, str]]:
        """Column vectors ``name = v``, packed side by side; a too wide one entry by entry; one
        equal to a vector written out before as ``name = ``that vector's name (``o_{5} = o_{4}``),
        or not at all when it is that vector.

        Each item is (name, vector, named entries or None for ``(name)_{r}``). With a
        ``definition`` (LaTeX saying where the vectors come from), vectors with an entry
        longer than ``MAX_OPERATIONS`` are not written out: one line names them.
        """
        displays: list[dict[str, str]] = []
        texts: list[tuple[str, float]] = []
        long = [name for name, vector, _ in named if not self.budget.fits(vector)]
        if definition is not None and long:
            lines = _name_lines(f"{long[0]}," if len(long) > 1 else long[0], long[1:],
                                self.width.line)
            if latex_width(f"{lines[-1]}:\\ {definition}") > self.width.line:
                lines.append("")  # the definition on a line of its own
            lines[-1] += f":\\ {definition}"
            displays.append(_display("gather*", " \\\\\n".join(lines)))
            named = [item for item in named if self.budget.fits(item[1])]
        for name, vector, entries in named:
            if name in self.stated:
                continue  # already written out or equated (a column of H_0^i)
            self.stated.add(name)
            seen = self.printed.setdefault(tuple(vector), name)
            if seen != name:  # written out before under another name: o_{5} = o_{4}
                texts.append((f"{name} = {seen}", latex_width(name) + 1.34 + latex_width(seen)))
                continue
            rows = self.entries(vector)
            width = latex_width(name) + 1.34 + _bmatrix_width(rows)
            if width <= self.width.line:
                texts.append((f"{name} = {_bmatrix(rows)}", width))
                continue
            displays += _gather(texts, self.width.line)
            texts = []
            displays += self._entry_displays(entries or _entries(name, vector, [0]))
        return displays + _gather(texts, self.width.line)

    def frame_by_columns(self, name: str, frame: str, previous: str, local: sp.Matrix,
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
        printer = self.printer.with_symbols(
            {symbol: f"{axis}_{{{previous}}}" for axis, symbol in axes.items()})
        basis = [axes["x"], axes["y"], axes["z"]]
        columns = [sum((local[k, j] * basis[k] for k in range(3)), sp.Integer(0))
                   for j in range(3)]
        columns.append(axes["o"] + sum((local[k, 3] * basis[k] for k in range(3)), sp.Integer(0)))
        cells = [[f"{axis}_{{{frame}}}" for axis in "xyzo"], ["0", "0", "0", "1"]]
        skeleton = _bmatrix(cells)
        if latex_width(f"{name} = {definition} = ") + _bmatrix_width(cells) <= self.width.display:
            first = f"{name} = {definition} = {skeleton}"
        else:
            first = f"\\begin{{split}}\n{name} &= {definition} \\\\\n&= {skeleton}\n\\end{{split}}"
        entries = [(f"{axis}_{{{frame}}}", column)
                   for axis, column in zip("xyzo", columns, strict=True)]
        return [_display("equation", f"{first}\n\\label{{{label}}}"),
                *Layout(printer, self.budget, self.width)._entry_displays(entries)]

    def jacobian(self, matrix: sp.Matrix, label: str) -> list[dict[str, str]]:
        """Displays of the 6×n Jacobian ``J``, its linear block (rows 1–3) ruled off from its
        angular block: one matrix when it fits; else ``J = [J_v; J_ω]`` and each block as a
        matrix or, when too wide, entry by entry (its zero entries named in one line); when
        an entry is longer than the budget, ``J = [J_1 ⋯ J_n]``, the columns within it
        written out and the others left to the column rule ``J_k = [z × (o_n − o); z]``."""
        dof = matrix.cols
        if not self.budget.fits(matrix):
            skeleton = [["J_{1}", r"\cdots", f"J_{{{dof}}}"]]
            definition = f"J = {_bmatrix(skeleton)}"
            named = [(f"J_{{{k + 1}}}", matrix[:, k], _entries("J", matrix, [k]))
                     for k in range(dof)]
            long = [name for name, column, _ in named if not self.budget.fits(column)]
            which = (", ".join(f"${name}$" for name in long) if len(long) < dof
                     else "every column")
            note = rf"\text{{({which} by the rule above)}}"
            if 2.5 + _bmatrix_width(skeleton) + 1.0 + latex_width(note) <= self.width.display:
                body = f"{definition}\\quad {note}"
            else:
                if latex_width(note) > self.width.display:  # the names on as many lines as needed
                    names = [f"${name}$" for name in long]
                    names[-1] += " by the rule above)"
                    note = " \\\\\n".join(rf"\text{{{line}}}" for line in _name_lines(
                        f"({names[0]}" + ("," if len(names) > 1 else ""), names[1:],
                        self.width.display))
                body = f"\\begin{{gathered}}\n{definition} \\\\\n{note}\n\\end{{gathered}}"
            short = [item for item in named if self.budget.fits(item[1])]
            return [_display("equation", f"{body}\n\\label{{{label}}}"), *self.vectors(short)]
        rows = self.entries(matrix)
        ruled = (r"\begin{bmatrix} " + r" \\ ".join(" & ".join(row) for row in rows[:3])
                 + r" \\ \hline " + r" \\ ".join(" & ".join(row) for row in rows[3:])
                 + r" \end{bmatrix}")
        if latex_width("J") + 1.34 + _bmatrix_width(rows) <= self.width.display:
            return [_display("equation", f"J = {ruled}\n\\label{{{label}}}")]
        displays = [_display("equation", r"J = \begin{bmatrix} J_{v} \\ \hline J_{\omega} "
                             f"\\end{{bmatrix}}\n\\label{{{label}}}")]
        for block, top in ((r"J_{v}", 0), (r"J_{\omega}", 3)):
            block_rows = rows[top:top + 3]
            if latex_width(block) + 1.34 + _bmatrix_width(block_rows) <= self.width.line:
                displays.append(_display("equation*", f"{block} = {_bmatrix(block_rows)}"))
                continue
            entries = [(f"J_{{{r + 1}{',' if dof > 9 else ''}{c + 1}}}", matrix[r, c])
                       for c in range(dof) for r in range(top, top + 3)]
            displays += self._entry_displays([item for item in entries if item[1] != 0])
            zeros = [name for name, entry in entries if entry == 0]
            if zeros:  # one line for the zero entries, as for M and C
                lines = _name_lines(r"\text{zero:}", zeros, self.width.line)
                displays.append(_display("gather*", " \\\\\n".join(lines)))
        return displays

    def quantity(self, name: str, matrix: sp.Matrix, label: str, *, symmetric: bool = False,
                 budget: OperationBudget) -> dict[str, Any]:
        """Displays of ``name = matrix`` whose entries are within ``budget``, each written out.

        One display when the whole matrix fits a line; otherwise its non-zero entries (the
        upper triangle when ``symmetric``) one by one, then a line naming the zero entries
        and one naming those not written out. The first display is numbered and carries
        ``label``. Returns the displays and whether the entries are listed one by one.
        """
        if budget.fits(matrix):
            rows = self.entries(matrix)
            if latex_width(name) + 1.34 + _bmatrix_width(rows) <= self.width.display:
                return {"listed": False, "displays": [
                    _display("equation", f"{name} = {_bmatrix(rows)}\n\\label{{{label}}}")]}
        cells = [(r, c) for r in range(matrix.rows) for c in range(matrix.cols)
                 if not symmetric or c >= r]
        positions = ((r, c) for c in range(matrix.cols) for r in range(matrix.rows))
        names = {position: entry_name for position, (entry_name, _) in
                 zip(positions, _entries(name, matrix, range(matrix.cols)), strict=True)}
        written = [(names[cell], matrix[cell]) for cell in cells
                   if matrix[cell] != 0 and budget.entry_fits(matrix[cell])]
        notes = [(text, [names[cell] for cell in cells if test(matrix[cell])]) for text, test in (
            (r"\text{zero:}", lambda entry: entry == 0),
            (rf"\text{{not written out (over {budget.limit} operations):}}",
             lambda entry: not budget.entry_fits(entry)))]
        lines = [line for text, listed in notes if listed
                 for line in _name_lines(text, listed, self.width.line)]
        displays = self._entry_displays(written, label) if written else []
        if lines and not written:
            first = "\\begin{gathered}\n" + " \\\\\n".join(lines) + "\n\\end{gathered}"
            displays.append(_display("equation", f"{first}\n\\label{{{label}}}"))
        elif lines:
            displays.append(_display("gather*", " \\\\\n".join(lines)))
        return {"listed": True, "displays": displays}

    def _entry_displays(
        self, entries: Sequence[tuple[str, sp.Expr]], label: str | None = None
    ) -> list[dict[str, str]]:
        """Equations ``name = entry``, broken between terms; with a ``label``, numbered once."""
        rows = [self._broken(name, expr) for name, expr in entries]
        if label is not None:
            rows = [[line + (f" \\label{{{label}}}" if (n, i) == (0, 0) else " \\notag")
                     for i, line in enumerate(lines)] for n, lines in enumerate(rows)]
        body = " \\displaybreak[0] \\\\\n".join(" \\\\\n".join(lines) for lines in rows)
        return [_display("align*" if label is None else "align", body)]

    def _broken(self, left: str, expr: sp.Expr) -> list[str]:
        """Rows ``left &= …`` then ``&\\quad {}+ …``, each within the line width."""
        first = self.width.line - latex_width(left) - 1.34
        later = first - 1.0
        lines: list[list[str]] = [[]]
        used = 0.0
        for piece in self.printer.pieces(expr, later):
            width = latex_width(piece)
            if lines[-1] and used + width > (first if len(lines) == 1 else later):
                lines.append([])
                used = 0.0
                piece = "{}" + piece.lstrip()
            lines[-1].append(piece)
            used += width
        return [f"{left} &= {''.join(lines[0])}",
                *(f"&\\quad {''.join(line)}" for line in lines[1:])]


def _entries(name: str, matrix: sp.Matrix, columns: Iterable[int]) -> list[tuple[str, sp.Expr]]:
    """(LaTeX name, entry) of some columns: ``J_{21}``, ``(o_{3})_{2}``, ``(H_{0}^{2})_{21}``."""
    comma = "," if max(matrix.shape) > 9 else ""
    result = []
    for column in columns:
        for row in range(matrix.rows):
            index = f"{row + 1}" if matrix.cols == 1 else f"{row + 1}{comma}{column + 1}"
            owner = name if re.fullmatch(r"[A-Za-z]", name) else rf"\bigl({name}\bigr)"
            result.append((f"{owner}_{{{index}}}", matrix[row, column]))
    return result


def _name_lines(text: str, names: Sequence[str], width: float) -> list[str]:
    """``text`` then ``names`` separated by commas, broken into lines within ``width`` (em)."""
    lines = [text]
    for position, entry_name in enumerate(names):
        piece = entry_name + ("," if position < len(names) - 1 else "")
        if latex_width(lines[-1] + r"\ " + piece) > width:
            lines.append(piece)
        else:
            lines[-1] += r"\ " + piece
    return lines


def _gather(texts: Sequence[tuple[str, float]], width: float) -> list[dict[str, str]]:
    """One ``gather*`` of (text, width) items, separated by ``\\quad``, as many per row as
    fit in ``width`` (em)."""
    if not texts:
        return []
    lines: list[list[str]] = [[]]
    used = 0.0
    for text, item_width in texts:
        if lines[-1] and used + 2.0 + item_width > width:
            lines.append([])
            used = 0.0
        used += item_width + (2.0 if lines[-1] else 0.0)
        lines[-1].append(text)
    body = " \\displaybreak[0] \\\\\n".join(",\\quad ".join(line) for line in lines)
    return [_display("gather*", body)]


# -- shorthand -------------------------------------------------------------------------


def shorthand_subscripts(robot: Robot, symbols: Sequence[sp.Symbol],
                         angles: Iterable[sp.Expr]) -> dict[sp.Expr, str]:
    """Subscript of each angle that is a sum or difference of revolute joint variables.

    ``θ_2 + θ_3`` → ``23`` when every revolute joint's symbol is one stem with a number
    (``\\theta_{1}`` … ``\\theta_{6}``), else the symbols themselves: ``φ + θ − ψ`` →
    ``\\phi+\\theta-\\psi``. Positive terms come first, each group in table order.
    """
    revolute = [(joint, symbol) for joint, symbol in zip(robot.moving_joints, symbols, strict=True)
                if joint.type is JointType.REVOLUTE]
    numbered = [re.fullmatch(r"(.+?)_\{?(\d+)\}?", joint.latex) for joint, _ in revolute]
    if numbered and all(numbered) and len({m.group(1) for m in numbered if m}) == 1:
        digits = [m.group(2) for m in numbered if m]
        separator = "," if any(len(d) > 1 for d in digits) else ""
        index = dict(zip((s for _, s in revolute), digits, strict=True))
    else:  # c_{\phi+\theta}: juxtaposed symbols would read as a product
        separator = "+"
        index = {symbol: joint.latex for joint, symbol in revolute}
    order = list(index)
    result = {}
    for angle in angles:
        terms = angle.as_coefficients_dict()
        if 1 not in terms.values() or not all(
            symbol in index and coefficient in (1, -1) for symbol, coefficient in terms.items()
        ):
            continue
        plus = separator.join(index[s] for s in order if terms.get(s) == 1)
        minus = "".join("-" + index[s] for s in order if terms.get(s) == -1)
        result[angle] = plus + minus
    return result


def _trig_angles(matrices: Iterable[sp.Matrix], symbols: Sequence[sp.Symbol]) -> list[sp.Expr]:
    """Every argument of a sine or cosine, by number of terms, then joints in table order."""
    angles = {function.args[0] for matrix in matrices for entry in matrix
              for function in entry.atoms(sp.sin, sp.cos)}

    def key(angle: sp.Expr) -> tuple[int, list[int], Any]:
        used = [position for position, symbol in enumerate(symbols) if symbol in angle.free_symbols]
        return (len(sp.Add.make_args(angle)), used, sp.default_sort_key(angle))

    return sorted(angles, key=key)


# -- dynamics --------------------------------------------------------------------------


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


def _recursive_dynamics_matrices(dyn: Dynamics) -> dict[str, sp.Matrix]:
    """M, g and C of ``dyn`` as their entries in the recursion's intermediates, for a chain
    in the kinematics' recursive form: their closed forms are exponentially long (building
    them alone would take minutes), so the write-up states the recursion instead."""
    dof = dyn.kin.robot.dof
    return {"M": sp.Matrix(dof, dof, dyn.mass_matrix.entries),
            "g": sp.Matrix(dof, 1, dyn.gravity.entries),
            "C": sp.Matrix(dof, dof, dyn.coriolis.entries)}


def mass_symbols(robot: Robot) -> list[sp.Symbol]:
    """The parameters the bodies' masses are written in (the planar 2R's m_1, m_2), sorted."""
    bodies = [joint.body for joint in robot.joints if joint.body is not None]
    if robot.payload is not None:
        bodies.append(robot.payload)
    return sorted({symbol for body in bodies for symbol in body.mass.free_symbols},
                  key=sp.default_sort_key)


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
                         rates: Sequence[sp.Symbol]) -> sp.Expr:
    """The shortest of ``expanded``, its angle-sum fold, their collections by ``masses``
    (the textbook's ``m_2 (a_1² + …)``) and by ``rates`` (C's ``h (\\dot{q}_1 + \\dot{q}_2)``);
    the first of equals."""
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
    return _decimal_constants(min(candidates, key=operation_count))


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


def dotted(latex: str, command: str) -> str:
    """A joint symbol with ``\\dot`` or ``\\ddot`` over its letter.

    Example:
        >>> dotted(r"\\theta_{1}", r"\\dot")
        '\\\\dot{\\\\theta}_{1}'
    """
    match = re.fullmatch(r"(\\[A-Za-z]+|[A-Za-z])('*)(_.*)?", latex)
    if match is None:
        return rf"{command}{{{latex}}}"
    letter, primes, subscript = match.groups()
    return rf"{command}{{{letter}}}{primes}{subscript or ''}"


def _body_tables(robot: Robot, printer: LatexKinematicsPrinter,
                 width: PageWidth) -> list[dict[str, Any]]:
    """Tables of the bodies' masses and centres of mass, inertias and (when any is non-zero)
    products of inertia: as many of these column groups side by side as fit the page."""
    unit = latex_text(robot.length_unit)
    bodies = [(str(joint.index), rf"\texttt{{{latex_text(joint.name)}}}", joint.body)
              for joint in robot.joints if joint.body is not None]
    if robot.payload is not None:
        bodies.append(("t", "tool", robot.payload))

    def cell(value: sp.Expr) -> str:
        return f"${printer.doprint(_table_value(value))}$"

    def com(body: Body) -> str:
        return "$(" + ", ".join(printer.doprint(_table_value(c)) for c in body.com) + ")$"

    inertia_unit = rf"(kg\,{unit}$^2$)"
    groups: list[BodyGroup] = [
        (["$m$", "$c$"], ["(kg)", f"({unit})"],
         [[cell(body.mass), com(body)] for _, _, body in bodies]),
        ([r"$I_{xx}$", r"$I_{yy}$", r"$I_{zz}$"], [inertia_unit] * 3,
         [[cell(value) for value in body.inertia[:3]] for _, _, body in bodies]),
    ]
    if any(value != 0 for _, _, body in bodies for value in body.inertia[3:]):
        groups.append(([r"$I_{xy}$", r"$I_{xz}$", r"$I_{yz}$"], [inertia_unit] * 3,
                       [[cell(value) for value in body.inertia[3:]] for _, _, body in bodies]))
    named = [[index, name] for index, name, _ in bodies]
    first, tables = named, _table_groups(named, groups, width)
    if any(_table_width(first, table) > width.text for table in tables):
        first = [[index] for index, _, _ in bodies]  # the index alone; the DH table names them
        groups = [single for group in groups for single in _split_group(first, group, width)]
        tables = _table_groups(first, groups, width)
    lead = ["$i$", "body"][:len(first[0])]
    return [{
        "begin": rf"\begin{{tabular}}{{{'rl'[:len(lead)]}"
                 + "c" * sum(len(headers) for headers, _, _ in table) + "}",
        "end": r"\end{tabular}",
        "header": " & ".join([*lead, *(h for headers, _, _ in table for h in headers)]),
        "units": " & ".join(["" for _ in lead]
                            + _merged_units([u for _, units, _ in table for u in units])),
        "rows": [" & ".join([*first[row], *(c for _, _, cells in table for c in cells[row])])
                 for row in range(len(bodies))],
    } for table in tables]


BodyGroup = tuple[list[str], list[str], list[list[str]]]  # headers, units, cells per body


def _split_group(first: Sequence[Sequence[str]], group: BodyGroup,
                 width: PageWidth) -> list[BodyGroup]:
    """``group`` itself, or one group per column when it is wider than ``width`` alone."""
    if _table_width(first, [group]) <= width.text:
        return [group]
    headers, units, cells = group
    return [([header], [unit], [[row[column]] for row in cells])
            for column, (header, unit) in enumerate(zip(headers, units, strict=True))]


def _merged_units(units: Sequence[str]) -> list[str]:
    """Unit-row cells, a run of equal units as one ``\\multicolumn``."""
    cells: list[str] = []
    run = 0
    for position, unit in enumerate(units):
        run += 1
        if position + 1 < len(units) and units[position + 1] == unit:
            continue
        cells.append(unit if run == 1 else rf"\multicolumn{{{run}}}{{c}}{{{unit}}}")
        run = 0
    return cells


def _table_groups(first: Sequence[Sequence[str]], groups: Sequence[BodyGroup],
                  width: PageWidth) -> list[list[BodyGroup]]:
    """``groups`` packed into tables after the ``first`` columns, as many as fit ``width``."""
    tables: list[list[BodyGroup]] = [[]]
    for group in groups:
        if tables[-1] and _table_width(first, [*tables[-1], group]) > width.text:
            tables.append([])
        tables[-1].append(group)
    return tables


def _table_width(first: Sequence[Sequence[str]], groups: Sequence[BodyGroup]) -> float:
    """Estimated width in em of a table of the ``first`` columns and these column groups."""
    rows = [[*first[row], *(c for _, _, cells in groups for c in cells[row])]
            for row in range(len(first))]
    columns = list(zip(*rows, strict=True))
    return sum(max(_cell_width(cell) for cell in column) + 0.8 for column in columns)


def _cell_width(cell: str) -> float:
    if cell.startswith(r"\texttt{"):
        return 0.53 * (len(cell) - len(r"\texttt{}"))
    return latex_width(cell.strip("$")) if cell.startswith("$") else 0.5 * len(cell)


def _drive_table(robot: Robot, printer: LatexKinematicsPrinter,
                 width: PageWidth) -> list[dict[str, Any]]:
    """Jm, G, B, Tc of the joints whose drive adds armature or friction (no table if none
    does): one table, or two when one is wider than ``width``."""
    joints = [joint for joint in robot.moving_joints if not joint.drive.is_trivial]
    if not joints:
        return []

    def column(header: str, unit: str, values: Iterable[sp.Expr]) -> TableColumn:
        return (header, unit, "c", [f"${printer.doprint(_table_value(v))}$" for v in values])

    drives = [joint.drive for joint in joints]
    index = ("$i$", "", "r", [str(joint.index) for joint in joints])
    groups = [
        [("joint", "", "l", [rf"\texttt{{{latex_text(joint.name)}}}" for joint in joints]),
         column("$J_{m}$", r"(kg\,m$^2$)", (drive.motor_inertia for drive in drives)),
         column("$G$", "", (drive.gear_ratio for drive in drives))],
        [column("$B$", r"(N\,m\,s/rad)", (drive.viscous_friction for drive in drives)),
         column("$T_{c}^{+}$", r"(N\,m)", (drive.coulomb_friction[0] for drive in drives)),
         column("$T_{c}^{-}$", r"(N\,m)", (drive.coulomb_friction[1] for drive in drives))],
    ]
    return [_tabular(columns, width) for columns in _table_parts(index, groups, width)]


def _table_value(value: sp.Expr) -> sp.Expr:
    """A file value for a table: exact, or a float when its decimal expansion does not end."""
    if value.is_Rational and exact_decimal(value) is None:
        return sp.Float(value, FLOAT_PRECISION)
    return value


def _dynamics_context(dyn: Dynamics, matrices: Mapping[str, sp.Matrix],
                      printer: LatexKinematicsPrinter, budget: OperationBudget,
                      width: PageWidth) -> dict[str, Any]:
    """The equations-of-motion part of the view model that does not depend on the notation."""
    robot = dyn.kin.robot
    drives = [joint.drive for joint in robot.moving_joints]
    scaled = [joint.latex for joint, scale in zip(robot.moving_joints, dyn.si_scale, strict=True)
              if scale != 1]
    return {
        "rates": ", ".join(dotted(joint.latex, r"\dot") for joint in robot.moving_joints),
        "bodies": _body_tables(robot, printer, width),
        "drives": _drive_table(robot, printer, width),
        "gravity": "(" + ", ".join(printer.doprint(_table_value(g)) for g in robot.gravity) + ")",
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


def _dynamics_form(matrices: Mapping[str, sp.Matrix], layout: Layout, prefix: str,
                   budget: OperationBudget) -> dict[str, Any]:
    """Displays of M, g and C in one notation, labelled ``<prefix>M``, ``…g``, ``…C``."""
    return {name: {"label": f"{prefix}{name}",
                   **layout.quantity(name, matrix, f"{prefix}{name}", symmetric=name == "M",
                                     budget=budget)}
            for name, matrix in matrices.items()}


# -- context ---------------------------------------------------------------------------


def latex_context(
    kin: Kinematics, routines: tuple[PreparedRoutine, ...], dyn: Dynamics | None = None,
    width: PageWidth | None = None,
) -> dict[str, Any]:
    """Everything ``templates/latex/*.tex.jinja`` render, as strings (``routines`` unused),
    every display laid out for ``width`` (default: ``onecolumn``, 345 pt).

    Raises:
        ValueError: a joint's ``latex`` is neither one symbol nor the default for its name
            (possible only for a ``Robot`` built without the loader).
    """
    del routines
    width = width or page_width()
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
    if robot.symbolic_lengths:
        kin, lengths = _with_length_symbols(kin)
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
            dynamics = _recursive_dynamics_matrices(dyn)
            for quantity in (dyn.mass_matrix, dyn.gravity, dyn.coriolis):
                dynamics_budget.exclude(quantity.definitions)
        else:
            dynamics = dynamics_matrices(dyn)
    written = [sp.Matrix([entry for entry in matrix if dynamics_budget.entry_fits(entry)])
               for matrix in dynamics.values()]

    def tidy(matrix: sp.Matrix) -> sp.Matrix:
        return _tidy(matrix) if tidy_budget.fits(matrix) else matrix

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
    subscripts = shorthand_subscripts(robot, kin.q, _trig_angles(matrices, kin.q))
    short = LatexKinematicsPrinter(symbol_names, kin.q, subscripts, leading=masses,
                                   trailing=rates)
    prefix = f"derive:{robot.name}:"
    names = [latex_text(joint.name) for joint in robot.moving_joints]
    if not robot.convention.is_dh:  # URDF names are long
        names = [breakable(name) for name in names]
    legend = _legend(subscripts, plain, width)
    table = (_dh_table if robot.convention.is_dh else _joint_table)(robot, plain, kin.q, width)
    dynamics_context = (_dynamics_context(dyn, dynamics, plain, dynamics_budget, width)
                        if dyn else None)
    tables = [*table, *(dynamics_context["drives"] if dynamics_context else ())]
    return {
        "width": {"points": f"{width.points:g}", "name": width.name,
                  "options": width.documentclass_options, "geometry": width.geometry},
        "narrow": width.points < WIDTH_PRESETS["onecolumn"],
        "uses_tabularx": any("tabularx" in part["begin"] for part in tables),
        "title": latex_text(robot.title),
        "robot_name": latex_text(robot.name),
        "source": latex_text(robot.source.path).replace("/", r"/\allowbreak{}"),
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
        "symbol_clashes": _symbol_clashes(robot),
        "lengths": [f"{name} = {plain.doprint(value)}" for name, value in lengths.values()],
        "parameters": [
            f"{default_latex(p.name)} = {plain.doprint(p.value)}" for p in robot.parameters],
        "joint_symbols": _symbol_list([joint.latex for joint in robot.moving_joints], width),
        "joint_names": ", ".join(rf"\texttt{{{name}}}" for name in names),
        "generic_link": _generic_link(robot.convention, width) if robot.convention.is_dh else None,
        "has_floats": any(entry.atoms(sp.Float) for m in matrices for entry in m),
        "float_digits": FLOAT_DIGITS,
        "legend": legend,
        "max_operations": MAX_OPERATIONS,
        "legend_label": f"{prefix}legend",
        "label_prefix": prefix,
        "short_label_prefix": f"{prefix}short:",
        "dynamics": dynamics_context,
        "forms": {
            name: {**_form(kin, Layout(printer, budget, width), last, rate_of_jacobian),
                   "dynamics": _dynamics_form(dynamics, Layout(printer, budget, width), prefix,
                                              dynamics_budget) if dyn else None}
            for name, printer in (("plain", plain), ("shorthand", short))
        },
    }


def _symbol_list(symbols: Sequence[str], width: PageWidth) -> str:
    """``symbols`` separated by commas, for inline math; a list wider than half a line may
    break after each comma (TeX breaks inline math only after relations and operators)."""
    if latex_width(", ".join(symbols)) <= width.line / 2:
        return ", ".join(symbols)
    return r",\allowbreak ".join(symbols)


def _symbol_clashes(robot: Robot) -> list[str]:
    """Sentences for joint variables whose symbol reads as another row's DH parameter (the
    HSR's prismatic ``d_{1}`` of row 3, where row 1 has a d_i of its own)."""
    unit = latex_text(robot.length_unit)
    parameter = {"d": "d_{i}", "a": "a_{i}", r"\theta": r"\theta_{i}", r"\alpha": r"\alpha_{i}"}
    sentences = []
    for joint in robot.moving_joints:
        match = re.fullmatch(r"(d|a|\\theta|\\alpha)_\{?(\d+)\}?", joint.latex)
        if not robot.convention.is_dh or match is None or int(match.group(2)) == joint.index:
            continue
        letter, row = match.group(1), int(match.group(2))
        if not 1 <= row <= len(robot.joints):
            continue
        other = robot.joints[row - 1]
        value = {"d": other.d, "a": other.a}.get(letter)
        known = value is not None and value.is_Number
        row_value = f" (${_table_value(value)}$ {unit})" if known else ""
        sentences.append(
            f"${joint.latex}$ is the variable of row~{joint.index} "
            f"(\\texttt{{{latex_text(joint.name)}}}), not the ${parameter[letter]}$ of "
            f"row~{row}{row_value}")
    return sentences


def _with_length_symbols(
    kin: Kinematics,
) -> tuple[Kinematics, dict[sp.Symbol, tuple[str, sp.Expr]]]:
    """The kinematics of ``kin.robot`` with its constant DH lengths as symbols (the robot
    option ``latex_lengths = "symbols"``), and each symbol's LaTeX and value; the robot
    record itself keeps the numbers (the DH table prints them)."""
    robot = kin.robot
    lengths: dict[sp.Symbol, tuple[str, sp.Expr]] = {}
    joints = {joint.index: joint for joint in robot.joints}
    for name, joint in length_symbols(robot.convention, robot.joints):
        symbol = sp.Symbol(f"derive_length_{name[0]}{joint.index}", real=True)
        field = name[0]  # "a" or "d"
        lengths[symbol] = (name, getattr(joint, field))
        joints[joint.index] = dataclasses.replace(joints[joint.index], **{field: symbol})
    symbolic = derive_kinematics(dataclasses.replace(robot, joints=tuple(joints.values())))
    return dataclasses.replace(symbolic, robot=robot), lengths


def numbered_symbols(robot: Robot) -> Robot:
    """``robot`` with its joint variables written ``q_{1}`` … ``q_{n}`` when it is of the joint
    form and a moving joint's symbol is its name in ``\\mathrm`` (a URDF's
    ``shoulder_pan_joint``, too wide for a formula); otherwise ``robot`` itself."""
    moving = robot.moving_joints
    names = [f"q_{{{k}}}" for k in range(1, len(moving) + 1)]
    if (robot.convention.is_dh or not any(j.latex.startswith(r"\mathrm{") for j in moving)
            or {default_latex(p.name) for p in robot.parameters} & set(names)):
        return robot
    symbols = iter(names)
    return dataclasses.replace(robot, joints=tuple(
        dataclasses.replace(joint, latex=next(symbols)) if joint.is_moving else joint
        for joint in robot.joints))


def _legend(subscripts: Mapping[sp.Expr, str], plain: LatexKinematicsPrinter,
            width: PageWidth) -> dict[str, Any] | None:
    """The shorthand's legend as ``alignat`` rows: ``c_{…} = \\cos …, s_{…} = \\sin …`` side by
    side when the widest pair fits ``width``, else one per row; None without shorthand."""
    pairs = [(rf"c_{{{sub}}} &= \cos{_argument_text(plain, angle)}",
              rf"s_{{{sub}}} &= \sin{_argument_text(plain, angle)}")
             for angle, sub in subscripts.items()]
    if not pairs:
        return None
    widest = max(latex_width(cosine) + latex_width(sine) for cosine, sine in pairs) + 2.45
    if widest <= width.line:
        return {"columns": 2, "rows": [f"{cosine}, &\\qquad {sine}" for cosine, sine in pairs]}
    return {"columns": 1, "rows": [row for cosine, sine in pairs for row in (f"{cosine},", sine)]}


def _argument_text(printer: LatexKinematicsPrinter, angle: sp.Expr) -> str:
    return f" {printer.doprint(angle)}" if angle.is_Symbol else f"({printer.angle_text(angle)})"


def _tidy(matrix: sp.Matrix) -> sp.Matrix:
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


def _form(kin: Kinematics, layout: Layout, last: str, rate_of_jacobian: sp.Matrix
          ) -> dict[str, Any]:
    """All matrices of the write-up in one notation, laid out for the page; J̇
    (``rate_of_jacobian``, 6×DOF in q and q̇) only when every entry is within the budget."""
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
            displays = layout.frame_by_columns(name, frame, previous, _tidy(local), label,
                                               frame_definition(row))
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
        printer = layout.printer.with_symbols(frame_axes)
        axes += Layout(printer, layout.budget, layout.width)._entry_displays(list(combined.items()))
    jacobian = {"label": f"{prefix}J", "displays": layout.jacobian(kin.jacobian, f"{prefix}J")}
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


def _dh_table(
    robot: Robot, printer: LatexKinematicsPrinter, symbols: Sequence[sp.Symbol], width: PageWidth
) -> list[dict[str, Any]]:
    """The DH table, angles in the file's unit, variables as symbols: one table, or (too wide
    for ``width``) the joints and the DH parameters as separate tables."""
    degrees = robot.angle_unit is AngleUnit.DEG
    angle_unit = "deg" if degrees else "rad"
    unit = latex_text(robot.length_unit)
    variable = dict(zip((j.name for j in robot.moving_joints), symbols, strict=True))

    def angle(value: sp.Expr) -> sp.Expr:
        return value * 180 / sp.pi if degrees else value

    def cell(value: sp.Expr) -> str:
        return f"${printer.doprint(value)}$"

    def theta(joint: Joint) -> sp.Expr:
        if joint.type is JointType.REVOLUTE:
            return variable[joint.name] + angle(joint.offset)
        return angle(joint.theta)

    def d(joint: Joint) -> sp.Expr:
        return variable[joint.name] + joint.offset if joint.type is JointType.PRISMATIC else joint.d

    joints = robot.joints
    column = {
        r"$\theta_i$": (f"({angle_unit})", [cell(theta(joint)) for joint in joints]),
        "$d_i$": (f"({unit})", [cell(d(joint)) for joint in joints]),
        "$a_i$": (f"({unit})", [cell(joint.a) for joint in joints]),
        r"$\alpha_i$": (f"({angle_unit})", [cell(angle(joint.alpha)) for joint in joints]),
    }
    if robot.convention is Convention.STANDARD:
        names = [r"$\theta_i$", "$d_i$", "$a_i$", r"$\alpha_i$"]
        headers = names
    else:
        names = [r"$\alpha_i$", "$a_i$", r"$\theta_i$", "$d_i$"]
        headers = [r"$\alpha_{i-1}$", "$a_{i-1}$", r"$\theta_i$", "$d_i$"]
    index = ("$i$", "", "r", [str(joint.index) for joint in joints])
    groups = [
        [("joint", "", "l", [rf"\texttt{{{latex_text(joint.name)}}}" for joint in joints]),
         ("type", "", "l", [joint.type.value for joint in joints])],
        [(header, column[name][0], "c", column[name][1])
         for header, name in zip(headers, names, strict=True)],
    ]
    if any(joint.limits for joint in joints):
        groups.append([("limits", f"({angle_unit}, {unit})", "c",
                        [_limits_cell(joint, printer, degrees) for joint in joints])])
    return [_tabular(columns, width) for columns in _table_parts(index, groups, width)]


def _table_parts(index: TableColumn, groups: Sequence[Sequence[TableColumn]],
                 width: PageWidth) -> list[list[TableColumn]]:
    """The column ``groups`` as one table after the ``index`` column, or, when that is wider
    than ``width``, as several, each starting with ``index`` and holding as many whole
    groups as fit."""
    parts: list[list[TableColumn]] = [[index]]
    for group in groups:
        if len(parts[-1]) > 1 and _joint_table_width([*parts[-1], *group]) > width.text:
            parts.append([index])
        parts[-1].extend(group)
    return parts


def _joint_table(
    robot: Robot, printer: LatexKinematicsPrinter, symbols: Sequence[sp.Symbol], width: PageWidth
) -> list[dict[str, Any]]:
    """The joint-form table: type, origin, axis, motion (variable plus offset) and limits of
    each row, angles in the file's unit; as two tables (joints, then origins and axes) when
    one is too wide for the page."""
    degrees = robot.angle_unit is AngleUnit.DEG
    angle_unit = "deg" if degrees else "rad"
    unit = latex_text(robot.length_unit)
    variable = dict(zip((j.name for j in robot.moving_joints), symbols, strict=True))

    def angle(value: sp.Expr) -> sp.Expr:
        if degrees:
            value = value * 180 / sp.pi
            if value.is_number and not value.is_Rational:
                value = value.evalf(FLOAT_PRECISION)
        return _table_value(value)

    def triple(values: Iterable[sp.Expr]) -> str:
        return "$(" + ", ".join(printer.doprint(value) for value in values) + ")$"

    def motion(joint: Joint) -> str:
        if not joint.is_moving:
            return "--"
        offset = angle(joint.offset) if joint.type is JointType.REVOLUTE else joint.offset
        return f"${printer.doprint(variable[joint.name] + _table_value(offset))}$"

    joints = robot.joints
    index = ("$i$", "", "r", [str(joint.index) for joint in joints])
    described = [
        ("joint", "", "l", [rf"\texttt{{{latex_text(joint.name)}}}" for joint in joints]),
        ("type", "", "l", [joint.type.value for joint in joints]),
        ("motion", f"({angle_unit}, {unit})", "c", [motion(joint) for joint in joints]),
    ]
    if any(joint.limits for joint in joints):
        described.append(("limits", f"({angle_unit}, {unit})", "c",
                          [_limits_cell(joint, printer, degrees) for joint in joints]))
    placed = [
        ("origin $xyz$", f"({unit})", "c",
         [triple(_table_value(value) for value in joint.origin.xyz) for joint in joints]),
        ("origin $rpy$", f"({angle_unit})", "c",
         [triple(angle(value) for value in joint.origin.rpy) for joint in joints]),
        ("axis $u$", "", "c",
         [triple(joint.axis) if joint.is_moving else "--" for joint in joints]),
    ]
    whole = [index, *described[:2], *placed, *described[2:]]
    parts = ([whole] if _joint_table_width(whole) <= width.text
             else [[index, *described], [index, *placed]])
    return [_tabular(columns, width) for columns in parts]


def _joint_table_width(columns: Sequence[TableColumn]) -> float:
    """Estimated width in em (10 pt) of columns set in \\small with 3 pt between them."""
    return sum(0.9 * max(_cell_width(cell) for cell in (header, unit, *cells)) + 0.6
               for header, unit, _, cells in columns)


def _tabular(columns: Sequence[TableColumn], width: PageWidth) -> dict[str, Any]:
    """A table of (header, unit, alignment, cells) columns; when it is too wide, a
    ``tabularx`` whose joint names take the width the other columns leave, broken after
    their underscores."""
    headers, units, alignments, cells = zip(*columns, strict=True)
    spec = "".join(alignments)
    begin, end = rf"\begin{{tabular}}{{{spec}}}", r"\end{tabular}"
    if "joint" in headers and _joint_table_width(columns) > width.text:
        name = headers.index("joint")
        spec = spec[:name] + r">{\raggedright\arraybackslash}X" + spec[name + 1:]
        begin, end = rf"\begin{{tabularx}}{{\linewidth}}{{{spec}}}", r"\end{tabularx}"
        cells = (*cells[:name], [breakable(cell) for cell in cells[name]], *cells[name + 1:])
    return {"begin": begin, "end": end, "header": " & ".join(headers),
            "units": " & ".join(units), "rows": [" & ".join(row) for row in zip(*cells)]}


def breakable(text: str) -> str:
    """LaTeX text (a joint name) that may break after each underscore."""
    return text.replace(r"\_", r"\_\allowbreak{}")


def _limits_cell(joint: Joint, printer: LatexKinematicsPrinter, degrees: bool) -> str:
    """``[low, high]`` in the file's unit; radian limits that are ``k·π/n`` (n ≤ 12) print so."""
    if joint.limits is None:
        return "--"
    revolute = joint.type is JointType.REVOLUTE
    values = []
    for value in joint.limits:
        if revolute and degrees:
            values.append(sp.Float(value * 180 / float(sp.pi)))
            continue
        turns = sp.Rational(value / float(sp.pi)).limit_denominator(12)
        exact = revolute and turns != 0 and abs(float(turns * sp.pi) - value) < 1e-12
        values.append(turns * sp.pi if exact else sp.Float(value))
    low, high = (printer.doprint(value) for value in values)
    return f"$[{low}, {high}]$"


def _generic_link(convention: Convention, width: PageWidth) -> dict[str, Any]:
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
    if latex_width("A_{i}") + 1.34 + _bmatrix_width(rows) <= width.line:
        return {"body": _bmatrix(rows), "shorthand": False}
    printer = LatexKinematicsPrinter(names, order, {theta: names[theta], alpha: names[alpha]})
    return {"body": _bmatrix(Layout(printer, OperationBudget()).entries(matrix)),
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
