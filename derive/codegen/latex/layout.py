"""Page layout: named matrices as displays that fit the column, entries broken between terms."""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import sympy as sp
from sympy.printing.precedence import PRECEDENCE

from derive.codegen.latex.measure import PageWidth, latex_width, page_width
from derive.codegen.latex.printer import LatexKinematicsPrinter
from derive.symbolic.kinematics import operation_count

MAX_OPERATIONS = 40  # an entry of a frame, axis or Jacobian longer than this is not expanded
EQUALS = 1.34  # em of `` = `` between a name and its value
BRACKETS = 1.3  # em of a bmatrix's brackets (pdflatex: 13 pt)
UNBROKEN_LINES = 24  # an equation of more lines than this (taller than a column can hold)
BREAK_LINES = 6  # may break across pages after every 6th line
DISPLAY_MAX_LINES = 400  # lines of one align environment (TeX's memory holds it twice)


def display(environment: str, body: str) -> dict[str, str]:
    """One display of the templates: ``\\begin{environment} body \\end{environment}``."""
    return {"environment": environment, "body": body}


def bmatrix(rows: Sequence[Sequence[str]]) -> str:
    """A ``bmatrix`` of LaTeX cells, rows × columns."""
    return r"\begin{bmatrix} " + r" \\ ".join(" & ".join(row) for row in rows) + r" \end{bmatrix}"


def bmatrix_width(rows: Sequence[Sequence[str]]) -> float:
    """Estimated width in em of :func:`bmatrix` of ``rows``."""
    columns = range(len(rows[0]))
    return (sum(max(latex_width(row[c]) for row in rows) for c in columns) + len(rows[0]) - 1
            + BRACKETS)


def equation_width(name: str, rows: Sequence[Sequence[str]]) -> float:
    """Estimated width in em of ``name = `` :func:`bmatrix` of ``rows``."""
    return latex_width(name) + EQUALS + bmatrix_width(rows)


def pieces(printer: LatexKinematicsPrinter, expr: sp.Expr, width: float) -> list[str]:
    """LaTeX of ``expr`` (as ``printer`` writes it) cut where a line may break: before a term
    of a sum and, in a product wider than ``width`` (em), inside and between its sums in
    ``\\bigl( … \\bigr)``."""
    text = printer.doprint(expr)
    if latex_width(text) <= width:
        return [text]
    if expr.is_Add:
        return _term_pieces(printer, expr, width)
    expr = printer.sign_normalised(expr)
    if expr.is_Mul and printer.negative(expr):
        part = pieces(printer, -expr, width)
        return ["- " + part[0], *part[1:]]
    sums = [factor for factor in expr.args if factor.is_Add] if expr.is_Mul else []
    if not sums:
        return [text]
    others = [factor for factor in expr.args if not factor.is_Add]
    tail = sp.Mul(*(f for f in others
                   if f.free_symbols and f.free_symbols <= printer.trailing.keys()))
    others = sp.Mul(*others) / tail
    head = {1: "", -1: "- "}.get(others)
    if head is None:
        head = printer.parenthesize(others, PRECEDENCE["Mul"], strict=True) + " "
    result = []
    for factor in sums:  # a sum too wide beside the other factors is cut between terms
        part = _term_pieces(printer, factor, width - 1.0)
        part[0] = r"\bigl(" + part[0]
        part[-1] += r"\bigr)"
        result += part
    result[0] = head + result[0]
    if tail != 1:
        result[-1] += " " + printer.doprint(tail)
    return result


