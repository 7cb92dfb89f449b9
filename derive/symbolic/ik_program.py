"""A straight-line program of closed-form inverse kinematics, and the subproblems it is built of.

The program is a list of definitions ``(symbol, expression)``, each in the pose entries, the
free joint's value and earlier symbols, in evaluation order (as
:class:`derive.codegen.spec.Routine` holds them). Every angle comes from one ``atan2`` and
every square root of a quantity that may be negative is taken of ``Max(d, 0)``, its
``condition`` recorded: a branch is real only where all its conditions are ≥ 0.

The subproblems are Paden–Kahan's (Murray, Li and Sastry, §3.3; the forms of Elias and Wen,
"IK-Geo", arXiv:2211.05737), written so that no division by a pose-dependent quantity occurs:

- subproblem 1, :meth:`Program.rotation_angle`: θ with rot(k, θ) p = q;
- subproblem 4, :meth:`Program.cosine_angles`: θ with hᵀ rot(k, θ) p = d, two branches;
  subproblem 3 (‖rot(k, θ) p − q‖ = δ) is subproblem 4 with h = q and
  d = (‖p‖² + ‖q‖² − δ²) / 2, and subproblem 2 is subproblem 4 followed by subproblem 1.
"""

from __future__ import annotations

import itertools
import math

import sympy as sp

from derive.symbolic.ik_geometry import rotation

# A branch is real where its discriminant is ≥ −DISCRIMINANT_SLACK × its scale: a reachable
# pose on a boundary (a double root) is not lost to rounding.
DISCRIMINANT_SLACK = 1e-12


class Program:
    """The definitions of one inverse-kinematics solution, built step by step.

    Symbols are ``_ik0, _ik1, …`` (names no robot file can use: they start with ``_``).
    """

    def __init__(self) -> None:
        self.definitions: list[tuple[sp.Symbol, sp.Expr]] = []
        self._names = (sp.Symbol(f"_ik{index}", real=True) for index in itertools.count())
        self._principal: set[sp.Symbol] = set()  # the symbols defined by an atan2

    def name(self, expression: sp.Expr) -> sp.Expr:
        """``expression`` itself if it is a number or a symbol, else a new symbol for it."""
        expression = sp.sympify(expression)
        if expression.is_Atom or (-expression).is_Atom:
            return expression
        symbol = next(self._names)
        self.definitions.append((symbol, expression))
        if isinstance(expression, sp.atan2):
            self._principal.add(symbol)
        return symbol

    def wrapped(self, angle: sp.Expr, lowest: float) -> sp.Expr:
        """``angle`` moved by a multiple of 2π into (lowest, lowest + 2π]: a no-op for an
        ``atan2`` into (−π, π]."""
        if lowest == -math.pi and angle in self._principal:
            return angle
        turns = sp.ceiling((angle - sp.Float(lowest, 17)) / (2 * sp.pi) - 1)
        return self.name(angle - 2 * sp.pi * turns)

    def vector(self, matrix: sp.Matrix) -> sp.Matrix:
        """``matrix`` with every entry named (:meth:`name`)."""
        return matrix.applyfunc(self.name)

    def turn(self, direction: sp.Matrix, angle: sp.Expr) -> sp.Matrix:
        """3×3 rotation about the unit ``direction`` by ``angle``, its entries named."""
        return self.vector(rotation(direction, self.name(sp.cos(angle)), self.name(sp.sin(angle))))

    def rotation_angle(self, axis: sp.Matrix, start: sp.Matrix, end: sp.Matrix) -> sp.Expr:
        """Subproblem 1: θ with rot(``axis``, θ) ``start`` = ``end`` (3×1 each, axis a unit
        vector), in (−π, π]; the components of ``start`` and ``end`` across the axis decide it,
        and where they vanish (a singular configuration) θ = atan2(0, 0) = 0."""
        along = axis.dot(start) * axis.dot(end)
        return self.name(
            sp.atan2(self.name(axis.dot(start.cross(end))), self.name(start.dot(end) - along))
        )

    def cosine_angles(
        self, h: sp.Matrix, axis: sp.Matrix, p: sp.Matrix, d: sp.Expr
    ) -> tuple[tuple[sp.Expr, sp.Expr], sp.Expr]:
        """Subproblem 4: the two θ with hᵀ rot(``axis``, θ) p = d, and the condition for them
        to be real.

        hᵀ rot(k, θ) p = A cos θ + B sin θ + (h·k)(k·p) with A = h·p − (h·k)(k·p) and
        B = h·(k × p); with e = d − (h·k)(k·p) and s = √(A² + B² − e²),
        (cos θ, sin θ) = (A e ∓ B s, B e ± A s) / (A² + B²), so θ = atan2(B e ± A s, A e ∓ B s).
        Returns ((θ₊, θ₋), condition), both θ in (−π, π].
        """
        along = h.dot(axis) * axis.dot(p)
        a, b = self.name(h.dot(p) - along), self.name(h.dot(axis.cross(p)))
        e = self.name(d - along)
        radius = self.name(a * a + b * b)
        root = self.name(sp.sqrt(sp.Max(radius - e * e, 0)))
        condition = (1 + DISCRIMINANT_SLACK) * radius - e * e
        angles = tuple(
            self.name(sp.atan2(b * e + sign * a * root, a * e - sign * b * root))
            for sign in (1, -1)
        )
        return (angles[0], angles[1]), self.name(condition)

    def distance_angles(
        self, axis: sp.Matrix, p: sp.Matrix, q: sp.Matrix, distance_squared: sp.Expr
    ) -> tuple[tuple[sp.Expr, sp.Expr], sp.Expr]:
        """Subproblem 3: the two θ with ‖rot(``axis``, θ) p − q‖² = ``distance_squared``,
        and their condition (see :meth:`cosine_angles`)."""
        return self.cosine_angles(q, axis, p, (p.dot(p) + q.dot(q) - distance_squared) / 2)

    def quadratic_roots(self, b: sp.Expr, c: sp.Expr) -> tuple[tuple[sp.Expr, sp.Expr], sp.Expr]:
        """The roots x = −b ± √(b² − c) of x² + 2 b x + c = 0, and their condition."""
        b, c = self.name(b), self.name(c)
        root = self.name(sp.sqrt(sp.Max(b * b - c, 0)))
        condition = self.name((1 + DISCRIMINANT_SLACK) * b * b - c)
        return (self.name(-b + root), self.name(-b - root)), condition
