"""C of a mass matrix of trig polynomials through its Christoffel symbols, in polynomial arithmetic.

The base-parameter write-up's M is an expanded polynomial in the base parameters, the DH
lengths and the sines and cosines of single joint angles (``sin² q`` reduced to
``1 − cos² q``). Its Christoffel symbols are polynomials of the same kind; computed in a
SymPy polynomial ring (``sring``) they take seconds where expanding SymPy sums took
minutes for the Panda's first rows (each a few thousand terms).
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp


def christoffel_coriolis(mass: sp.Matrix, q: Sequence[sp.Symbol], qd: Sequence[sp.Symbol],
                         scale: Sequence[sp.Expr]) -> sp.Matrix:
    """C (DOF×DOF) of ``mass`` (DOF×DOF) as the derivation builds it, C_kj = Σ_i Γ_ijk s_i q̇_i
    with Γ_ijk = ½ (∂M_kj/∂x_i + ∂M_ki/∂x_j − ∂M_ij/∂x_k) in the SI coordinates x = s∘q
    (``q``, ``qd`` in the file's units, ``scale`` the s_i). Each entry expanded, in
    single-angle sines and cosines with ``sin² q`` reduced as in ``mass``.

    Raises:
        ValueError: a sine or cosine of ``mass`` is not of one joint angle or a constant.
    """
    dof = len(q)
    for atom in set().union(*(entry.atoms(sp.sin, sp.cos) for entry in mass)):
        if atom.args[0] not in q and atom.args[0].free_symbols & set(q):
            raise ValueError(f"expected sines and cosines of single joint angles, got {atom}")
    cosines, sines = [sp.cos(x) for x in q], [sp.sin(x) for x in q]
    others = sorted(set().union(*(entry.free_symbols for entry in mass)) - {*q, *qd},
                    key=sp.default_sort_key)
    generators = [*cosines, *sines, *q, *qd, *others]
    ring, polynomials = sp.sring(list(mass), *generators, field=True)
    matrix = [polynomials[r * dof:(r + 1) * dof] for r in range(dof)]
    gens = dict(zip(generators, ring.gens, strict=True))
    derivatives: dict[tuple[int, int, int], object] = {}

    def derivative(r: int, c: int, i: int) -> object:
        """∂M_rc/∂x_i, sin² reduced."""
        key = (min(r, c), max(r, c), i)
        if key not in derivatives:
            entry = matrix[key[0]][key[1]]
            cosine, sine = gens[cosines[i]], gens[sines[i]]
            change = (entry.diff(gens[q[i]]) + cosine * entry.diff(sine)
                      - sine * entry.diff(cosine))
            derivatives[key] = (_sine_squares_reduced(change, ring, dof + i, cosine)
                                * ring.domain.convert(1 / scale[i]))
        return derivatives[key]

    half = ring.domain.convert(sp.Rational(1, 2))
    return sp.Matrix(dof, dof, lambda k, j: sum(
        ((derivative(k, j, i) + derivative(k, i, j) - derivative(i, j, k))
         * gens[qd[i]] * ring.domain.convert(scale[i]) * half for i in range(dof)),
        ring.zero).as_expr())


def _sine_squares_reduced(polynomial: object, ring: object, sine: int, cosine: object) -> object:
    """``polynomial`` (a ring element) with ``sin² q`` written ``1 − cos² q`` until its degree
    in the generator at index ``sine`` (sin q) is at most 1; ``cosine`` is cos q's generator."""
    while squares := {monomial[:sine] + (monomial[sine] - 2,) + monomial[sine + 1:]: coefficient
                      for monomial, coefficient in polynomial.terms() if monomial[sine] >= 2}:
        high = ring.from_dict(squares)
        polynomial += high * (1 - cosine**2) - high * ring.gens[sine] ** 2
    return polynomial