def _term_pieces(printer: LatexKinematicsPrinter, expr: sp.Add, width: float) -> list[str]:
    """Pieces of a sum: one or more per term, each after its sign."""
    result: list[str] = []
    for position, term in enumerate(printer.ordered_terms(expr)):
        sign = ""
        if position:
            sign = " + "
            if printer.negative(term):
                sign, term = " - ", -term
        part = pieces(printer, term, width)
        result += [sign + part[0], *part[1:]]
    return result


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
    """Typesets named matrices as displays that fit the page; one printer, one form.

    A matrix that fits is one display; otherwise it is written by its columns or blocks
    (``[R p; 0 1]``), then entry by entry (zero entries named in a line of text), an entry
    too wide for a line broken between terms. Pages and columns break only between entries:
    ``\\*`` within one, ``\\displaybreak[0]`` between two. The first display of each matrix
    carries its ``\\label``.
    """

    def __init__(self, printer: LatexKinematicsPrinter, budget: OperationBudget,
                 width: PageWidth | None = None) -> None:
        self.printer = printer
        self.budget = budget
        self.width = width or page_width()
        self.printed: dict[tuple[sp.Expr, ...], str] = {}  # vectors written out, by value
        self.stated: set[str] = set()  # names of the vectors written out or equated

    def with_symbols(self, names: Mapping[sp.Symbol, str]) -> Layout:
        """A layout of this budget and width whose printer also names ``names`` (vectors
        such as ``x_{6}``: :meth:`LatexKinematicsPrinter.with_symbols`)."""
        return Layout(self.printer.with_symbols(names), self.budget, self.width)

    def entries(self, matrix: sp.Matrix) -> list[list[str]]:
        """The printed cells of ``matrix``, rows × columns."""
        return [[self.printer.doprint(matrix[r, c]) for c in range(matrix.cols)]
                for r in range(matrix.rows)]

    def matrix(
        self,
        name: str,
        matrix: sp.Matrix,
        label: str,
        columns: Sequence[str] = (),
        constant_rows: int = 0,
        blocks: tuple[str, str] | None = None,
    ) -> list[dict[str, str]]:
        """Displays of ``name = matrix``; the first is numbered and carries ``label``.

        Args:
            name: LaTeX of the matrix's symbol.
            matrix: the SymPy matrix.
            label: its ``\\label``.
            columns: LaTeX names of its columns; when the whole matrix is too wide it is
                written as a row of these names, then column by column.
            constant_rows: trailing rows that stay in that first display ([0 0 0 1]).
            blocks: names of the rotation and translation of a 4×4 transform too wide
                for the line: ``name = [R p; 0 1]``, then R and p.
        """
        rows = self.entries(matrix)
        if equation_width(name, rows) <= self.width.display:
            return [display("equation", f"{name} = {bmatrix(rows)}\n\\label{{{label}}}")]
        if blocks is not None:
            rotation, translation = blocks
            first = f"{name} = {bmatrix([[rotation, translation], ['0', '1']])}"
            return [display("equation", f"{first}\n\\label{{{label}}}"),
                    *self.blocks([(rotation, matrix[:3, :3]), (translation, matrix[:3, 3])])]
        if not columns:
            return self.scalars(named_entries(name, matrix, range(matrix.cols)), label)
        top = matrix.rows - constant_rows
        skeleton = [list(columns), *rows[top:]]
        displays = [display("equation", f"{name} = {bmatrix(skeleton)}\n\\label{{{label}}}")]
        # Entries of a too wide column are named after the matrix when it is one letter (J_{21}).
        owner = name if re.fullmatch(r"[A-Za-z]", name) else None
        named = [
            (column_name, matrix[:top, column],
             named_entries(owner, matrix[:top, :], [column]) if owner else None)
            for column, column_name in enumerate(columns)
        ]
        return displays + self.vectors(named)

    def blocks(self, named: Sequence[tuple[str, sp.Matrix]]) -> list[dict[str, str]]:
        """``name = block`` side by side as they fit; a block too wide, entry by entry."""
        displays: list[dict[str, str]] = []
        texts: list[tuple[str, float]] = []
        for name, block in named:
            rows = self.entries(block)
            width = equation_width(name, rows)
            if width <= self.width.line:
                texts.append((f"{name} = {bmatrix(rows)}", width))
                continue
            displays += gathered(texts, self.width.line)
            texts = []
            displays += self.scalars(named_entries(name, block, range(block.cols)))
        return displays + gathered(texts, self.width.line)

    def vectors(
        self,
        named: Sequence[tuple[str, sp.Matrix, list[tuple[str, sp.Expr]] | None]],
        definition: str | None = None,
    ) -> list[dict[str, str]]:
        """Column vectors ``name = v``, packed side by side; a too wide one entry by entry; one
        equal to a vector written out before as ``name = ``that vector's name (``o_{5} = o_{4}``),
        or not at all when it is that vector.

        Each item is (name, vector, named entries or None for ``(name)_{r}``). With a
        ``definition`` (text saying where the vectors come from), vectors with an entry
        longer than ``MAX_OPERATIONS`` are not written out: a line of text names them.
        """
        displays: list[dict[str, str]] = []
        texts: list[tuple[str, float]] = []
        long = [name for name, vector, _ in named if not self.budget.fits(vector)]
        if definition is not None and long:
            displays.append(text_note(f"{math_list(long)}: {definition}."))
            named = [item for item in named if self.budget.fits(item[1])]
        for name, vector, entries in named:
            if name in self.stated:
                continue  # already written out or equated (a column of H_0^i)
            self.stated.add(name)
            seen = self.printed.setdefault(tuple(vector), name)
            if seen != name:  # written out before under another name: o_{5} = o_{4}
                texts.append((f"{name} = {seen}", latex_width(name) + EQUALS + latex_width(seen)))
                continue
            rows = self.entries(vector)
            width = equation_width(name, rows)
            if width <= self.width.line:
                texts.append((f"{name} = {bmatrix(rows)}", width))
                continue
            displays += gathered(texts, self.width.line)
            texts = []
            displays += self.scalars(entries or named_entries(name, vector, [0]))
        return displays + gathered(texts, self.width.line)

    def scalars(self, entries: Sequence[tuple[str, sp.Expr]],
                label: str | None = None) -> list[dict[str, str]]:
        """The non-zero ``entries`` as equations (:meth:`entry_displays`), the zero ones
        named in a line of text."""
        written = [(name, entry) for name, entry in entries if entry != 0]
        zeros = [name for name, entry in entries if entry == 0]
        displays = self.entry_displays(written, label) if written else []
        return displays + ([zero_note(zeros)] if zeros else [])

    def entry_displays(
        self, entries: Sequence[tuple[str, sp.Expr]], label: str | None = None
    ) -> list[dict[str, str]]:
        """Equations ``name = entry``, broken between terms; with a ``label``, numbered once.
        A column or page may break between two entries, never within one (``\\*``) unless it
        is longer than ``UNBROKEN_LINES`` lines (then after every ``BREAK_LINES``-th); the
        equations fill as many displays as ``DISPLAY_MAX_LINES`` needs."""
        rows = [self._broken(name, expr, label is not None and n == 0)
                for n, (name, expr) in enumerate(entries)]
        if label is not None:
            rows = [[line + (f" \\label{{{label}}}" if (n, i) == (0, 0) else " \\notag")
                     for i, line in enumerate(lines)] for n, lines in enumerate(rows)]
        groups: list[list[list[str]]] = [[]]
        for lines in rows:
            if groups[-1] and sum(map(len, groups[-1])) + len(lines) > DISPLAY_MAX_LINES:
                groups.append([])
            groups[-1].append(lines)
        return [display("align*" if label is None else "align",
                        " \\displaybreak[0] \\\\\n".join(map(_joined, group)))
                for group in groups]

    def _broken(self, left: str, expr: sp.Expr, numbered: bool = False) -> list[str]:
        """Rows ``left &= …`` then ``&\\quad {}+ …``, each within the line width (the first
        leaving room for its equation number when ``numbered``)."""
        first = ((self.width.display if numbered else self.width.line)
                 - latex_width(left) - EQUALS)
        later = self.width.line - latex_width(left) - EQUALS - 1.0
        lines: list[list[str]] = [[]]
        used = 0.0
        for piece in pieces(self.printer, expr, min(first, later)):
            width = latex_width(piece)
            if lines[-1] and used + width > (first if len(lines) == 1 else later):
                lines.append([])
                used = 0.0
                piece = "{}" + piece.lstrip()
            lines[-1].append(piece)
            used += width
        return [f"{left} &= {''.join(lines[0])}",
                *(f"&\\quad {''.join(line)}" for line in lines[1:])]


