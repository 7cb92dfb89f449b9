"""A straight-line program of closed-form inverse kinematics, and the subproblems it is built of.

The program is a list of definitions ``(symbol, expression)``, each in the pose entries, the
free joint's value and earlier symbols, in evaluation order (as
:class:`derive.codegen.spec.Routine` holds them). Every angle comes from one ``atan2`` and
every square root of a quantity that may be negative is taken of ``Max(d, 0)``, its
``condition`` recorded: a branch is real only where all its conditions are ≥ 0. A rotation by
an angle θ = atan2(y, x) of the program takes its cosine and sine as x / r and y / r
(r = √(x² + y²), :meth:`Program.turn`): no sine or cosine is evaluated, and an expression
written twice is named once (:meth:`Program.name`), so branches share their common terms.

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

# Added to x in θ = atan2(y, x) when θ's cosine and sine are needed: where x = y = 0 (a
# singular configuration) θ = 0 and (cos θ, sin θ) = (1, 0) whatever the signs of the zeros;
# elsewhere (|x| or |y| above ~1e-134) it changes nothing, x + ANGLE_GUARD being x.
# ANGLE_GUARD² is still a normal double.
ANGLE_GUARD = 1e-150


class Program:
    """The definitions of one inverse-kinematics solution, built step by step.

    Symbols are ``_ik0, _ik1, …`` (names no robot file can use: they start with ``_``).
    """

    def __init__(self) -> None:
        self.definitions: list[tuple[sp.Symbol, sp.Expr]] = []
        self._names = (sp.Symbol(f"_ik{index}", real=True) for index in itertools.count())
        self._principal: set[sp.Symbol] = set()  # the symbols defined by an atan2
        self._named: dict[sp.Expr, sp.Symbol] = {}  # expression → its symbol
        self._cosine_sine: dict[sp.Expr, tuple[sp.Expr, sp.Expr]] = {}  # angle → (cos, sin)
        # angle → (y, x), never both 0, with (cos, sin) = (x, y) / √(x² + y²)
        self._directions: dict[sp.Expr, tuple[sp.Expr, sp.Expr]] = {}

    def name(self, expression: sp.Expr) -> sp.Expr:
        """``expression`` itself if it is a number or a symbol, else its symbol: a new one,
        or the one an equal expression got before."""
        expression = sp.sympify(expression)
        if expression.is_Atom or (-expression).is_Atom:
            return expression
        known = self._named.get(expression)
        if known is not None:
            return known
        symbol = next(self._names)
        self.definitions.append((symbol, expression))
        self._named[expression] = symbol
        if isinstance(expression, sp.atan2):
            self._principal.add(symbol)
        return symbol

    def cosine_sine(self, angle: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
        """(cos, sin) of ``angle``, named. For an angle θ = atan2(y, x) of the program:
        x' = x + ANGLE_GUARD, r = √(x'² + y²), (x' / r, y / r), and θ's definition becomes
        atan2(y, x') (the same angle, 0 where x = y = 0); for an angle of
        :meth:`cosine_angles` with a fixed phase (x, y) / √(x² + y²); for any other angle cos
        and sin."""
        if angle in self._cosine_sine:
            return self._cosine_sine[angle]
        if angle in self._directions:
            y, x = self._directions[angle]
            inverse = self.name(1 / sp.sqrt(x * x + y * y))
            pair = (self.name(x * inverse), self.name(y * inverse))
        elif angle not in self._principal:
            pair = (self.name(sp.cos(angle)), self.name(sp.sin(angle)))
        else:
            index = next(k for k, (symbol, _) in enumerate(self.definitions) if symbol == angle)
            y, x = self.definitions[index][1].args
            tail = self.definitions[index:]
            del self.definitions[index:]
            across = self.name(x + sp.Float(ANGLE_GUARD, 17))
            inverse = self.name(1 / sp.sqrt(across * across + y * y))
            pair = (self.name(across * inverse), self.name(y * inverse))
            self.definitions.append((angle, sp.atan2(y, across)))
            self.definitions += tail[1:]
        self._cosine_sine[angle] = pair
        return pair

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
        return self.vector(rotation(direction, *self.cosine_sine(angle)))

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
        Where A and B are numbers (h and p fixed, as for an elbow or a wrist), θ = φ ± ψ with
        the constant φ = atan2(B, A) and ψ = atan2(s, e): one atan2 for both.
        Returns ((θ₊, θ₋), condition), both θ in (−π, π] (φ ± ψ only up to a multiple of 2π).
        """
        along = h.dot(axis) * axis.dot(p)
        a_value, b_value = sp.sympify(h.dot(p) - along), sp.sympify(h.dot(axis.cross(p)))
        a, b = self.name(a_value), self.name(b_value)
        e = self.name(d - along)
        radius = self.name(a * a + b * b)
        root = self.name(sp.sqrt(sp.Max(radius - e * e, 0)))
        condition = (1 + DISCRIMINANT_SLACK) * radius - e * e
        directions = [(b * e + sign * a * root, a * e - sign * b * root) for sign in (1, -1)]
        if a_value.is_number and b_value.is_number and bool(a_value**2 + b_value**2 > 0):
            phase, spread = sp.atan2(b_value, a_value), self.name(sp.atan2(root, e))
            angles = tuple(self.name(phase + sign * spread) for sign in (1, -1))
            # x² + y² ≥ (A² + B²) min(A² + B², e²) > 0: e = 0 leaves s² = A² + B².
            for angle, direction in zip(angles, directions, strict=True):
                self._directions.setdefault(angle, direction)
        else:
            angles = tuple(self.name(sp.atan2(y, x)) for y, x in directions)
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
