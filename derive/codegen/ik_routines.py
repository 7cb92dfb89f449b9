"""Closed-form inverse kinematics as generated code: the prepared program and its printed text.

:func:`inverse_kinematics_code` turns a robot's :class:`~derive.symbolic.ik.ClosedFormIk` into
a :class:`~derive.codegen.spec.PreparedRoutine` (parameters already numbers; the program's
definitions inlined, dropped or shared as :func:`derive.codegen.routine.prepare` does for the
dynamics) with two outputs: ``solutions`` (IK_SOLUTIONS, DOF), row-major, and
``conditions``, each distinct condition once; ``rows`` says which conditions each solution
row needs (all ≥ 0: the row is real, else NaN). The views (:func:`numpy_ik_view`,
:func:`casadi_ik_view`) print it for ``templates/numpy/_inverse_kinematics.py.jinja``
and ``templates/casadi/_inverse_kinematics.py.jinja``, which the modules' templates
include. A robot without a closed form gets ``None`` and its one-line reason.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import sympy as sp

from derive.codegen.casadi_target import CasadiPrinter, casadi_context
from derive.codegen.identification_routines import Identification
from derive.codegen.numpy_target import (
    MathKinematicsPrinter,
    NumpyKinematicsPrinter,
    block_size,
    numpy_context,
    python_text,
)
from derive.codegen.routine import prepare
from derive.codegen.spec import Argument, Output, PreparedRoutine, Routine
from derive.model.robot import JointType, Robot
from derive.symbolic.dynamics import Dynamics
from derive.symbolic.ik import ClosedFormIk, NoClosedForm, closed_form_ik
from derive.symbolic.kinematics import Kinematics, derive_kinematics

ROUTINE_NAME = "inverse_kinematics"
_MEMO_SIZE = 4  # the last few robots' code: the NumPy and CasADi targets render from one


@dataclass(frozen=True)
class IkCode:
    """One robot's inverse kinematics, prepared for the printers.

    Attributes:
        ik: the symbolic solution (family, free joint, windows, …).
        prepared: outputs ``solutions`` (IK_SOLUTIONS·DOF entries, row-major) and
            ``conditions`` (each distinct condition once).
        rows: per solution row, the indices into ``conditions`` that must all be ≥ 0 for it
            to be real; None for a row that is never real (a condition a negative number).
    """

    ik: ClosedFormIk
    prepared: PreparedRoutine
    rows: tuple[tuple[int, ...] | None, ...]

    @property
    def solutions(self) -> int:
        """IK_SOLUTIONS."""
        return self.ik.solutions

    @property
    def dof(self) -> int:
        """The number of joint variables (columns)."""
        return len(self.ik.joints)


_memo: list[tuple[Kinematics, IkCode | NoClosedForm]] = []
_memo_lock = threading.Lock()


def inverse_kinematics_code(kin: Kinematics) -> IkCode | NoClosedForm:
    """``kin``'s closed-form inverse kinematics prepared for code (the last few memoised: the
    NumPy and the CasADi target render the same derivation), or why it has none."""
    with _memo_lock:
        for known, code in _memo:
            if known is kin:
                return code
    ik = closed_form_ik(kin)
    code = ik if isinstance(ik, NoClosedForm) else _prepared(kin.robot, ik)
    with _memo_lock:
        _memo.append((kin, code))
        del _memo[:-_MEMO_SIZE]
    return code


def numpy_module_context(
    kin: Kinematics, routines: tuple[PreparedRoutine, ...], dyn: Dynamics | None = None,
    ident: Identification | None = None,
) -> dict[str, Any]:
    """The NumPy target's context: :func:`~derive.codegen.numpy_target.numpy_context` and
    :func:`numpy_ik_view`."""
    return {**numpy_context(kin, routines, dyn, ident), **numpy_ik_view(kin)}


def casadi_module_context(
    kin: Kinematics, routines: tuple[PreparedRoutine, ...], dyn: Dynamics | None = None,
    ident: Identification | None = None,
) -> dict[str, Any]:
    """The CasADi target's context: :func:`~derive.codegen.casadi_target.casadi_context` and
    :func:`casadi_ik_view`."""
    return {**casadi_context(kin, routines, dyn, ident), **casadi_ik_view(kin)}


def ik_summary(robot: Robot) -> str:
    """The line ``derive show`` prints: ``Inverse kinematics: closed form: …`` or the reason
    there is none (``Inverse kinematics: no closed form: …``)."""
    ik = closed_form_ik(derive_kinematics(robot))
    return "Inverse kinematics: " + (ik.reason if isinstance(ik, NoClosedForm) else ik.summary)


def _prepared(robot: Robot, ik: ClosedFormIk) -> IkCode:
    unit = robot.length_unit
    arguments = [Argument("pose", ik.pose, f"top three rows of the last frame's pose, {unit}")]
    if ik.free is not None:
        arguments.append(Argument("free", (ik.free,), f"the value of {ik.free_joint}"))
    distinct: list[sp.Expr] = []
    rows: list[tuple[int, ...] | None] = []
    for conditions in ik.conditions:
        indices: list[int] = []
        never = False
        for condition in conditions:
            condition = sp.sympify(condition)
            if condition.is_number:
                never = never or bool(condition < 0)
                continue
            if condition not in distinct:
                distinct.append(condition)
            indices.append(distinct.index(condition))
        rows.append(None if never else tuple(indices))
    routine = Routine(
        name=ROUTINE_NAME,
        summary="Every closed-form solution q of forward(q) = pose.",
        arguments=tuple(arguments),
        outputs=(
            Output("solutions", (ik.solutions, len(ik.joints)),
                   tuple(entry for row in ik.rows for entry in row),
                   "one joint configuration per row, NaN where the branch is not real"),
            Output("conditions", (len(distinct),), tuple(distinct),
                   "a row is real where all its conditions are >= 0"),
        ),
        # A definition is needed for _prepare_definitions' path (the program's own order).
        definitions=ik.definitions or ((sp.Symbol("_ik_unused"), sp.Integer(0)),),
    )
    return IkCode(ik=ik, prepared=prepare(routine, {}), rows=tuple(rows))


def _docstring_lines(robot: Robot, code: IkCode) -> dict[str, Any]:
    """Words both modules' docstrings share."""
    ik = code.ik
    free_type = next(j.type for j in robot.moving_joints if j.name == ik.free_joint) \
        if ik.free_joint else None
    return {
        "solutions": code.solutions,
        "free_joint": repr(ik.free_joint),
        "free_joint_name": ik.free_joint,
        "free_unit": "rad" if free_type is JointType.REVOLUTE else robot.length_unit,
        "summary": python_text(ik.summary),
        "controls": ik.controls,
        "windows": _window_text(robot, ik),
    }


