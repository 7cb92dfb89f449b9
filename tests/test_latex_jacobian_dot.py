"""J̇ in the write-up: the rule for every arm, the entries for small arms, equal to the module's
``jacobian_dot``; long arms state that the entries are not written out."""

from __future__ import annotations

import re

import numpy as np
import pytest

from derive.codegen.latex.notation import dotted
from derive.model.robot import default_latex
from tests.conftest import REPO, committed_module
from tests.test_latex_target import (
    HSR_SYMBOLS,
    LatexValue,
    equations_in,
    legend_values,
    length_values,
    zero_names,
)

COMMITTED = REPO / "generated"


def stated_rate_entries(tex: str) -> dict[tuple[int, int], str]:
    """(row, column) → LaTeX of every J̇ entry ``tex`` writes out; zeros named in a line."""
    stated = {(r, c): text for (name, r, c), text in equations_in(tex).items()
              if name == r"\dot{J}"}
    for name in zero_names(tex):  # "Zero: $\bigl(\dot{J}\bigr)_{31}$, …."
        if match := re.fullmatch(r"\\bigl\(\\dot\{J\}\\bigr\)_\{(\d)(\d)\}", name):
            stated[(int(match.group(1)) - 1, int(match.group(2)) - 1)] = "0"
    return stated


def assert_rate_matches(tex: str, module, symbols: dict[str, int], rng,
                        legend: bool = False) -> None:
    """Every entry of the 6×DOF J̇ is stated, and each equals ``module.jacobian_dot`` (the
    module's parameters at their defaults; ``legend``: abbreviations from the tex's legend)."""
    stated = stated_rate_entries(tex)
    assert set(stated) == {(r, c) for r in range(6) for c in range(module.DOF)}
    rates = {dotted(latex, r"\dot"): index for latex, index in symbols.items()}  # \dot{\theta}_{1}
    for _ in range(3):
        q, qd = rng.uniform(-2, 2, module.DOF), rng.uniform(-2, 2, module.DOF)
        values = {latex: float(q[i]) for latex, i in symbols.items()}
        values |= {latex: float(qd[i]) for latex, i in rates.items()}
        values |= {default_latex(name): float(value) for name, value in
                   zip(module.PARAMETER_NAMES, module.PARAMETER_DEFAULTS, strict=True)}
        values |= length_values(tex)
        if legend:
            values |= legend_values(tex, LatexValue(values))
        expected = module.jacobian_dot(q, qd)
        evaluate = LatexValue(values)
        for (r, c), text in stated.items():
            assert evaluate(text) == pytest.approx(expected[r, c], abs=1e-9), (r, c)


@pytest.mark.parametrize("name", ["derivation.tex", "equations.tex"])
def test_hsr_rate_of_the_jacobian_equals_the_module(name, rng):
    tex = (COMMITTED / "denso_hsr" / name).read_text()
    assert r"\label{derive:denso_hsr:Jdot}" in tex
    assert_rate_matches(tex, committed_module("denso_hsr"), HSR_SYMBOLS, rng,
                        legend=name == "derivation.tex")


def test_planar_2r_rate_is_written_and_correct(rng):
    tex = (COMMITTED / "planar_2r" / "equations.tex").read_text()
    assert_rate_matches(tex, committed_module("planar_2r"), {r"\theta_{1}": 0, r"\theta_{2}": 1},
                        rng)


def test_a_long_arm_states_the_rule_and_leaves_the_entries_to_the_code():
    tex = (COMMITTED / "puma560" / "derivation.tex").read_text()
    rule = tex.split(r"\subsection{Rate of the Jacobian}")[1].split(r"\section")[0]
    assert r"\dot{z} = \omega_{<k} \times z" in rule
    assert "not\nwritten out here" in rule or "not written out here" in rule
    assert r"derive:puma560:Jdot" not in tex


def test_rate_rule_holds_numerically_for_the_stanford_arm(rng):
    """The written rule (ż = ω_<k × z, ṙ = ω_<k × r + Σ_{j≥k} J_v,j q̇_j) applied to the
    module's frames equals the module's J̇ — the prose is the mathematics the code runs."""
    module = committed_module("stanford_arm")
    q, qd = rng.uniform(-1, 1, module.DOF), rng.uniform(-1, 1, module.DOF)
    frames = np.concatenate([np.eye(4)[None], module.transforms(q)])
    jacobian = module.jacobian(q)
    tool = frames[-1][:3, 3]
    revolute = [abs(np.linalg.norm(jacobian[3:, k]) - 1) < 1e-12 for k in range(module.DOF)]
    turning = np.zeros(3)
    columns = []
    for k in range(module.DOF):  # standard DH: joint k+1 turns about z_k through o_k
        z, o = frames[k][:3, 2], frames[k][:3, 3]
        z_rate = np.cross(turning, z)
        if revolute[k]:
            r = tool - o
            r_rate = np.cross(turning, r) + jacobian[:3, k:] @ qd[k:]
            columns.append(np.concatenate([np.cross(z_rate, r) + np.cross(z, r_rate), z_rate]))
            turning = turning + z * qd[k]
        else:
            columns.append(np.concatenate([z_rate, np.zeros(3)]))
    np.testing.assert_allclose(np.column_stack(columns), module.jacobian_dot(q, qd), atol=1e-12)
    # and against a central difference of J along the motion
    h = 1e-6
    difference = (module.jacobian(q + h * qd) - module.jacobian(q - h * qd)) / (2 * h)
    np.testing.assert_allclose(module.jacobian_dot(q, qd), difference, atol=1e-7)
