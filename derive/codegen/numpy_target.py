"""NumPy target: two SymPy printers and the view model for ``templates/numpy/``.

The printers turn every expression into source text; the template only lays the text out.
Each generated function has two bodies from the same prepared routine:
- a scalar one for a single configuration (1-D input, no ``out``): Python floats and the
  ``math`` module, the result written into a copy of the routine's constant entries (where
  ``math`` refuses an input NumPy maps to nan or inf, such as sin(inf), the call falls back
  to the block one);
- a block one for batches: NumPy over consecutive blocks of configurations (so the
  temporaries stay in the CPU cache), writing into a fresh or caller-supplied ``out``
  array whose constant entries (zeros included) are copied from one template per block.
Both print the same expressions in the same order, so they perform the same IEEE
operations (small integer powers are written as products for that reason); sin and cos
come from the platform's libm in both where NumPy's float64 sin and cos call it.
"""

from __future__ import annotations

from typing import Any

import sympy as sp
from sympy.printing.numpy import NumPyPrinter
from sympy.printing.pycode import PythonCodePrinter

from derive.codegen.identification_routines import Identification
from derive.codegen.spec import PreparedRoutine
from derive.symbolic import budget
from derive.symbolic.dynamics import Dynamics
from derive.symbolic.kinematics import Kinematics
from derive.model.robot import JointType, Robot


class FloatLiterals:
    """Printer mixin: fully qualified module names, every number a float's shortest
    round-trip literal (``2`` prints ``2.0``, ``1/3`` prints ``0.3333333333333333``)."""

    def __init__(self) -> None:
        super().__init__({"fully_qualified_modules": True, "inline": True})  # type: ignore[call-arg]

    def _print_Float(self, expr: sp.Float) -> str:
        return repr(float(expr))

    def _print_Integer(self, expr: sp.Integer) -> str:
        return repr(float(expr))

    def _print_Rational(self, expr: sp.Rational) -> str:
        return repr(float(expr))


class NumpyKinematicsPrinter(FloatLiterals, NumPyPrinter):
    """NumPy printer for kinematics: floats as shortest round-trip literals, plain 1/x."""

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        return _power_text(self, expr) or super()._print_Pow(expr, rational=rational)


def _power_text(printer: PythonCodePrinter, expr: sp.Pow) -> str | None:
    """``1.0/x`` and ``(x*x)``, ``(x*x*x)``, ``(x*x*x*x)``: the same IEEE operations on both
    paths (``x**2.0`` is NumPy's multiplication but libm's ``pow`` for a Python float)."""
    base = printer.parenthesize(expr.base, 1000)
    if expr.exp == -1:
        return f"1.0/{base}"
    if expr.exp.is_Integer and 2 <= expr.exp <= 4:
        return "(" + "*".join([base] * int(expr.exp)) + ")"
    return None


class MathKinematicsPrinter(PythonCodePrinter):
    """Python printer for the scalar path: ``math`` functions, floats as in the NumPy printer."""

    def __init__(self) -> None:
        super().__init__({"fully_qualified_modules": True, "inline": True})

    _print_Float = NumpyKinematicsPrinter._print_Float
    _print_Integer = NumpyKinematicsPrinter._print_Integer
    _print_Rational = NumpyKinematicsPrinter._print_Rational

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        return _power_text(self, expr) or super()._print_Pow(expr, rational=rational)


# Configurations per block: the block's output stays within about this many bytes, so the
# output and the temporaries of one block stay in the CPU cache.
BLOCK_BYTES = 1 << 20
BLOCK_RANGE = (256, 4096)


def python_text(text: str) -> str:
    """Text safe inside a generated docstring or comment: no backslashes, quotes or newlines."""
    return "".join(char if char.isprintable() and char not in '\\"' else "?" for char in text)


