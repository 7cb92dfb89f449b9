"""Long entries of the base-parameter write-up as Σ β_b · (coefficient), trig sums named once.

The design (issue 25, the write-up): an entry of M, g or C in the base parameters β whose
expansion is too long to read in one piece is written as SYMORO and the textbooks write
large models (Khalil & Dombre ch. 9; Armstrong, Khatib & Burdick 1986 for the Puma): one
term per base parameter, ``β_b (ℓ κ_{3} + ℓ' κ_{7} + …)``, where the ℓ are monomials of the
DH lengths (and of the joint rates, for C) and each κ_n is a polynomial in the sines and
cosines of the joint angles, named once and listed with its definition. A κ is found by
splitting the expanded entry (an exact polynomial in β, the lengths, the rates and the
trig functions) by those non-trig factors, so the written form is the entry itself, term
for term — exactly equal, and a test evaluates every κ and every entry against the
generated module. The same trig sum occurs in many entries (it is a component of a frame's
axis or origin): it is named by its value up to a numeric factor and the sines and cosines
all its terms share (``κ``, ``−2κ`` and ``c_{2} κ`` share one name), the first time it
occurs, so entries share their abbreviations. Sums of a single
term stay in the entry (``c_{2} s_{3}``), as do entries short enough to read whole.

Why not common subexpressions (SymPy's ``cse``) or the recursion's intermediates: both give
nested definitions (products of sums of products) that no one reads as a coefficient of a
parameter, and ``cse`` of expanded polynomials finds little beyond shared monomials; the
trig sums per parameter and length are what a reader compares with a textbook's.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

ABBREVIATION_LATEX = r"\kappa_{{{index}}}"  # the n-th trig sum of the base-parameter write-up


class TrigAbbreviations:
    """Named trig sums shared by the entries written through :meth:`abbreviated`: a factor
    holding a ``sin`` or ``cos`` (or a number) belongs to the trig sum, every other symbol
    to the split's keys and monomials."""

    def __init__(self) -> None:
        self.symbols: dict[sp.Expr, sp.Symbol] = {}  # normalised trig sum → its κ
        self.definitions: list[tuple[sp.Symbol, sp.Expr]] = []  # (κ_n, its sum), in order
        self.names: dict[sp.Symbol, str] = {}  # κ_n → LaTeX

    def abbreviated(self, expanded: sp.Expr, keys: Sequence[sp.Symbol],
                    rates: Sequence[sp.Symbol] = ()) -> sp.Expr:
        """``expanded`` (a sum of monomials) as Σ_key key · Σ_ℓ ℓ · (trig sum or its κ):
        grouped by the base parameters ``keys`` (in their order), then by the monomial ℓ of
        its other non-trig symbols (lengths, ``rates``), the trig sums of more than one term
        named. Exactly equal to ``expanded``."""
        groups: dict[sp.Expr, dict[sp.Expr, list[sp.Expr]]] = {}
        order = {key: position for position, key in enumerate(keys)}
        for term in sp.Add.make_args(expanded):
            key, monomial, trig = sp.Integer(1), sp.Integer(1), []
            for factor in sp.Mul.make_args(term):
                base = factor.as_base_exp()[0]
                if base in order:
                    key *= factor
                elif factor.is_number or base.has(sp.sin, sp.cos):
                    trig.append(factor)
                else:
                    monomial *= factor
            groups.setdefault(key, {}).setdefault(monomial, []).append(sp.Mul(*trig))
        terms = []
        for key in sorted(groups, key=lambda k: (order.get(k, len(order)), sp.default_sort_key(k))):
            parts = []
            for monomial in sorted(groups[key], key=sp.default_sort_key):
                parts.append(monomial * self._named(sp.Add(*groups[key][monomial])))
            terms.append(key * sp.Add(*parts))
        return sp.Add(*terms)

    def _named(self, trig_sum: sp.Expr) -> sp.Expr:
        """``trig_sum`` itself when it is one term, else ``c · t · κ_n`` with ``t`` the
        sines and cosines every term holds (``c_{2} s_{3}``, to their lowest power) and κ_n
        the rest divided by the numeric factor ``c`` of its first term (named now if new)."""
        terms = sp.Add.make_args(trig_sum)
        if len(terms) < 2:
            return trig_sum
        powers = [term.as_powers_dict() for term in terms]
        common = sp.Mul(*(base ** min(power[base] for power in powers) for base in powers[0]
                          if not base.is_number and all(base in power for power in powers)))
        rest = sp.expand(trig_sum / common)
        first = sorted(sp.Add.make_args(rest), key=sp.default_sort_key)[0]
        factor = first.as_coeff_Mul()[0]
        normal = sp.expand(rest / factor)
        symbol = self.symbols.get(normal)
        if symbol is None:
            index = len(self.definitions) + 1
            symbol = sp.Symbol(f"derive_kappa_{index}")
            self.symbols[normal] = symbol
            self.definitions.append((symbol, normal))
            self.names[symbol] = ABBREVIATION_LATEX.format(index=index)
        return factor * common * symbol
