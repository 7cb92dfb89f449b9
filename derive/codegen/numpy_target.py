"""NumPy target: a SymPy printer and the view model for ``templates/numpy/``.

The printer turns every expression into NumPy source text; the template only lays the
text out. Generated functions take ``q`` of shape (DOF,) or (..., DOF), broadcast over the
leading axes and write each non-zero entry into a zero-initialised output array.
"""

from __future__ import annotations

from typing import Any

import sympy as sp
from sympy.printing.numpy import NumPyPrinter

from derive.codegen.routine import PreparedRoutine
from derive.kinematics import Kinematics


class NumpyKinematicsPrinter(NumPyPrinter):
    """NumPy printer for kinematics: floats as shortest round-trip literals, plain 1/x."""

    def __init__(self) -> None:
        super().__init__({"fully_qualified_modules": True, "inline": True})

    def _print_Float(self, expr: sp.Float) -> str:
        return repr(float(expr))

    def _print_Integer(self, expr: sp.Integer) -> str:
        return repr(float(expr))

    def _print_Rational(self, expr: sp.Rational) -> str:
        return repr(float(expr))

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        if expr.exp == -1:
            return f"1.0/{self.parenthesize(expr.base, 1000)}"
        return super()._print_Pow(expr, rational=rational)


def python_text(text: str) -> str:
    """Text safe inside a generated docstring or comment: no backslashes, quotes or newlines."""
    return "".join(char if char.isprintable() and char not in '\\"' else "?" for char in text)


def numpy_context(kin: Kinematics, routines: tuple[PreparedRoutine, ...]) -> dict[str, Any]:
    """Everything ``templates/numpy/kinematics_numpy.py.jinja`` renders, as strings."""
    printer = NumpyKinematicsPrinter()
    robot = kin.robot
    return {
        "title": python_text(robot.title),
        "robot_name": robot.name,
        "convention": robot.convention.value,
        "length_unit": robot.length_unit,
        "dof": robot.dof,
        "joint_names": repr(tuple(joint.name for joint in robot.moving_joints)),
        "joint_types": repr(tuple(joint.type.value for joint in robot.moving_joints)),
        "frame_count": len(robot.joints),
        "routines": [_routine_view(prepared, printer) for prepared in routines],
    }


def _routine_view(prepared: PreparedRoutine, printer: NumpyKinematicsPrinter) -> dict[str, Any]:
    routine = prepared.routine
    used = prepared.used_symbols
    unpack = [
        f"{printer.doprint(symbol)} = {argument.name}[..., {position}]"
        for argument in routine.arguments
        for position, symbol in enumerate(argument.symbols)
        if symbol in used
    ]
    (output,) = prepared.outputs
    assignments = []
    for flat_index, entry in enumerate(output.entries):
        if entry == 0:
            continue
        index = ", ".join(str(i) for i in _unravel(flat_index, output.shape))
        assignments.append(f"{output.name}[..., {index}] = {printer.doprint(entry)}")
    batch = "numpy.broadcast_shapes(" + ", ".join(
        f"{argument.name}.shape[:-1]" for argument in routine.arguments) + ")"
    if len(routine.arguments) == 1:
        batch = f"{routine.arguments[0].name}.shape[:-1]"
    return {
        "name": routine.name,
        "summary": routine.summary,
        "arguments": [
            {"name": argument.name, "description": argument.description}
            for argument in routine.arguments
        ],
        "output_name": output.name,
        "output_shape": output.shape,
        "output_shape_text": "(..., " + ", ".join(str(n) for n in output.shape) + ")",
        "output_description": output.description,
        "batch_shape": batch,
        "unpack": unpack,
        "intermediates": [
            f"{printer.doprint(symbol)} = {printer.doprint(expression)}"
            for symbol, expression in prepared.intermediates
        ],
        "assignments": assignments,
    }


def _unravel(flat_index: int, shape: tuple[int, ...]) -> tuple[int, ...]:
    index = []
    for size in reversed(shape):
        flat_index, position = divmod(flat_index, size)
        index.append(position)
    return tuple(reversed(index))