def numpy_context(
    kin: Kinematics, routines: tuple[PreparedRoutine, ...], dyn: Dynamics | None = None,
    ident: Identification | None = None,
) -> dict[str, Any]:
    """Everything ``templates/numpy/kinematics_numpy.py.jinja`` renders, as strings."""
    printers = (NumpyKinematicsPrinter(), MathKinematicsPrinter())
    robot = kin.robot
    return {
        "title": python_text(robot.title),
        "robot_name": robot.name,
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
        "routines": [_routine_view(prepared, *printers) for prepared in routines],
    }


def parameter_constants(robot: Robot) -> dict[str, str]:
    """``PARAMETER_NAMES`` and ``PARAMETER_DEFAULTS`` (the file's values, as floats) as text."""
    return {
        "parameter_names": repr(tuple(parameter.name for parameter in robot.parameters)),
        "parameter_defaults": repr(tuple(float(parameter.value) for parameter in robot.parameters)),
    }


def identification_constants(kin: Kinematics, ident: Identification | None) -> dict[str, Any]:
    """``parameter_counts`` (P, b) and ``identification_constants``: the lines of
    ``DYNAMIC_PARAMETER_NAMES``, ``DYNAMIC_PARAMETERS``, ``BASE_PARAMETER_NAMES`` and
    ``BASE_PARAMETERS`` (read-only float64 arrays, SI; ``[parameters]`` at their defaults),
    or none for a robot without inertial data."""
    if ident is None:
        return {"parameter_counts": None, "identification_constants": []}
    values = kin.parameter_values
    names, base_names = ident.regressor.parameters.names, ident.base.names
    lines = [
        *_wrapped("DYNAMIC_PARAMETER_NAMES = (", [repr(name) for name in names], ")"),
        *_wrapped("DYNAMIC_PARAMETERS = numpy.array((",
                  [repr(value) for value in ident.dynamic_parameters(values)], "))"),
        "DYNAMIC_PARAMETERS.flags.writeable = False",
        *_wrapped("BASE_PARAMETER_NAMES = (", [repr(name) for name in base_names], ")"),
        *_wrapped("BASE_PARAMETERS = numpy.array((",
                  [repr(value) for value in ident.base_parameters(values)], "))"),
        "BASE_PARAMETERS.flags.writeable = False",
    ]
    return {"parameter_counts": (len(names), len(base_names)), "identification_constants": lines}


def _wrapped(opening: str, items: list[str], closing: str, width: int = 96) -> list[str]:
    """``opening`` items ``closing`` as lines of at most ``width`` columns (items indented
    by four, each followed by a comma)."""
    lines, line = [opening], "   "
    for item in items:
        if len(line) + len(item) + 2 > width:
            lines.append(line)
            line = "   "
        line += f" {item},"
    lines.append(line)
    lines.append(closing)
    return lines


def convention_text(robot: Robot) -> str:
    """How the table is written, for docstrings: "standard DH", "modified DH", "joint form"."""
    return f"{robot.convention.value} DH" if robot.convention.is_dh else "joint form"


def limit_constants(robot: Robot) -> list[str]:
    """``SI_SCALE`` and the per-joint limits as Python source lines (None where not given).

    JOINT_LIMITS in rad or the length unit, VELOCITY_LIMITS per second, EFFORT_LIMITS in
    N·m or N; SI_SCALE is the factor from file units to SI per joint.
    """
    from derive.symbolic.dynamics import METRES_PER_UNIT

    joints = robot.moving_joints
    metres = METRES_PER_UNIT.get(robot.length_unit)
    scale = [1.0 if joint.type is not JointType.PRISMATIC else
             (float(metres) if metres is not None else None) for joint in joints]
    limits = [None if joint.limits is None else tuple(float(v) for v in joint.limits) for joint in joints]
    return [
        f"SI_SCALE = {tuple(scale)!r}",
        f"JOINT_LIMITS = {tuple(limits)!r}",
        f"VELOCITY_LIMITS = {tuple(joint.velocity_limit for joint in joints)!r}",
        f"EFFORT_LIMITS = {tuple(joint.effort_limit for joint in joints)!r}",
    ]