def _window_text(robot: Robot, ik: ClosedFormIk) -> str:
    """Which angles are not in (−pi, pi], for the docstring ("" when all are)."""
    import math

    moved = [
        f"{name} in ({low:.6g}, {low + 2 * math.pi:.6g}]"
        for name, low in zip(ik.joints, ik.windows, strict=True)
        if low is not None and abs(low + math.pi) > 1e-12
    ]
    return ", ".join(moved)


def numpy_ik_view(kin: Kinematics) -> dict[str, Any]:
    """``ik`` (the NumPy template's view of ``inverse_kinematics``, or None) and
    ``ik_reason`` (the one-line reason there is none, or None)."""
    code = inverse_kinematics_code(kin)
    if isinstance(code, NoClosedForm):
        return {"ik": None, "ik_reason": python_text(code.reason)}
    printer, scalar = _NumpyIkPrinter(), _MathIkPrinter()
    prepared = code.prepared
    solutions, conditions = prepared.outputs
    dof = code.dof
    used = prepared.used_symbols
    pose, *free = prepared.routine.arguments
    unpack = [(printer.doprint(symbol), index) for index, symbol in enumerate(pose.symbols)
              if symbol in used]
    free_used = bool(free) and free[0].symbols[0] in used
    scalar_rows, block_rows = [], []
    for row, needed in enumerate(code.rows):
        entries = solutions.entries[row * dof:(row + 1) * dof]
        values = ", ".join(scalar.doprint(entry) for entry in entries)
        if needed is None:
            scalar_rows.append("_IK_NAN_ROW,")
            block_rows.append(f"solutions[:, {row}] = numpy.nan")
            continue
        tests = [f"_c{index} >= 0.0" for index in needed]
        scalar_rows.append(f"({values},)" + (f" if {' and '.join(tests)} else _IK_NAN_ROW,"
                                               if tests else ","))
        block_rows += [f"solutions[:, {row}, {column}] = {printer.doprint(entry)}"
                       for column, entry in enumerate(entries)]
        if tests:
            real = " & ".join(f"({test})" for test in tests)
            block_rows.append(f"solutions[~({real}), {row}] = numpy.nan")
    return {
        "ik": {
            **_docstring_lines(kin.robot, code),
            "has_free": bool(free),
            "block_size": block_size(code.solutions * dof),
            "scalar_unpack": [f"{name} = pose[{index // 4}][{index % 4}]" for name, index in unpack]
            + ([f"{printer.doprint(free[0].symbols[0])} = free"] if free_used else []),
            "block_unpack": [f"{name} = pose[:, {index // 4}, {index % 4}]" for name, index in unpack]
            + ([f"{printer.doprint(free[0].symbols[0])} = free"] if free_used else []),
            "scalar_intermediates": [f"{scalar.doprint(s)} = {scalar.doprint(e)}"
                                     for s, e in prepared.intermediates]
            + [f"_c{k} = {scalar.doprint(e)}" for k, e in enumerate(conditions.entries)],
            "block_intermediates": [f"{printer.doprint(s)} = {printer.doprint(e)}"
                                    for s, e in prepared.intermediates]
            + [f"_c{k} = {printer.doprint(e)}" for k, e in enumerate(conditions.entries)],
            "scalar_rows": scalar_rows,
            "block_rows": block_rows,
        },
        "ik_reason": None,
    }