def _joined(lines: Sequence[str]) -> str:
    """The lines of one equation, kept together (``\\*``) unless there are more than
    ``UNBROKEN_LINES``: then a page break is allowed after every ``BREAK_LINES``-th."""
    breakable = len(lines) > UNBROKEN_LINES
    return "".join(line + ("" if n == len(lines) - 1 else " \\\\\n"
                           if breakable and (n + 1) % BREAK_LINES == 0 else " \\\\*\n")
                   for n, line in enumerate(lines))


def quantity(layout: Layout, name: str, matrix: sp.Matrix, label: str, *,
             budget: OperationBudget, symmetric: bool = False) -> dict[str, Any]:
    """Displays of ``name = matrix`` whose entries are within ``budget``, each written out.

    One display when the whole matrix fits a line; otherwise its non-zero entries (the
    upper triangle when ``symmetric``) one by one, then lines of text naming the zero
    entries and those not written out. The first display is numbered and carries
    ``label``; when no entry is written out, that display is the matrix of the entries'
    names (``g = [0, g_{2}, …]^T``). Returns the displays and whether the entries are
    listed one by one.
    """
    if budget.fits(matrix):
        rows = layout.entries(matrix)
        if equation_width(name, rows) <= layout.width.display:
            return {"listed": False, "displays": [
                display("equation", f"{name} = {bmatrix(rows)}\n\\label{{{label}}}")]}
    cells = [(r, c) for r in range(matrix.rows) for c in range(matrix.cols)
             if not symmetric or c >= r]
    positions = ((r, c) for c in range(matrix.cols) for r in range(matrix.rows))
    names = {position: entry_name for position, (entry_name, _) in
             zip(positions, named_entries(name, matrix, range(matrix.cols)), strict=True)}
    written = [(names[cell], matrix[cell]) for cell in cells
               if matrix[cell] != 0 and budget.entry_fits(matrix[cell])]
    zeros = [names[cell] for cell in cells if matrix[cell] == 0]
    long = [names[cell] for cell in cells if not budget.entry_fits(matrix[cell])]
    displays = layout.entry_displays(written, label) if written else [
        display("equation", f"{name} = {_name_matrix(matrix, names)}\n\\label{{{label}}}")]
    if zeros:
        displays.append(zero_note(zeros))
    if long:
        displays.append(text_note(f"Not written out (over {budget.limit} operations): "
                                  f"{math_list(long)}."))
    return {"listed": True, "displays": displays}


