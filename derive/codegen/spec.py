"""The specification of one generated function, independent of the target (SymForce's "spec").

A :class:`Routine` is a name, ordered arguments (each a vector of symbols), outputs (arrays
of expressions, row-major) and the words of its docstring; a :class:`PreparedRoutine` is
what :func:`derive.codegen.routine.prepare` makes of it for the printers.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp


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
    """A routine after numeric substitution and CSE; what printers consume.

    ``intermediates`` are (symbol, expression) in evaluation order; ``outputs`` hold entries
    written in terms of the arguments and the intermediate symbols.
    """

    routine: Routine
    intermediates: tuple[tuple[sp.Symbol, sp.Expr], ...]
    outputs: tuple[Output, ...]

    @property
    def used_symbols(self) -> frozenset[sp.Symbol]:
        """Argument symbols that appear in the computation."""
        used: set[sp.Symbol] = set()
        for _, expression in self.intermediates:
            used |= expression.free_symbols
        for output in self.outputs:
            for entry in output.entries:
                used |= entry.free_symbols
        return frozenset(used)
