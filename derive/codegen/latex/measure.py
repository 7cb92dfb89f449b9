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


# pdflatex is not needed to generate, so widths are estimated, calibrated against pdflatex
# (erring wide): em per token of 10 pt Computer Modern.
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
