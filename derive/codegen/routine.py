"""What to generate, independent of the target: routines with ordered inputs and shared terms.

A :class:`Routine` is a function specification (SymForce's "spec"): a name, ordered
arguments (each a vector of symbols), outputs (arrays of expressions, row-major) and the
words of its docstring. :func:`prepare` turns its expressions into the form every numeric
printer needs: parameters replaced by their default values, numbers as floats, and common
subexpressions extracted by SymPy's ``cse`` with canonical ordering and numbered symbols
``_t0, _t1, …`` so the generated text is byte-stable under any ``PYTHONHASHSEED``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import sympy as sp

from derive.kinematics import FLOAT_DIGITS, Kinematics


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
    twist_entries = tuple(kin.jacobian * sp.Matrix(qd.symbols))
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


def prepare(routine: Routine, parameter_values: Mapping[sp.Symbol, sp.Expr]) -> PreparedRoutine:
    """Substitute parameter defaults, evaluate constants to floats and extract common terms."""
    entries: list[sp.Expr] = []
    for output in routine.outputs:
        for entry in output.entries:
            numeric = sp.sympify(entry).xreplace(dict(parameter_values))
            entries.append(numeric.evalf(FLOAT_DIGITS) if not numeric.is_Integer else numeric)
    intermediates, reduced = sp.cse(
        entries, symbols=sp.numbered_symbols("_t", real=True), order="canonical"
    )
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
