"""The specification of one generated function, independent of the target (SymForce's "spec").

A :class:`Routine` is a name, ordered arguments (each a vector of symbols), outputs (arrays
of expressions, row-major) and the words of its docstring; a :class:`PreparedRoutine` is
what :func:`derive.codegen.routine.prepare_recorded` (or ``prepare``) makes of it for
the printers.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
from sympy.printing.printer import Printer

from derive.codegen.program import EntryText, PrintedRoutine, Program


@dataclass(frozen=True)
class Argument:
    """A vector input: its name in generated code and its symbols, in order."""

    name: str
    symbols: tuple[sp.Symbol, ...]
    description: str


@dataclass(frozen=True)
class Output:
    """An array output: name, shape and row-major entries."""

    name: str
    shape: tuple[int, ...]
    entries: tuple[sp.Expr, ...]
    description: str


@dataclass(frozen=True)
class Routine:
    """One generated function: ordered arguments, outputs and its documentation.

    ``definitions`` are intermediate symbols the outputs are written in (symbol, expression
    in the arguments and earlier symbols), as the dynamics recursions and the recursive form
    of a long chain's kinematics produce them; a routine without them has its outputs in
    closed form.
    """

    name: str
    summary: str
    arguments: tuple[Argument, ...]
    outputs: tuple[Output, ...]
    definitions: tuple[tuple[sp.Symbol, sp.Expr], ...] = ()


@dataclass(frozen=True)
class PreparedRoutine:
    """A routine after numeric substitution and common terms; what printers consume.

    Either SymPy expressions — ``intermediates`` (symbol, expression) in evaluation order and
    ``outputs`` whose entries are written in the arguments and those symbols — or, for a
    routine of recorded definitions, a ``program`` (:mod:`derive.codegen.program`), with
    ``outputs`` giving only names, shapes and descriptions. :meth:`printed` writes either.
    """

    routine: Routine
    intermediates: tuple[tuple[sp.Symbol, sp.Expr], ...]
    outputs: tuple[Output, ...]
    program: Program | None = None

    def printed(self, printer: Printer) -> PrintedRoutine:
        """The statements and entries as ``printer`` writes them."""
        if self.program is not None:
            return self.program.printed(printer)
        return PrintedRoutine(
            statements=tuple((printer.doprint(symbol), printer.doprint(expression))
                             for symbol, expression in self.intermediates),
            entries=tuple(
                tuple(EntryText(printer.doprint(entry), float(entry) if entry.is_number else None)
                      for entry in output.entries)
                for output in self.outputs),
            inputs=self.used_symbols,
        )

    @property
    def used_symbols(self) -> frozenset[sp.Symbol]:
        """Argument symbols that appear in the computation."""
        if self.program is not None:
            return self.program.input_symbols()
        used: set[sp.Symbol] = set()
        for _, expression in self.intermediates:
            used |= expression.free_symbols
        for output in self.outputs:
            for entry in output.entries:
                used |= entry.free_symbols
        return frozenset(used)
