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


def reduced_trig_polynomials(matrix: sp.Matrix, q: Sequence[sp.Symbol]) -> sp.Matrix:
    """``matrix`` (any shape) with each entry expanded as a polynomial in the sines and
    cosines of the joint angles ``q``, every ``sin² q`` written ``1 − cos² q``: the canonical
    form in which sums that are equal print equal (and cancel)."""
    ring, polynomials, _ = _trig_ring(list(matrix), q, ())
    dof = len(q)
    return sp.Matrix(*matrix.shape, [_all_reduced(p, ring, dof).as_expr() for p in polynomials])


def christoffel_coriolis(mass: sp.Matrix, q: Sequence[sp.Symbol], qd: Sequence[sp.Symbol],
                         scale: Sequence[sp.Expr]) -> sp.Matrix:
    """C (DOF×DOF) of ``mass`` (DOF×DOF) as the derivation builds it, C_kj = Σ_i Γ_ijk s_i q̇_i
    with Γ_ijk = ½ (∂M_kj/∂x_i + ∂M_ki/∂x_j − ∂M_ij/∂x_k) in the SI coordinates x = s∘q
    (``q``, ``qd`` in the file's units, ``scale`` the s_i). Each entry expanded, in
    single-angle sines and cosines with ``sin² q`` reduced (:func:`reduced_trig_polynomials`).
    """
    dof = len(q)
    ring, polynomials, gens = _trig_ring(list(mass), q, qd)
    matrix = [[_all_reduced(p, ring, dof) for p in polynomials[r * dof:(r + 1) * dof]]
              for r in range(dof)]
    derivatives: dict[tuple[int, int, int], object] = {}

    def derivative(r: int, c: int, i: int) -> object:
        """∂M_rc/∂x_i, sin² reduced."""
        key = (min(r, c), max(r, c), i)
        if key not in derivatives:
            entry = matrix[key[0]][key[1]]
            cosine, sine = gens[sp.cos(q[i])], gens[sp.sin(q[i])]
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


def _trig_ring(entries: Sequence[sp.Expr], q: Sequence[sp.Symbol],
               qd: Sequence[sp.Symbol]) -> tuple[object, list[object], dict[sp.Expr, object]]:
    """A polynomial ring over the entries' numbers in cos q_i, sin q_i (generators 0 … 2n−1),
    q_i, ``qd`` and the entries' other symbols; the entries in it (a sine or cosine of a
    sum of angles expanded first); generator of each."""
    entries = [sp.sympify(entry) for entry in entries]
    compound = {atom: sp.expand_trig(atom)
                for atom in set().union(*(entry.atoms(sp.sin, sp.cos) for entry in entries))
                if atom.args[0] not in q and atom.args[0].free_symbols & set(q)}
    if compound:
        entries = [sp.expand(entry.xreplace(compound)) for entry in entries]
    others = sorted(set().union(*(entry.free_symbols for entry in entries))
                    - {*q, *qd}, key=sp.default_sort_key)
    generators = [*(sp.cos(x) for x in q), *(sp.sin(x) for x in q), *q, *qd, *others]
    ring, polynomials = sp.sring(list(entries), *generators, field=True)
    return ring, polynomials, dict(zip(generators, ring.gens, strict=True))


def _all_reduced(polynomial: object, ring: object, dof: int) -> object:
    """``polynomial`` with every ``sin² q_i`` written ``1 − cos² q_i``."""
    for i in range(dof):
        polynomial = _sine_squares_reduced(polynomial, ring, dof + i, ring.gens[i])
    return polynomial


def _sine_squares_reduced(polynomial: object, ring: object, sine: int, cosine: object) -> object:
    """``polynomial`` (a ring element) with ``sin² q`` written ``1 − cos² q`` until its degree
    in the generator at index ``sine`` (sin q) is at most 1; ``cosine`` is cos q's generator."""
    while squares := {monomial[:sine] + (monomial[sine] - 2,) + monomial[sine + 1:]: coefficient
                      for monomial, coefficient in polynomial.terms() if monomial[sine] >= 2}:
        high = ring.from_dict(squares)
        polynomial += high * (1 - cosine**2) - high * ring.gens[sine] ** 2
    return polynomial
