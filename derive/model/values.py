"""The reading of one robot file's values: names, parameters, constants, angles, placements."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from enum import Enum
from typing import Any

import sympy as sp

from derive.model.expression import (
    EXACT_FALLBACK_DIGITS,
    MAX_DIGITS,
    MAX_EXACT_OPERATIONS,
    ExpressionError,
    expression_cost,
    number_from_toml,
    parse_expression,
)
from derive.model.names import name_problem
from derive.model.records import AngleUnit, Convention, Parameter, Placement, RobotFileError, Source
from derive.model.snapping import SNAP_STEPS, snap
from derive.model.text import control_character, escaped, shown

PLACEMENT_FIELDS = ("xyz", "rpy")


class FieldReader:
    """One robot file's context (source, units, names, parameters) and the checked reading
    of its values; every :meth:`fail` names the file and the place."""

    def __init__(self, source: Source, notes: Iterable[str] = ()) -> None:
        self.source = source
        self.names: dict[str, str] = {}  # name -> where it was defined
        self.symbols: dict[str, sp.Symbol] = {}
        self.defaults: dict[sp.Symbol, sp.Expr] = {}
        self.angle_unit = AngleUnit.DEG
        self.convention = Convention.STANDARD
        self.notes: list[str] = list(notes)
        self.costs: dict[sp.Symbol, Any] = {}  # of each parameter's default, see parameters
        self.numeric: dict[sp.Symbol, sp.Float] = {}  # each parameter's default as a float

    def fail(self, where: str, message: str) -> RobotFileError:
        path = escaped(self.source.path, None)
        return RobotFileError(f"{path}: {where}: {message}" if where else f"{path}: {message}")

    def reject_unknown(self, table: Mapping[str, Any], allowed: Any, where: str) -> None:
        for key in table:
            if key not in allowed:
                raise self.fail(where, f"unknown field {shown(key)}; expected one of: "
                                + ", ".join(allowed))

    def text(self, value: Any, where: str) -> str:
        """A free-text field: one line of at most 200 characters, no control characters."""
        if not isinstance(value, str):
            raise self.fail(where, f"expected a string, got {shown(value)}")
        if len(value) > 200 or control_character(value):
            raise self.fail(where, "expected one line of at most 200 printable characters, "
                            f"got {shown(value)}")
        return value

    def choice(self, value: Any, enum: type[Enum], where: str) -> Any:
        options = [member.value for member in enum]  # type: ignore[attr-defined]
        if not isinstance(value, str) or value not in options:
            raise self.fail(where, "expected one of " + ", ".join(repr(o) for o in options)
                            + f", got {shown(value)}")
        return enum(value)

    def identifier(self, value: Any, where: str, kind: str) -> str:
        """A new joint or parameter name (see :func:`derive.model.names.name_problem`)."""
        if not isinstance(value, str):
            raise self.fail(where, f"expected a {kind} name (a string), got {shown(value)}")
        problem = name_problem(value)
        if problem:
            raise self.fail(where, f"expected {problem.expected}, got {shown(value)}")
        if value in self.names:
            raise self.fail(where, f"expected a unique name, {value!r} is already {self.names[value]}")
        return value

    def parameters(self, table: Any) -> tuple[Parameter, ...]:
        """The ``[parameters]`` table, each default checked and defined for later fields."""
        if not isinstance(table, dict):
            raise self.fail("[parameters]", f"expected a table of name = value, got {shown(table)}")
        # A default is kept exact while, written out with the earlier defaults in it, it stays
        # small; a larger one (nested radicals over parameters double per parameter) becomes a
        # float, so that no later check or printer walks an exponentially large tree.
        parameters = []
        for name, raw in table.items():
            where = f"parameter {shown(name)}"
            self.identifier(name, where, "parameter")
            value = self.constant(raw, where)
            if expression_cost(value, self.costs).operations <= MAX_EXACT_OPERATIONS:
                value = value.xreplace(self.defaults)
                number = sp.Float(sp.N(value, EXACT_FALLBACK_DIGITS), EXACT_FALLBACK_DIGITS)
            else:
                value = number = sp.Float(sp.N(value.xreplace(self.numeric), EXACT_FALLBACK_DIGITS),
                                          EXACT_FALLBACK_DIGITS)
            symbol = sp.Symbol(name, real=True)
            self.names[name] = "a parameter"
            self.symbols[name] = symbol
            self.defaults[symbol] = value
            self.numeric[symbol] = number
            self.costs[symbol] = expression_cost(value)
            parameters.append(Parameter(name=name, symbol=symbol, value=value))
        return tuple(parameters)

    def constant(self, raw: Any, where: str) -> sp.Expr:
        """A number or expression of the parameters, finite, real and of magnitude <= 1e12."""
        try:
            if isinstance(raw, str):
                value = parse_expression(raw, self.symbols, allow_pi=self.angle_unit is AngleUnit.RAD)
            else:
                value = number_from_toml(raw)
        except ExpressionError as error:
            raise self.fail(where, str(error)) from None
        # Measured before the parameters' values are put in (which could compute huge powers).
        cost = expression_cost(value, self.costs)
        if cost.digits > MAX_DIGITS:
            raise self.fail(where, f"expected exact numbers of at most {MAX_DIGITS} digits with "
                                   f"the parameters' values put in, {shown(raw)} needs about "
                                   f"{cost.digits:.0f}")
        exact = cost.operations <= MAX_EXACT_OPERATIONS
        numeric = value.xreplace(self.defaults if exact else self.numeric)
        try:
            number = complex(sp.N(numeric, 20))
        except (TypeError, ValueError, OverflowError, ArithmeticError):
            number = complex(math.nan)
        if not (number.imag == 0 and math.isfinite(number.real)) or abs(number.real) > 1e12:
            raise self.fail(where, "expected a finite real value of magnitude at most 1e12, "
                            f"got {shown(raw)}")
        return value

    def numeric_value(self, value: sp.Expr) -> float:
        """The value of an expression with every parameter at its default."""
        return float(value.xreplace(self.defaults))

    def field_value(self, raw: Any, where: str, *, is_angle: bool, snap_angle: bool = False) -> sp.Expr:
        """A field's exact value in radians or the length unit. With ``snap_angle``, an angle
        written as a decimal number of radians near a multiple of π/12 (1.5707963, the
        toolbox's 1.5707963267948966) becomes that multiple (see :mod:`derive.model.snapping`),
        noted, so closed forms stay exact and short."""
        value = self.constant(raw, where)
        if is_angle and self.angle_unit is AngleUnit.DEG:
            return value * sp.pi / 180
        found = snap(raw) if is_angle and snap_angle and isinstance(raw, float) else None
        if found is None:
            return value
        if found.noted:
            self.notes.append(f"{where}: {raw!r} snapped to {found.text}")
        return found.steps * sp.pi / SNAP_STEPS

    def placement(self, table: Any, where: str, allowed: tuple[str, ...]) -> Placement | None:
        """xyz and rpy of [base], [tool] or a joint's origin (None when the table is absent)."""
        if table is None:
            return None
        if not isinstance(table, dict):
            raise self.fail(where, f"expected a table with xyz and rpy, got {shown(table)}")
        self.reject_unknown(table, allowed, where)

        def triple(key: str, is_angle: bool) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
            raw = table.get(key, [0, 0, 0])
            if not isinstance(raw, list) or len(raw) != 3:
                raise self.fail(f"{where}: field '{key}'", f"expected [x, y, z], got {shown(raw)}")
            x, y, z = (self.field_value(value, f"{where}: field '{key}'", is_angle=is_angle,
                                        snap_angle=True) for value in raw)
            return (x, y, z)

        return Placement(xyz=triple("xyz", False), rpy=triple("rpy", True))
