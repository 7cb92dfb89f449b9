"""CasADi target: a SymPy printer and the view model for ``templates/casadi/``.

The printer turns every expression into CasADi source text (``casadi.sin``, ``casadi.sqrt``,
…); the template only lays the text out. Each routine becomes a private builder that
declares ``casadi.SX`` inputs, assigns the CSE intermediates as SX expressions (so shared
subexpressions stay shared in the graph), writes each non-zero entry into a structurally
sparse output matrix and returns a ``casadi.Function`` with named inputs and outputs.
Output matrices use ``_``-prefixed local names, which no joint name can take.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import sympy as sp
from sympy.printing.codeprinter import CodePrinter
from sympy.printing.pycode import PythonCodePrinter, _print_known_const, _print_known_func

from derive.codegen.numpy_target import (
    FloatLiterals,
    convention_text,
    identification_constants,
    limit_constants,
    parameter_constants,
    python_text,
)
from derive.codegen.identification_routines import Identification
from derive.codegen.spec import Output, PreparedRoutine
from derive.symbolic import budget
from derive.symbolic.dynamics import Dynamics
from derive.symbolic.kinematics import Kinematics

_CASADI_FUNCTIONS = {
    "Abs": "fabs",
    "acos": "acos",
    "acosh": "acosh",
    "asin": "asin",
    "asinh": "asinh",
    "atan": "atan",
    "atan2": "atan2",
    "atanh": "atanh",
    "ceiling": "ceil",
    "cos": "cos",
    "cosh": "cosh",
    "erf": "erf",
    "exp": "exp",
    "expm1": "expm1",
    "floor": "floor",
    "hypot": "hypot",
    "log": "log",
    "log10": "log10",
    "log1p": "log1p",
    "sign": "sign",
    "sin": "sin",
    "sinh": "sinh",
    "tan": "tan",
    "tanh": "tanh",
}
_CASADI_CONSTANTS = {"Pi": "pi", "Infinity": "inf"}


class CasadiPrinter(FloatLiterals, PythonCodePrinter):
    """SymPy → CasADi Python source: ``casadi.<function>`` calls, floats as round-trip literals.

    The printed text is valid for ``casadi.SX``, ``casadi.MX`` and ``casadi.DM`` operands
    alike. Expressions CasADi cannot represent the same way (``Piecewise``, ``Mod``) raise
    instead of printing Python that would silently branch on a symbol.
    """

    _module = "casadi"
    _kf = {name: f"casadi.{function}" for name, function in _CASADI_FUNCTIONS.items()}
    _kc = {name: f"casadi.{constant}" for name, constant in _CASADI_CONSTANTS.items()}

    def _print_Exp1(self, expr: sp.Expr) -> str:
        return repr(math.e)

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        return self._hprint_Pow(expr, rational=rational, sqrt="casadi.sqrt")

    def _print_Min(self, expr: sp.Min) -> str:
        return self._expand_fold_binary_op("casadi.fmin", expr.args)

    def _print_Max(self, expr: sp.Max) -> str:
        return self._expand_fold_binary_op("casadi.fmax", expr.args)

    _print_Mod = CodePrinter._print_not_supported
    _print_Piecewise = CodePrinter._print_not_supported


for _name in CasadiPrinter._kf:
    setattr(CasadiPrinter, f"_print_{_name}", _print_known_func)
for _name in CasadiPrinter._kc:
    setattr(CasadiPrinter, f"_print_{_name}", _print_known_const)


def casadi_context(
    kin: Kinematics, routines: tuple[PreparedRoutine, ...], dyn: Dynamics | None = None,
    ident: Identification | None = None,
) -> dict[str, Any]:
    """Everything ``templates/casadi/kinematics_casadi.py.jinja`` renders, as strings."""
    printer = CasadiPrinter()
    robot = kin.robot
    return {
        "title": python_text(robot.title),
        "convention": convention_text(robot),
        "length_unit": robot.length_unit,
        "dof": robot.dof,
        "joint_names": repr(tuple(joint.name for joint in robot.moving_joints)),
        "joint_types": repr(tuple(joint.type.value for joint in robot.moving_joints)),
        "frame_count": len(robot.joints),
        **parameter_constants(robot),
        "limit_constants": limit_constants(robot),
        "has_dynamics": robot.has_dynamics,
        # why there is no forward_dynamics (a singular mass matrix), else ""
        "no_forward_dynamics": (dyn.no_forward_dynamics or "") if dyn is not None else "",
        **identification_constants(kin, ident),
        "routines": [_routine_view(prepared, printer) for prepared in routines],
    }


def _routine_view(prepared: PreparedRoutine, printer: CasadiPrinter) -> dict[str, Any]:
    routine = prepared.routine
    budget.check(f"printing {routine.name}")
    printed = prepared.printed(printer)
    output_docs = []
    outputs = []
    for output, entries in zip(prepared.outputs, printed.entries, strict=True):
        matrices = _matrices(dataclasses.replace(output, entries=entries))
        first, last = matrices[0], matrices[-1]
        names = first.name if first is last else f"{first.name} … {last.name}, each"
        output_docs.append(f"{names}: {_shape_text(first.shape)}, {output.description}")
        outputs.extend(matrices)
    results = ", ".join(matrix.name for matrix in outputs)
    if len(outputs) > 1:
        results = f"({outputs[0].name}, …, {outputs[-1].name})"
    arguments = ", ".join(argument.name for argument in routine.arguments)
    return {
        "name": routine.name,
        "signature": f"{routine.name}({arguments}) -> {results}",
        "summary": routine.summary,
        "arguments": [
            {
                "name": argument.name,
                "description": argument.description,
                "size": len(argument.symbols),
                "declaration": f'{argument.name} = casadi.SX.sym("{argument.name}", '
                               f'{len(argument.symbols)})',
            }
            for argument in routine.arguments
        ],
        "unpack": [
            f"{printer.doprint(symbol)} = {argument.name}[{position}]"
            for argument in routine.arguments
            for position, symbol in enumerate(argument.symbols)
            if symbol in printed.inputs
        ],
        "intermediates": [f"{name} = {text}" for name, text in printed.statements],
        "output_docs": output_docs,
        "outputs": [_output_view(output) for output in outputs],
    }


def _matrices(output: Output) -> list[Output]:
    """``output`` (its entries printed) as CasADi matrices: a stack (N, r, c) named ``T_0_i``
    becomes T_0_1 … T_0_N."""
    if len(output.shape) < 3:
        return [output]
    count, rows, columns = output.shape
    size = rows * columns
    stem = output.name.removesuffix("i")
    return [
        Output(f"{stem}{k + 1}", (rows, columns), output.entries[k * size : (k + 1) * size],
               output.description)
        for k in range(count)
    ]


def _shape_text(shape: tuple[int, ...]) -> str:
    rows, columns = (*shape, 1, 1)[:2]
    return f"{rows}x{columns}"


def _output_view(output: Output) -> dict[str, Any]:
    """One output matrix, its entries :class:`~derive.codegen.spec.EntryText`: the structural
    zeros stay out of the sparse matrix."""
    rows, columns = (*output.shape, 1, 1)[:2]
    variable = f"_{output.name}"
    assignments = []
    for flat_index, entry in enumerate(output.entries):
        if entry.constant == 0.0:
            continue
        row, column = divmod(flat_index, columns)
        index = str(flat_index) if columns == 1 else f"{row}, {column}"
        assignments.append(f"{variable}[{index}] = {entry.text}")
    return {
        "name": output.name,
        "variable": variable,
        "shape_text": _shape_text(output.shape),
        "declaration": f"{variable} = casadi.SX({rows}, {columns})",
        "assignments": assignments,
    }
