"""What to generate, independent of the target: routines with ordered inputs and shared terms.

A :class:`Routine` is a function specification (SymForce's "spec"): a name, ordered
arguments (each a vector of symbols), outputs (arrays of expressions, row-major) and the
words of its docstring. :func:`prepare` turns its expressions into the form every numeric
printer needs: parameters replaced by their default values, numbers as floats, and common
subexpressions extracted by SymPy's ``cse`` with canonical ordering and numbered symbols
``_t0, _t1, …`` so the generated text is byte-stable under any ``PYTHONHASHSEED``.
A robot with ``[parameters]`` also gets ``<name>_parametric`` routines that keep the
parameters as symbols and take their values as one more argument, ``params``.

Canonical ordering sorts the arguments of every sum and product by the size of their trees,
which is exponential in the chain length for an arm without parallel axes (its entries are
nested products). A routine with an entry of more than ``CANONICAL_MAX_OPERATIONS``
operations is therefore reduced in the arguments' stored order: SymPy keeps them sorted by
a structural comparison (``Basic.compare``), so the text stays byte-stable. Beyond
``OPT_CSE_MAX_OPERATIONS`` (a 12-joint arm without parallel axes) only repeated subtrees are
shared: SymPy's extra optimisation pass costs time in proportion to the written-out size.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass

import sympy as sp
from sympy.simplify.cse_main import tree_cse

from derive.kinematics import FLOAT_DIGITS, Kinematics, operation_count

CANONICAL_MAX_OPERATIONS = 2000
OPT_CSE_MAX_OPERATIONS = 300_000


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
    """One generated function: ordered arguments, outputs and its documentation."""

    name: str
    summary: str
    arguments: tuple[Argument, ...]
    outputs: tuple[Output, ...]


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


def kinematics_routines(kin: Kinematics) -> tuple[Routine, ...]:
    """The routines of the generated-module API: transforms, forward, jacobian, twist."""
    robot = kin.robot
    n_rows, dof = len(robot.joints), robot.dof
    q = Argument("q", kin.q, f"joint positions, rad (revolute) or {robot.length_unit} (prismatic)")
    qd = Argument(
        "qd",
        tuple(sp.Symbol(f"_qd_{symbol.name}", real=True) for symbol in kin.q),
        f"joint velocities, rad/s or {robot.length_unit}/s",
    )
    jacobian_entries = tuple(kin.jacobian)
    # J q̇ row by row: a Matrix product would first convert every entry to a polynomial domain.
    twist_entries = tuple(
        sp.Add(*(kin.jacobian[row, k] * rate for k, rate in enumerate(qd.symbols)))
        for row in range(6)
    )
    return (
        Routine(
            name="transforms",
            summary="Every frame H_0^i, i = 1..N, in the base frame (tool applied to the last).",
            arguments=(q,),
            outputs=(
                Output(
                    "T_0_i",
                    (n_rows, 4, 4),
                    tuple(entry for matrix in kin.transforms for entry in matrix),
                    f"homogeneous transforms base ← frame i, lengths in {robot.length_unit}",
                ),
            ),
        ),
        Routine(
            name="forward",
            summary="Forward kinematics H_0^N: the last frame (the tool, if any) in the base frame.",
            arguments=(q,),
            outputs=(
                Output("T_0_n", (4, 4), tuple(kin.transforms[-1]),
                       f"homogeneous transform base ← last frame, lengths in {robot.length_unit}"),
            ),
        ),
        Routine(
            name="jacobian",
            summary="Geometric Jacobian, rows [v; ω], base frame, reference point o_n "
            "(origin of the last frame).",
            arguments=(q,),
            outputs=(
                Output("J", (6, dof), jacobian_entries,
                       f"rows [v; ω], v in {robot.length_unit}/s and ω in rad/s per unit "
                       "joint rate"),
            ),
        ),
        Routine(
            name="twist",
            summary="Twist ξ = J(q) q̇ of the last frame: [v; ω] in the base frame at o_n.",
            arguments=(q, qd),
            outputs=(
                Output("xi", (6,), twist_entries,
                       f"[vx, vy, vz] in {robot.length_unit}/s, then [ωx, ωy, ωz] in rad/s"),
            ),
        ),
    )


def parametric_routines(kin: Kinematics) -> tuple[Routine, ...]:
    """``<name>_parametric`` for each routine: the robot's parameters as one more input.

    Only for a robot with ``[parameters]`` (empty otherwise). The extra argument ``params``
    holds the parameter values in the robot file's order and units; the ordinary routines
    bake the file's values in. Each parameter is an independent input: one whose default is
    written in terms of another (``l2 = "l1 / 2"``) does not follow it.
    """
    parameters = kin.robot.parameters
    if not parameters:
        return ()
    params = Argument(
        "params",
        tuple(parameter.symbol for parameter in parameters),
        "parameter values (" + ", ".join(parameter.name for parameter in parameters)
        + ") in the robot file's units",
    )
    return tuple(
        dataclasses.replace(routine, name=f"{routine.name}_parametric",
                            summary=f"{routine.summary} Parameters from ``params``.",
                            arguments=(*routine.arguments, params))
        for routine in kinematics_routines(kin)
    )


def prepared_routines(kin: Kinematics) -> tuple[PreparedRoutine, ...]:
    """Every routine a generated module holds, prepared: the ordinary then the parametric."""
    return (
        *(prepare(routine, kin.parameter_values) for routine in kinematics_routines(kin)),
        *(prepare(routine, {}) for routine in parametric_routines(kin)),
    )


def prepare(routine: Routine, parameter_values: Mapping[sp.Symbol, sp.Expr]) -> PreparedRoutine:
    """Substitute parameter defaults, evaluate constants to floats and extract common terms."""
    values = dict(parameter_values)
    memo: dict[sp.Expr, tuple[sp.Expr, bool]] = {}
    entries = [
        _numeric(sp.sympify(entry).xreplace(values), memo)
        for output in routine.outputs
        for entry in output.entries
    ]
    sizes: dict[sp.Expr, int] = {}
    largest = max((operation_count(entry, sizes) for entry in entries), default=0)
    symbols = sp.numbered_symbols("_t", real=True)
    if largest <= CANONICAL_MAX_OPERATIONS:
        intermediates, reduced = _shortest_cse(entries, routine.arguments)
    elif largest <= OPT_CSE_MAX_OPERATIONS:
        intermediates, reduced = sp.cse(entries, symbols=symbols, order="none")
    else:
        # sp.cse first runs opt_cse, whose sign and argument matching walks every tree in
        # full: its time grows with the written-out size. tree_cse alone still shares every
        # repeated subtree (the part that keeps nested products linear), with fewer savings.
        intermediates, reduced = tree_cse(entries, symbols, {}, "none", ())
    outputs = []
    position = 0
    for output in routine.outputs:
        size = len(output.entries)
        outputs.append(
            Output(output.name, output.shape, tuple(reduced[position : position + size]),
                   output.description)
        )
        position += size
    return PreparedRoutine(routine=routine, intermediates=tuple(intermediates), outputs=tuple(outputs))


def _shortest_cse(
    entries: list[sp.Expr], arguments: tuple[Argument, ...]
) -> tuple[list[tuple[sp.Symbol, sp.Expr]], list[sp.Expr]]:
    """Canonical CSE of ``entries`` as they are or with every sum collected in the sines and
    cosines of the arguments' symbols (sin q1, cos q1, sin q2, …), whichever has fewer
    operations; the first on a tie.

    Collecting writes ``s1·a − s1·b + c1·d`` as ``s1·(a − b) + c1·d``, which lets CSE share
    ``a − b`` with the entries that hold it alone (the Puma 560's Jacobian: 76 → 65
    operations); where the factored sums share less (the Panda) the entries stay as they are.
    """
    factors = [function(symbol) for argument in arguments for symbol in argument.symbols
               for function in (sp.sin, sp.cos)]
    collected = [_collected(entry, factors) for entry in entries]
    candidates = [sp.cse(candidate, symbols=sp.numbered_symbols("_t", real=True), order="canonical")
                  for candidate in (entries, collected)]
    return min(candidates, key=_cse_operations)


def _collected(entry: sp.Expr, factors: list[sp.Expr]) -> sp.Expr:
    """A sum's terms grouped by the first of ``factors`` each has as a factor: ``f·(a + b)``.

    One level only (the grouped sums are not collected again), in milliseconds where
    ``sp.collect`` takes seconds on a 7-joint arm's entries.
    """
    if not entry.is_Add:
        return entry
    groups: dict[sp.Expr, list[sp.Expr]] = {}
    rest = []
    for term in entry.args:
        arguments = sp.Mul.make_args(term)
        factor = next((f for f in factors if f in arguments), None)
        if factor is None:
            rest.append(term)
        else:
            groups.setdefault(factor, []).append(
                sp.Mul(*(argument for argument in arguments if argument != factor)))
    return sp.Add(*(factor * sp.Add(*terms) for factor, terms in groups.items()), *rest)


def _cse_operations(result: tuple[list[tuple[sp.Symbol, sp.Expr]], list[sp.Expr]]) -> int:
    intermediates, reduced = result
    return sum(sp.count_ops(expression) for _, expression in intermediates) + sum(
        sp.count_ops(expression) for expression in reduced)


def _numeric(expression: sp.Expr, memo: dict[sp.Expr, tuple[sp.Expr, bool]]) -> sp.Expr:
    """``expression`` with every constant subexpression evaluated to a float (integers kept).

    Like ``evalf``, but each maximal constant subtree becomes one float (``evalf`` would leave
    ``cos(x + pi/7)`` with an exact ``pi/7``, this gives ``cos(x + 0.4487…)``), and each shared
    subtree is converted once: an arm without parallel axes keeps its entries as nested
    products whose trees are exponentially larger than their graphs, and ``evalf`` (like
    ``free_symbols``) would walk every path.
    """
    result, constant = _numeric_node(expression, memo)
    if constant and not expression.is_Integer:
        return expression.evalf(FLOAT_DIGITS)
    return result


def _numeric_node(
    expression: sp.Expr, memo: dict[sp.Expr, tuple[sp.Expr, bool]]
) -> tuple[sp.Expr, bool]:
    """(converted expression, whether it is constant); constants are converted by the caller."""
    if expression in memo:
        return memo[expression]
    if not expression.args:
        entry = (expression, not expression.is_Symbol)
    else:
        converted = [_numeric_node(arg, memo) for arg in expression.args]
        if all(constant for _, constant in converted):
            entry = (expression, True)
        else:
            args = (value if not constant or value.is_Integer else value.evalf(FLOAT_DIGITS)
                    for value, constant in converted)
            entry = (expression.func(*args), False)
    memo[expression] = entry
    return entry
