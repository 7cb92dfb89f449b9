"""Widths: the column laid out for (``--latex-width``), the estimated width of LaTeX math."""

from __future__ import annotations

import dataclasses
import re

# Text widths (pt) of the layouts papers use: the article class's text and two-column
# column (10 pt, a4paper), and IEEEtran's column.
WIDTH_PRESETS = {"onecolumn": 345.0, "twocolumn": 221.0, "ieee": 252.0}
DEFAULT_WIDTH = "onecolumn"
MIN_WIDTH, MAX_WIDTH = 180.0, 540.0  # pt: a 4x4 matrix of short entries; an A4 page
TWO_COLUMN_MAX_WIDTH = 265.0  # pt: derivation.tex of a narrower width is set in two columns
TWO_COLUMN_SEPARATION = 12.0  # pt, IEEEtran's \columnsep
ESTIMATE_ERROR = 0.04  # relative error of latex_width on long formulas (pdflatex, ±4 %)
LINE_MARGIN = 0.6  # em: what a line leaves free of the estimate
TAG_WIDTH = 1.8  # em: an equation number "(12)" (16.7 pt) and amsmath's \mintagsep


@dataclasses.dataclass(frozen=True)
class PageWidth:
    """The column width the write-up is laid out for, and its widths in em (10 pt).

    ``line`` is the text less the error of the estimate :func:`latex_width` (within 5 %,
    measured with pdflatex against every cell and entry of the built-in robots' write-ups),
    ``display`` a line that also leaves room for an equation number such as ``(12)`` and
    amsmath's least space before it.
    """

    points: float
    name: str  # a preset name or the width as given in pt ("300")

    @property
    def text(self) -> float:
        return self.points / 10

    @property
    def display(self) -> float:
        return self.line - TAG_WIDTH

    @property
    def line(self) -> float:
        return (1 - ESTIMATE_ERROR) * self.text - LINE_MARGIN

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


# pdflatex is not needed to generate, so widths are estimated, calibrated against pdflatex
# (\sbox of every cell and entry of the built-ins' write-ups: median 1.02, within 0.95 to
# 1.06 on formulas wider than 40 pt): em per token of 10 pt Computer Modern.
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


_UNARY = 0.78  # em of a leading sign: the sign alone
_BEFORE_UNARY = {None, "(", "[", "=", "&", ",", r"\left", r"\bigl", r"\Bigl", r"\quad", r"\qquad"}
_SCRIPT_DIGIT = 0.57  # em (of the script size) of a digit in a sub- or superscript (cmr7)


def latex_width(text: str) -> float:
    """Estimated width in em of inline math ``text`` in 10 pt Computer Modern (generous)."""
    width, _ = _measure(_TOKEN.findall(text), 0, 1.0)
    return width


def _measure(tokens: list[str], position: int, scale: float) -> tuple[float, int]:
    """Width of tokens from ``position`` up to the closing brace of this group."""
    width = 0.0
    previous = None  # the last token of this group that is not a space
    while position < len(tokens):
        token = tokens[position]
        position += 1
        if token == "}":
            break
        if token in ("+", "-") and previous in _BEFORE_UNARY:
            part = _UNARY * scale  # TeX sets a sign without the spaces of a binary operator
        elif token == "{":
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
            part = (0.5 if scale == 1.0 else _SCRIPT_DIGIT) * scale
        else:
            part = _CHAR_WIDTH.get(token, 0.8 if token.isupper() else 0.55) * scale
        width += part
        if not token.isspace():
            previous = "{}" if token == "{" else token
    return width, position


def _argument(tokens: list[str], position: int, scale: float) -> tuple[float, int]:
    """Width of one macro argument: a braced group or a single token."""
    if position < len(tokens) and tokens[position] == "{":
        return _measure(tokens, position + 1, scale)
    return _measure(tokens[position : position + 1], 0, scale)[0], position + 1
