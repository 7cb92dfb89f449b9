"""Craig's factoring of the write-up's closed forms: ``c_1 (a_2 c_2 + a_3 c_{23}) - d_3 s_1``."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import sympy as sp

from derive.symbolic.kinematics import expanded_terms_bound, operation_count

FACTOR_EXPAND_MAX_TERMS = 64  # a sum whose expansion may be longer is factored as it is only


def trig_factored(expr: sp.Expr, joint_order: Sequence[sp.Symbol] = ()) -> sp.Expr:
    """``expr`` with the sine or cosine most of a sum's terms share taken out, repeatedly,
    as Craig writes ``p_x = c_1 (a_2 c_2 + a_3 c_{23} - d_4 s_{23}) - d_3 s_1`` and
    ``r_11 = c_1 (c_{23} (c_4 c_5 c_6 - s_4 s_6) - s_{23} s_5 c_6) + s_1 (…)``: of equally
    shared factors the earliest joint's, a cosine before a sine. A sum is factored as it is
    and, when its expansion has at most ``FACTOR_EXPAND_MAX_TERMS`` terms, from that
    expansion too (so the UR5's J_21 factors as its J_11 does, whatever grouping the
    derivation left); the shortest form (fewest operations) is kept, ``expr`` itself on a
    tie. Products and other expressions are factored inside.

    Example:
        >>> q1, q2, a, b = sp.symbols("q1 q2 a b", real=True)
        >>> trig_factored(a * sp.cos(q1) * sp.cos(q2) + b * sp.cos(q1) - a * sp.sin(q1), [q1, q2])
        -a*sin(q1) + (a*cos(q2) + b)*cos(q1)
    """
    position = {symbol: index for index, symbol in enumerate(joint_order)}
    memo: dict[sp.Expr, sp.Expr] = {}

    def key(function: sp.Expr) -> tuple[Any, ...]:
        joints = [position.get(s, len(position)) for s in function.args[0].free_symbols]
        return (min(joints, default=len(position)), isinstance(function, sp.sin),
                sp.default_sort_key(function))

    def factored(expr: sp.Expr) -> sp.Expr:
        if expr in memo:
            return memo[expr]
        if expr.is_Add:
            result = _factored_sum(expr, key, factored)
        elif expr.is_Mul:
            result = sp.Mul(*(factored(arg) for arg in expr.args))
        else:
            result = expr
        memo[expr] = result
        return result

    candidates = [expr, factored(expr)]
    if expr.is_Add and expanded_terms_bound(expr, FACTOR_EXPAND_MAX_TERMS) <= FACTOR_EXPAND_MAX_TERMS:
        candidates.append(factored(sp.expand(expr)))  # so that mirrored entries factor alike
    return min(candidates, key=operation_count)  # the first of the shortest


def _factored_sum(expr: sp.Add, key: Any, factored: Any) -> sp.Expr:
    terms = sp.Add.make_args(expr)
    counts: dict[sp.Expr, int] = {}
    for term in terms:
        for factor in set(sp.Mul.make_args(term)):
            if isinstance(factor, sp.cos | sp.sin):
                counts[factor] = counts.get(factor, 0) + 1
    shared = sorted((factor for factor, count in counts.items() if count > 1),
                    key=lambda factor: (-counts[factor], key(factor)))
    if not shared:
        return expr
    factor = shared[0]
    inside = [term / factor for term in terms if factor in sp.Mul.make_args(term)]
    outside = [term for term in terms if factor not in sp.Mul.make_args(term)]
    # and the symbols all of them share: a_2 c_{12} (q̇_1 + q̇_2), not c_{12} (a_2 q̇_1 + a_2 q̇_2)
    common = set.intersection(*({f for f in sp.Mul.make_args(term) if f.is_Symbol}
                                for term in inside))
    common_factor = sp.Mul(*sorted(common, key=sp.default_sort_key))
    inner = sp.Add(*(term / common_factor for term in inside))
    return factor * common_factor * factored(inner) + factored(sp.Add(*outside))