def _name_matrix(matrix: sp.Matrix, names: Mapping[tuple[int, int], str]) -> str:
    """The matrix of entry names, zeros as 0: ``[0 & g_{2} & … ]^T`` for a column, ``[M_{jk}]``
    for a square matrix."""
    if matrix.cols == 1:
        cells = ["0" if matrix[r, 0] == 0 else names[r, 0] for r in range(matrix.rows)]
        if len(cells) > 4:
            cells = [*cells[:2], r"\cdots", cells[-1]]
        return bmatrix([cells]) + r"^{\mathsf{T}}"
    letter = names[0, 0].split("_")[0]
    return rf"\bigl[{letter}_{{jk}}\bigr]_{{j,k=1}}^{{{matrix.rows}}}"


def text_note(text: str) -> dict[str, str]:
    """A line of text between the displays (a note, never a numbered equation)."""
    return display("text", text)


def zero_note(names: Sequence[str]) -> dict[str, str]:
    """Text naming zero entries: ``Zero: $J_{31}$, $J_{32}$.``"""
    return text_note(f"Zero: {math_list(names)}.")


def math_list(names: Sequence[str]) -> str:
    """``$a$, $b$, $c$``: names as inline math, a line may break after each comma."""
    return ", ".join(f"${name}$" for name in names)


def named_entries(name: str, matrix: sp.Matrix,
                  columns: Iterable[int]) -> list[tuple[str, sp.Expr]]:
    """(LaTeX name, entry) of some columns: ``J_{21}``, ``(o_{3})_{2}``, ``(H_{0}^{2})_{21}``."""
    comma = "," if max(matrix.shape) > 9 else ""
    result = []
    for column in columns:
        for row in range(matrix.rows):
            index = f"{row + 1}" if matrix.cols == 1 else f"{row + 1}{comma}{column + 1}"
            owner = name if re.fullmatch(r"[A-Za-z]", name) else rf"\bigl({name}\bigr)"
            result.append((f"{owner}_{{{index}}}", matrix[row, column]))
    return result


def gathered(texts: Sequence[tuple[str, float]], width: float) -> list[dict[str, str]]:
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
    return [display("gather*", body)]