def casadi_ik_view(kin: Kinematics) -> dict[str, Any]:
    """``ik`` (the CasADi template's view of ``inverse_kinematics``, or None) and
    ``ik_reason``."""
    code = inverse_kinematics_code(kin)
    if isinstance(code, NoClosedForm):
        return {"ik": None, "ik_reason": python_text(code.reason)}
    printer = _CasadiIkPrinter()
    prepared = code.prepared
    solutions, conditions = prepared.outputs
    dof = code.dof
    used = prepared.used_symbols
    pose, *free = prepared.routine.arguments
    unpack = [f"{printer.doprint(symbol)} = pose[{index // 4}, {index % 4}]"
              for index, symbol in enumerate(pose.symbols) if symbol in used]
    if free and free[0].symbols[0] in used:
        unpack.append(f"{printer.doprint(free[0].symbols[0])} = free")
    assignments = []
    for row, needed in enumerate(code.rows):
        entries = solutions.entries[row * dof:(row + 1) * dof]
        if needed is None:
            assignments += [f"_solutions[{row}, {column}] = _NAN" for column in range(dof)]
            continue
        tests = [f"_c{index} >= 0.0" for index in needed]
        real = tests[0] if tests else ""
        for test in tests[1:]:
            real = f"casadi.logic_and({real}, {test})"
        if tests:
            assignments.append(f"_real = {real}")
        for column, entry in enumerate(entries):
            text = printer.doprint(entry)
            assignments.append(f"_solutions[{row}, {column}] = "
                               + (f"casadi.if_else(_real, {text}, _NAN)" if tests else text))
    return {
        "ik": {
            **_docstring_lines(kin.robot, code),
            "has_free": bool(free),
            "unpack": unpack,
            "intermediates": [f"{printer.doprint(s)} = {printer.doprint(e)}"
                              for s, e in prepared.intermediates]
            + [f"_c{k} = {printer.doprint(e)}" for k, e in enumerate(conditions.entries)],
            "assignments": assignments,
        },
        "ik_reason": None,
    }


def _square_root(printer: Any, expr: sp.Pow, function: str) -> str | None:
    """``function(base)`` for a power 0.5 and ``(1.0/function(base))`` for −0.5 (``prepare``
    makes the exponent a float), so that every target takes the same correctly rounded square
    root (and none a general power)."""
    if expr.exp.is_Float and float(expr.exp) == 0.5:
        return f"{function}({printer.doprint(expr.base)})"
    if expr.exp.is_Float and float(expr.exp) == -0.5:
        return f"(1.0/{function}({printer.doprint(expr.base)}))"
    return None


class _NumpyIkPrinter(NumpyKinematicsPrinter):
    """The NumPy printer with ``Max`` as ``numpy.maximum`` (no functools in the module)."""

    def _print_Max(self, expr: sp.Max) -> str:
        return self._expand_fold_binary_op("numpy.maximum", expr.args)

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        return _square_root(self, expr, "numpy.sqrt") or super()._print_Pow(expr, rational)


class _MathIkPrinter(MathKinematicsPrinter):
    """The scalar printer; ``Max`` is Python's ``max`` (as PythonCodePrinter prints it)."""

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        return _square_root(self, expr, "math.sqrt") or super()._print_Pow(expr, rational)


class _CasadiIkPrinter(CasadiPrinter):
    """The CasADi printer with a power 0.5 as ``casadi.sqrt``."""

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        return _square_root(self, expr, "casadi.sqrt") or super()._print_Pow(expr, rational)