def block_size(entries: int) -> int:
    """Configurations per block for an output of ``entries`` float64 values per configuration."""
    size = BLOCK_RANGE[1]
    while size > BLOCK_RANGE[0] and size * entries * 8 > BLOCK_BYTES:
        size //= 2
    return size


def _routine_view(
    prepared: PreparedRoutine, printer: NumpyKinematicsPrinter, scalar: MathKinematicsPrinter
) -> dict[str, Any]:
    routine = prepared.routine
    budget.check(f"printing {routine.name}")
    block, single = prepared.printed(printer), prepared.printed(scalar)
    (output,) = prepared.outputs
    inputs = [
        (printer.doprint(symbol), argument.name, position)
        for argument in routine.arguments
        for position, symbol in enumerate(argument.symbols)
        if symbol in block.inputs
    ]
    scalar_assignments, block_assignments, constants = [], [], []
    for flat_index, (entry, scalar_entry) in enumerate(zip(block.entries[0], single.entries[0],
                                                         strict=True)):
        index = ", ".join(str(i) for i in _unravel(flat_index, output.shape))
        if entry.constant is not None:
            constants.append(entry.text)
            continue
        constants.append("0.0")
        scalar_assignments.append(f"_{output.name}[{flat_index}] = {scalar_entry.text}")
        block_assignments.append(f"{output.name}[:, {index}] = {entry.text}")
    row = output.shape[-1] if output.shape else 1
    names = [argument.name for argument in routine.arguments]
    batch = f"{names[0]}.shape[:-1]"
    if len(names) > 1:
        # equal leading axes (the common batch) skip broadcast_shapes' microseconds
        batch = (f"{names[0]}.shape[:-1] if " + " == ".join(f"{n}.shape[:-1]" for n in names)
                 + " else numpy.broadcast_shapes(" + ", ".join(f"{n}.shape[:-1]" for n in names) + ")")
    return {
        "name": routine.name,
        "summary": routine.summary,
        "arguments": [
            {"name": argument.name, "description": argument.description,
             "size": len(argument.symbols)}
            for argument in routine.arguments
        ],
        "output_name": output.name,
        "output_shape": output.shape,
        "output_shape_text": "(" + ", ".join(["...", *(str(n) for n in output.shape)]) + ")",
        "output_description": output.description,
        "batch_shape": batch,
        "one_dimensional": " and ".join(f"{n}.ndim == 1" for n in names),
        "exact_single": [
            f"type({argument.name}) is numpy.ndarray and {argument.name}.dtype is _FLOAT64 "
            f"and {argument.name}.shape == ({len(argument.symbols)},)"
            for argument in routine.arguments],
        "scalar_arguments": ", ".join(f"{n}.tolist()" for n in names),
        "scalar_unpack": [f"{symbol} = {name}[{position}]" for symbol, name, position in inputs],
        "scalar_intermediates": [f"{name} = {text}" for name, text in single.statements],
        "scalar_assignments": scalar_assignments,
        "block_unpack": [f"{symbol} = {name}[:, {position}]" for symbol, name, position in inputs],
        "block_intermediates": [f"{name} = {text}" for name, text in block.statements],
        "block_assignments": block_assignments,
        "block_size": block_size(len(constants)),
        "constant_name": f"_{routine.name.upper()}_CONSTANTS",
        "constant_rows": [
            ", ".join(constants[start : start + row]) + ","
            for start in range(0, len(constants), row)
        ],
        "entries_name": f"_{output.name}",
    }


def _unravel(flat_index: int, shape: tuple[int, ...]) -> tuple[int, ...]:
    index = []
    for size in reversed(shape):
        flat_index, position = divmod(flat_index, size)
        index.append(position)
    return tuple(reversed(index))
