"""Partial derivatives of the recorded dynamics: ∂τ/∂q and ∂τ/∂q̇ by forward mode through
the Newton–Euler definitions.

:func:`inverse_dynamics_partials` differentiates the definitions of
:attr:`~derive.symbolic.dynamics.Dynamics.inverse_dynamics` in one forward sweep that carries,
for every intermediate symbol, its derivative along each of the 2·DOF directions (q₁ … q_n,
q̇₁ … q̇_n) it depends on: ∂e/∂s is taken once per (definition, symbol) pair and reused for
every direction, and every non-trivial derivative is recorded as a new intermediate, so the
result stays a recursion (about 2·DOF times the Newton–Euler graph before CSE, less in
practice: a joint moves only the links after it). Derivatives are with respect to the
module's inputs, in the file's units (a prismatic joint's column is per length unit, not per
metre). Coulomb friction's ``sign(q̇)`` is differentiated as 0 (its derivative almost
everywhere; at q̇ = 0 τ has no derivative in q̇).

The forward dynamics' derivatives follow from these by the implicit function theorem, as
Pinocchio's ``computeABADerivatives`` does: with q̈ = FD(q, q̇, τ) and τ = ID(q, q̇, q̈),
∂q̈/∂x = −(∂τ/∂q̈)⁻¹ ∂τ/∂x for x = q, q̇ and ∂q̈/∂τ = (∂τ/∂q̈)⁻¹, with ∂τ/∂q̈ = M diag(s)
(s = SI_SCALE) — no differentiation through the LDLᵀ solve.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from derive.symbolic import budget
from derive.symbolic.dynamics import Dynamics, Quantity
from derive.symbolic.recorder import Definition, is_trivial


def inverse_dynamics_partials(dyn: Dynamics) -> Quantity:
    """[∂τ/∂q, ∂τ/∂q̇] of ``dyn.inverse_dynamics``, shape (2, DOF, DOF), row-major: entry
    (0, i, j) is ∂τ_i/∂q_j and (1, i, j) is ∂τ_i/∂q̇_j (N·m or N per rad or length unit, per
    s for q̇), written in the inverse dynamics' definitions and new ones ``_dtau_<k>``."""
    quantity = dyn.inverse_dynamics
    return partials(quantity, (*dyn.q, *dyn.qd), "dtau", stacks=2)


def partials(quantity: Quantity, variables: Sequence[sp.Symbol], prefix: str,
             stacks: int = 1) -> Quantity:
    """∂entries/∂variables of a vector ``quantity`` through its definitions, forward mode.

    Returns a Quantity of shape (n, len(variables)) for ``stacks`` = 1, else (stacks, n,
    len(variables) // stacks) — for ``stacks`` = 2, the Jacobian in the first half of
    ``variables`` then in the second — whose definitions
    are ``quantity``'s followed by the derivatives' (symbols ``_<prefix>_<k>``).
    """
    index = {variable: position for position, variable in enumerate(variables)}
    gradients: dict[sp.Symbol, dict[int, sp.Expr]] = {
        variable: {position: sp.Integer(1)} for variable, position in index.items()}
    definitions: list[Definition] = list(quantity.definitions)
    counter = iter(range(10**9))

    def record(expression: sp.Expr) -> sp.Expr:
        if is_trivial(expression):
            return expression
        symbol = sp.Symbol(f"_{prefix}_{next(counter)}", real=True)
        definitions.append((symbol, expression))
        return symbol

    def gradient(expression: sp.Expr) -> dict[int, sp.Expr]:
        terms: dict[int, list[sp.Expr]] = {}
        for symbol in sorted(expression.free_symbols, key=sp.default_sort_key):
            inner = gradients.get(symbol)
            if not inner:
                continue
            outer = _derivative(expression, symbol)
            if outer == 0:
                continue
            outer = record(outer) if len(inner) > 1 else outer
            for position, value in inner.items():
                terms.setdefault(position, []).append(outer * value)
        result = {}
        for position in sorted(terms):
            value = sp.Add(*terms[position])
            if value != 0:
                result[position] = record(value)
        return result

    for number, (symbol, expression) in enumerate(quantity.definitions):
        if number % 500 == 0:
            budget.check(f"the derivatives of {prefix}")
        value = gradient(expression)
        if value:
            gradients[symbol] = value
    rows = [gradient(sp.sympify(entry)) for entry in quantity.entries]
    count = len(variables)
    width = count // stacks
    entries = [rows[row].get(stack * width + column, sp.Integer(0))
               for stack in range(stacks) for row in range(len(rows)) for column in range(width)]
    shape = (stacks, len(rows), width) if stacks > 1 else (len(rows), count)
    return Quantity(shape=shape, entries=tuple(entries), definitions=tuple(definitions))


def _derivative(expression: sp.Expr, symbol: sp.Symbol) -> sp.Expr:
    """∂expression/∂symbol with sign's derivative (2 δ(x)) taken as 0, its value almost
    everywhere."""
    value = sp.diff(expression, symbol)
    if value.has(sp.DiracDelta):
        value = value.replace(lambda node: isinstance(node, sp.DiracDelta), lambda node: sp.Integer(0))
    return value
