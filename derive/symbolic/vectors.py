"""3-vectors as tuples of SymPy expressions: the algebra of the Newton–Euler recursions.

Tuples rather than ``sympy.Matrix`` keep every operation a plain ``Add``/``Mul`` of the
entries, in a fixed order, so the recorded definitions (and the generated code) are the same
bytes on every run.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

Vector = tuple[sp.Expr, sp.Expr, sp.Expr]


def zero() -> Vector:
    return (sp.Integer(0), sp.Integer(0), sp.Integer(0))


def unit(axis: int) -> Vector:
    """The unit vector along axis 0, 1 or 2."""
    x, y, z = (sp.Integer(1 if i == axis else 0) for i in range(3))
    return (x, y, z)


def add(*vectors: Sequence[sp.Expr]) -> Vector:
    x, y, z = (sp.Add(*components) for components in zip(*vectors, strict=True))
    return (x, y, z)


def scaled(vector: Sequence[sp.Expr], factor: sp.Expr) -> Vector:
    return (vector[0] * factor, vector[1] * factor, vector[2] * factor)


def dot(a: Sequence[sp.Expr], b: Sequence[sp.Expr]) -> sp.Expr:
    return sp.Add(*(x * y for x, y in zip(a, b, strict=True)))


def cross(a: Sequence[sp.Expr], b: Sequence[sp.Expr]) -> Vector:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def matrix_times(matrix: sp.Matrix, vector: Sequence[sp.Expr]) -> Vector:
    """``matrix @ vector`` for a 3×3 matrix, row by row."""
    x, y, z = (dot(matrix[row, :], vector) for row in range(3))
    return (x, y, z)


def matrix_transpose_times(matrix: sp.Matrix, vector: Sequence[sp.Expr]) -> Vector:
    """``matrix.T @ vector`` for a 3×3 matrix, column by column."""
    x, y, z = (dot(matrix[:, column], vector) for column in range(3))
    return (x, y, z)
