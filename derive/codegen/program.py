"""A light program for the recorded routines: hash-consed nodes instead of SymPy expressions.

The dynamics recursions and a long chain's recursive kinematics give their routines as
thousands of small definitions. Preparing them in SymPy — substituting parameter values,
folding constants, sharing terms with ``sp.cse`` and printing — rebuilds every expression,
and each new SymPy sum or product costs a trip through its assumptions system: minutes for a
16-joint chain with inertial data, for a few thousand definitions. :func:`program_of` reads
the definitions once into a :class:`Program`, whose nodes are plain tuples interned in a
dict, so identical subtrees are one node (what ``tree_cse`` finds) and constants fold as
they are built; :meth:`Program.printed` writes the statements with a target's SymPy printer
for names, numbers and function calls only.

A node is ``("c", value)`` (a float), ``("x", symbol)`` (an input), ``("+", ids…)``,
``("*", ids…)``, ``("^", base, exponent)`` or ``("f", function, ids…)`` (a SymPy function
class such as ``sp.sin``); a node's id is its position, so children come before parents and
the id order is an evaluation order. Printing names a node ``_t0, _t1, …`` when two or more
nodes or entries use it (or its inlined text would nest deeper than
``MAX_INLINE_DEPTH``) and writes it into its one user otherwise, as the SymPy path does.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import sympy as sp
from sympy.printing.printer import Printer

from derive.symbolic import budget
from derive.symbolic.kinematics import FLOAT_DIGITS

Node = tuple
CHECK_EVERY = 500  # definitions read, or nodes printed, between two budget checks
MAX_INLINE_DEPTH = 12  # nested operations written into one statement at most


class UnsupportedExpression(Exception):
    """A kind of expression the recursions do not write (a bug, not a robot file's fault)."""


class DivisionByZero(Exception):
    """A definition divides by a constant zero for the substituted values."""


class EntryText(NamedTuple):
    """One output entry as printed: its text and, for a constant entry, its value."""

    text: str
    constant: float | None


@dataclass(frozen=True)
class PrintedRoutine:
    """A prepared routine as one printer writes it.

    ``statements`` are (name, expression) texts in evaluation order; ``entries`` hold per
    output its entries, row-major; ``inputs`` are the argument symbols the computation reads.
    """

    statements: tuple[tuple[str, str], ...]
    entries: tuple[tuple[EntryText, ...], ...]
    inputs: frozenset[sp.Symbol]


class Program:
    """Interned nodes and the outputs' entries (node ids, per output)."""

    def __init__(self) -> None:
        self.nodes: list[Node] = []
        self._ids: dict[Node, int] = {}
        self.outputs: list[tuple[int, ...]] = []

    # --- building, with constant folding -----------------------------------------------
    def _intern(self, node: Node) -> int:
        found = self._ids.get(node)
        if found is None:
            found = self._ids[node] = len(self.nodes)
            self.nodes.append(node)
        return found

    def constant(self, value: float) -> int:
        """The node of a float (``-0.0`` is ``0.0``)."""
        return self._intern(("c", float(value) + 0.0))

    def value(self, node: int) -> float | None:
        """The value of a constant node, None for any other."""
        entry = self.nodes[node]
        return entry[1] if entry[0] == "c" else None

    def symbol(self, symbol: sp.Symbol) -> int:
        """The node of an input symbol."""
        return self._intern(("x", symbol))

    def add(self, terms: Iterable[int]) -> int:
        """Σ terms: constants summed into one last term, zeros dropped."""
        kept, total = [], 0.0
        for term in terms:
            number = self.value(term)
            if number is None:
                kept.append(term)
            else:
                total += number
        if total != 0.0:
            kept.append(self.constant(total))
        if not kept:
            return self.constant(0.0)
        return kept[0] if len(kept) == 1 else self._intern(("+", *kept))

    def mul(self, factors: Iterable[int]) -> int:
        """Π factors: constants multiplied into one first factor, ones dropped, 0 if any is 0."""
        kept, coefficient = [], 1.0
        for factor in factors:
            number = self.value(factor)
            if number is None:
                kept.append(factor)
            else:
                coefficient *= number
        if coefficient == 0.0 or not kept:
            return self.constant(coefficient)
        product = kept[0] if len(kept) == 1 else self._intern(("*", *kept))
        if coefficient == 1.0:
            return product
        # c·(x·y) with x·y a node of its own, shared with every other multiple of x·y
        return self._intern(("*", self.constant(coefficient), product))

    def power(self, base: int, exponent: int) -> int:
        """base ** exponent: folded for constants; x**1 is x, x**0 is 1."""
        base_value, exponent_value = self.value(base), self.value(exponent)
        if exponent_value == 1.0:
            return base
        if exponent_value == 0.0:
            return self.constant(1.0)
        if base_value is not None and exponent_value is not None:
            if base_value == 0.0 and exponent_value < 0:
                raise DivisionByZero
            result = base_value**exponent_value
            if isinstance(result, complex):
                raise UnsupportedExpression(f"({base_value!r})**{exponent_value!r} is not real")
            return self.constant(result)
        return self._intern(("^", base, exponent))

    def call(self, function: type[sp.Function], arguments: Sequence[int]) -> int:
        """function(arguments): evaluated by SymPy when every argument is constant."""
        values = [self.value(argument) for argument in arguments]
        if all(value is not None for value in values):
            result = function(*(sp.Float(value, FLOAT_DIGITS) for value in values))
            return self.constant(float(result.evalf(FLOAT_DIGITS)))
        return self._intern(("f", function, *arguments))

    # --- printing ------------------------------------------------------------------------
    def printed(self, printer: Printer) -> PrintedRoutine:
        """The statements and entries in ``printer``'s target (NumPy, ``math``, CasADi)."""
        return _ProgramPrinter(self, printer).printed()

    def input_symbols(self) -> frozenset[sp.Symbol]:
        """The input symbols the outputs read."""
        return frozenset(self.nodes[node][1] for node in self.uses() if self.nodes[node][0] == "x")

    def uses(self) -> dict[int, int]:
        """Per node the outputs need: how many nodes and entries refer to it."""
        uses: dict[int, int] = {}
        pending = [node for output in self.outputs for node in output]
        for node in pending:
            uses[node] = uses.get(node, 0) + 1
        stack = list(dict.fromkeys(pending))
        seen = set(stack)
        while stack:
            node = stack.pop()
            for child in children(self.nodes[node]):
                uses[child] = uses.get(child, 0) + 1
                if child not in seen:
                    seen.add(child)
                    stack.append(child)
        return uses


def children(node: Node) -> tuple[int, ...]:
    """The ids a node refers to."""
    kind = node[0]
    if kind in ("+", "*", "^"):
        return node[1:]
    if kind == "f":
        return node[2:]
    return ()


class _ProgramPrinter:
    """Writes one program with one SymPy printer: names, numbers and function calls come
    from the printer (so the text matches the SymPy path's), operators from here."""

    def __init__(self, program: Program, printer: Printer) -> None:
        self.program = program
        self.printer = printer
        self.texts: dict[int, str] = {}
        self.named: set[int] = set()
        self.templates: dict[object, str] = {}

    def printed(self) -> PrintedRoutine:
        program = self.program
        uses = program.uses()
        depths: dict[int, int] = {}
        statements: list[tuple[str, str]] = []
        inputs: set[sp.Symbol] = set()
        for number, node in enumerate(sorted(uses)):
            if number % CHECK_EVERY == 0:
                budget.check("printing the generated code")
            entry = program.nodes[node]
            if entry[0] in ("c", "x"):
                self.texts[node] = self.printer.doprint(
                    sp.Float(entry[1]) if entry[0] == "c" else entry[1])
                depths[node] = 0
                if entry[0] == "x":
                    inputs.add(entry[1])
                continue
            text = self._text(entry)
            depth = 1 + max(depths[child] for child in children(entry))
            if uses[node] > 1 or depth > MAX_INLINE_DEPTH:
                name = f"_t{len(statements)}"
                statements.append((name, text))
                self.texts[node], depths[node] = name, 0
                self.named.add(node)
            else:
                self.texts[node], depths[node] = text, depth
        entries = tuple(
            tuple(EntryText(self.texts[node], program.value(node)) for node in output)
            for output in program.outputs)
        return PrintedRoutine(tuple(statements), entries, frozenset(inputs))

    def _text(self, entry: Node) -> str:
        kind = entry[0]
        if kind == "+":
            return self._sum(entry[1:])
        if kind == "*":
            negative, text = self._product(entry[1:])
            return f"-{text}" if negative else text
        if kind == "^":
            return self._power(entry[1], entry[2])
        return self._call(entry[1], entry[2:])

    def _inlined(self, node: int, kind: str) -> bool:
        return self.program.nodes[node][0] == kind and node not in self.named

    def _sum(self, terms: Sequence[int]) -> str:
        parts = []
        for term in terms:
            value = self.program.value(term)
            if value is not None:
                parts.append((value < 0, repr(abs(value))))
            elif self._inlined(term, "*"):
                parts.append(self._product(self.program.nodes[term][1:]))
            else:
                parts.append((False, self._operand(term, ("+",))))
        negative, text = parts[0]
        text = f"-{text}" if negative else text
        return text + "".join(f" {'-' if negative else '+'} {part}" for negative, part in parts[1:])

    def _product(self, factors: Sequence[int]) -> tuple[bool, str]:
        """(whether the product is negative, the text of its absolute value)."""
        coefficient = self.program.value(factors[0])
        if coefficient is not None:
            factors = factors[1:]
        negative = coefficient is not None and coefficient < 0
        numerator = ([] if coefficient is None or abs(coefficient) == 1.0
                     else [repr(abs(coefficient))])
        denominator = []
        for factor in factors:
            entry = self.program.nodes[factor]
            if self._inlined(factor, "^") and self.program.value(entry[2]) == -1.0:
                denominator.append(self._operand(entry[1], ("+", "*", "^")))
            else:
                numerator.append(self._operand(factor, ("+",)))
        text = "*".join(numerator) if numerator else "1.0"
        return negative, text + "".join(f"/{part}" for part in denominator)

    def _power(self, base: int, exponent: int) -> str:
        value = self.program.value(exponent)
        operand = self._operand(base, ("+", "*", "^"))
        if value == -1.0:
            return f"1.0/{operand}"
        if value in (2.0, 3.0, 4.0):
            return "(" + "*".join([operand] * int(value)) + ")"
        if value == 0.5:
            return self._call(sp.sqrt, (base,))
        return f"{operand}**{self._operand(exponent, ('+', '*', '^'))}"

    def _call(self, function: object, arguments: Sequence[int]) -> str:
        template = self.templates.get(function)
        if template is None:
            template = self.templates[function] = self.printer.doprint(
                function(*_PLACEHOLDERS[: len(arguments)]))
        for placeholder, argument in zip(_PLACEHOLDERS, arguments):
            template = template.replace(placeholder.name, self.texts[argument])
        return template

    def _operand(self, node: int, kinds: tuple[str, ...]) -> str:
        """The node's text as an operand: in parentheses where it is an inlined operation of
        ``kinds`` or starts with a minus sign (a negative constant or product)."""
        text = self.texts[node]
        inlined = self.program.nodes[node][0] in kinds and node not in self.named
        if inlined or text.startswith("-"):
            return f"({text})"
        return text


# Stand-ins for a function's arguments while its printed template is made.
_PLACEHOLDERS = tuple(sp.Symbol(f"PROGRAMARGUMENT{k}QQ", real=True) for k in range(4))


def program_of(definitions: Sequence[tuple[sp.Symbol, sp.Expr]],
               outputs: Sequence[Sequence[sp.Expr]],
               values: Mapping[sp.Symbol, sp.Expr], what: str) -> Program:
    """The program of ``outputs`` (per output, its entries) written in ``definitions``, with
    ``values`` (parameter defaults) substituted; :class:`UnsupportedExpression` for a kind of
    expression it does not represent, :class:`DivisionByZero` for a constant zero divisor.
    The derivation budget is checked every ``CHECK_EVERY`` definitions (``what`` names the
    work in its message)."""
    program = Program()
    nodes: dict[sp.Basic, int] = {}
    for symbol, value in values.items():
        nodes[symbol] = _convert(program, sp.sympify(value), nodes)
    for number, (symbol, expression) in enumerate(definitions):
        if number % CHECK_EVERY == 0:
            budget.check(what)
        nodes[symbol] = _convert(program, expression, nodes)
    program.outputs = [tuple(_convert(program, sp.sympify(entry), nodes) for entry in output)
                       for output in outputs]
    return program


def _convert(program: Program, expression: sp.Basic, nodes: dict[sp.Basic, int]) -> int:
    """The node of a SymPy ``expression``; ``nodes`` maps symbols and converted subtrees."""
    found = nodes.get(expression)
    if found is not None:
        return found
    if expression.is_Symbol:
        node = program.symbol(expression)
    elif expression.is_Number or expression.is_NumberSymbol:
        node = program.constant(float(expression))
    elif expression.is_Add:
        node = program.add([_convert(program, term, nodes) for term in expression.args])
    elif expression.is_Mul:
        node = program.mul([_convert(program, factor, nodes) for factor in expression.args])
    elif expression.is_Pow:
        base, exponent = expression.args
        node = program.power(_convert(program, base, nodes), _convert(program, exponent, nodes))
    elif isinstance(expression, sp.Function) and expression.func in _FUNCTIONS:
        node = program.call(expression.func, [_convert(program, argument, nodes)
                                              for argument in expression.args])
    elif expression.is_number:
        node = program.constant(float(expression.evalf(FLOAT_DIGITS)))
    else:
        raise UnsupportedExpression(type(expression).__name__)
    nodes[expression] = node
    return node


_FUNCTIONS = frozenset({sp.sin, sp.cos, sp.tan, sp.sign, sp.tanh, sp.Abs, sp.exp, sp.log,
                        sp.atan2, sp.asin, sp.acos, sp.atan})
