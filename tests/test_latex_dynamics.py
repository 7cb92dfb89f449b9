"""LaTeX target, equations of motion: the write-ups of robots with inertial data compile
without overfull boxes, carry the labels ``derive:<robot>:M``, ``…:g``, ``…:C``, every entry
they print evaluates to the generated NumPy module's M, g and C, and the planar 2R's mass
matrix is Spong's, in its parameter symbols.

Needs pdflatex for the compile tests (see tests/test_latex_target.py).
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import derive
from derive.codegen.latex.dynamics import dynamics_matrices
from derive.codegen.latex.notation import dotted
from derive.model.robot import default_latex, load_robot
from derive.symbolic.dynamics import derive_dynamics
from derive.symbolic.kinematics import derive_kinematics
from tests.conftest import DATA, REPO
from tests.test_latex_target import (
    LatexValue,
    assert_no_overfull_boxes,
    compile_tex,
    import_file,
    input_document,
    labels_of,
    length_values,
)

SCARA = DATA / "robots" / "dyn_scara_mm.toml"  # mm, a prismatic joint, drives, a payload
ROBOTS = {"planar_2r": "planar_2r", "dyn_scara_mm": SCARA, "puma560": "puma560",
          "denso_hsr": "denso_hsr"}


@pytest.fixture(scope="session")
def pdflatex() -> str:
    path = shutil.which("pdflatex")
    if path is None:
        message = "pdflatex not found (Debian: texlive-latex-base, texlive-latex-recommended)"
        if os.environ.get("CI") == "true":
            pytest.fail(message + " (CI=true: these tests must not skip)")
        pytest.skip(message)
    return path


@pytest.fixture(scope="module")
def fresh(tmp_path_factory) -> Path:
    """The write-ups of ROBOTS: the test robot freshly generated, the built-ins as committed
    (``derive generate --check`` and tests/test_generate.py hold those equal to a fresh run)."""
    out = tmp_path_factory.mktemp("generated")
    derive.generate([SCARA], out, targets=["latex", "numpy"])
    for robot, source in ROBOTS.items():
        if source == robot:
            shutil.copytree(REPO / "generated" / robot, out / robot,
                            ignore=shutil.ignore_patterns("__pycache__"))
    return out


# -- compiling -------------------------------------------------------------------------------


@pytest.mark.parametrize("robot", list(ROBOTS))
def test_derivation_compiles_without_overfull_boxes(pdflatex, fresh, tmp_path, robot):
    tex = tmp_path / "derivation.tex"
    shutil.copy(fresh / robot / "derivation.tex", tex)
    assert_no_overfull_boxes(compile_tex(pdflatex, tex, runs=2))


@pytest.mark.parametrize("robot", ["planar_2r", "puma560"])
def test_equations_with_dynamics_input_into_an_amsmath_article(pdflatex, fresh, tmp_path, robot):
    shutil.copy(fresh / robot / "equations.tex", tmp_path / "equations.tex")
    labels = labels_of((fresh / robot / "equations.tex").read_text())
    log = compile_tex(pdflatex, input_document(tmp_path, labels), runs=2)
    assert_no_overfull_boxes(log)
    assert "undefined references" not in log and "multiply defined" not in log


# -- structure -------------------------------------------------------------------------------


@pytest.mark.parametrize("robot", list(ROBOTS))
@pytest.mark.parametrize("name", ["derivation.tex", "equations.tex"])
def test_every_quantity_is_labelled_once(fresh, robot, name):
    labels = labels_of((fresh / robot / name).read_text())
    assert len(labels) == len(set(labels))
    assert {f"derive:{robot}:{quantity}" for quantity in "MgC"} <= set(labels)


def test_sections_and_parameters(fresh):
    tex = (fresh / "dyn_scara_mm" / "derivation.tex").read_text()
    assert r"\title{Dynamics test: SCARA in mm with drives and payload: kinematics and dynamics}" in tex
    motion = tex[tex.index(r"\section{Equations of motion}"):]
    for fragment in (r"\subsection{Inertial parameters}", r"(kg\,mm$^2$)", r"$I_{xy}$",
                     r"t & tool & $0.6$ & $(3, 2, 25)$", r"$J_{m}$ & $G$ & $B$",
                     r"2 & \texttt{theta} & $0.00002$ & $-50$",
                     r"s = (1, 1, 0.001, 1)", r"G_{k}^{2} J_{m,k}", r"\tau_{f,k}",
                     r"\Gamma_{ijk} = \frac{1}{2}",
                     r"\dot{\phi}, \dot{\theta}, \dot{d}_{1}, \dot{\psi}",
                     r"\subsection{Newton--Euler recursion}"):
        assert fragment in motion, fragment
    planar = (fresh / "planar_2r" / "derivation.tex").read_text()
    assert "Newton--Euler recursion" not in planar  # every entry is written out
    assert r"\tau_{f" not in planar and r"s \circ" not in planar  # no drives, no mm
    kinematic = (fresh / "puma560" / "derivation.tex").read_text()
    assert r"r_{i} = -R_{i}^{\mathsf{T}} p_{i}" in kinematic  # standard DH axis in frame i


def test_rates_print_with_dots():
    assert dotted(r"\theta_{1}", r"\dot") == r"\dot{\theta}_{1}"
    assert dotted(r"\phi", r"\ddot") == r"\ddot{\phi}"
    assert dotted("q'_{2}", r"\dot") == r"\dot{q}'_{2}"
    assert dotted(r"\mathrm{elbow}", r"\dot") == r"\dot{\mathrm{elbow}}"


# -- the planar 2R is Spong's ----------------------------------------------------------------


@pytest.fixture(scope="module")
def planar() -> tuple[dict[str, sp.Symbol], dict[str, sp.Matrix]]:
    robot = load_robot("planar_2r")
    dyn = derive_dynamics(derive_kinematics(robot))
    symbols = {p.name: p.symbol for p in robot.parameters}
    symbols |= {q.name: q for q in dyn.q} | {q.name.removeprefix("_qd_") + "d": q for q in dyn.qd}
    return symbols, dynamics_matrices(dyn)


def test_planar_2r_mass_matrix_is_spongs(planar, fresh):
    s, matrices = planar
    m1, m2, a1, lc1, lc2, i1, i2 = (s[n] for n in ("m1", "m2", "a1", "lc1", "lc2", "I1", "I2"))
    c2 = sp.cos(s["theta2"])
    # Spong, Hutchinson & Vidyasagar, Robot Modeling and Control (2006), eq. (7.82), l_1 = a_1.
    textbook = sp.Matrix([
        [m1 * lc1**2 + m2 * (a1**2 + lc2**2 + 2 * a1 * lc2 * c2) + i1 + i2,
         m2 * (lc2**2 + a1 * lc2 * c2) + i2],
        [m2 * (lc2**2 + a1 * lc2 * c2) + i2, m2 * lc2**2 + i2],
    ])
    assert all(sp.simplify(entry) == 0 for entry in matrices["M"] - textbook)
    # ... and its h = -m_2 a_1 lc_2 sin(theta_2): C = [[h qd2, h (qd1 + qd2)], [-h qd1, 0]].
    h = -m2 * a1 * lc2 * sp.sin(s["theta2"])
    coriolis = sp.Matrix([[h * s["theta2d"], h * (s["theta1d"] + s["theta2d"])],
                          [-h * s["theta1d"], 0]])
    assert all(sp.simplify(entry) == 0 for entry in matrices["C"] - coriolis)
    g, theta1, theta12 = sp.Rational(981, 100), s["theta1"], s["theta1"] + s["theta2"]
    gravity = sp.Matrix([(m1 * lc1 + m2 * a1) * g * sp.cos(theta1) + m2 * lc2 * g * sp.cos(theta12),
                         m2 * lc2 * g * sp.cos(theta12)])
    assert all(sp.simplify(sp.nsimplify(entry) - expected) == 0
               for entry, expected in zip(matrices["g"], gravity, strict=True))

    tex = (fresh / "planar_2r" / "derivation.tex").read_text()
    (m11,) = re.findall(r"M_\{11\} &= (.*?) \\label\{derive:planar_2r:M\}", tex)
    # The textbook's grouping, in the file's parameter symbols (no number but the exponents).
    assert m11 == (r"m_{1} \mathrm{lc}_{1}^{2} + m_{2} \left(a_{1}^{2} + 2 a_{1} \mathrm{lc}_{2}"
                   r" c_{2} + \mathrm{lc}_{2}^{2}\right) + I_{1} + I_{2}")
    values = {r"m_{1}": 1.3, r"m_{2}": 0.7, r"a_{1}": 1.1, r"\mathrm{lc}_{1}": 0.4,
              r"\mathrm{lc}_{2}": 0.45, r"I_{1}": 0.09, r"I_{2}": 0.05, "c_{2}": np.cos(0.8)}
    expected = textbook[0, 0].subs({m1: 1.3, m2: 0.7, a1: 1.1, lc1: 0.4, lc2: 0.45, i1: 0.09,
                                    i2: 0.05, s["theta2"]: 0.8})
    assert LatexValue(values)(m11) == pytest.approx(float(expected), rel=1e-12)


# -- every printed entry is the module's -----------------------------------------------------


def stated_entries(tex: str, name: str) -> tuple[dict[tuple[int, int], str], set, set]:
    """The entries of ``name`` (M, g or C) that equations.tex writes out, names it zero and
    names not written out, as (row, column) from 0."""
    written: dict[tuple[int, int], str] = {}
    zero, long = set(), set()
    displays = re.findall(r"\\begin\{(equation|align|gather)\*?\}(.*?)\\end\{\1\*?\}", tex,
                          re.DOTALL)
    index = rf"{name}_\{{([\d,]+)\}}"

    def cell(match: re.Match) -> tuple[int, int]:
        """``M_{23}`` → (1, 2), ``M_{10,2}`` → (9, 1), ``g_{3}`` → (2, 0)."""
        digits = match.group(1).split(",") if "," in match.group(1) else list(match.group(1))
        row, column = (digits[0], "1") if name == "g" else digits
        return int(row) - 1, int(column) - 1

    for note in re.findall(r"^(Zero|Not written out \(over \d+ operations\)): (.*)\.$", tex,
                           re.MULTILINE):  # notes are text: "Zero: $M_{13}$, …."
        names = zero if note[0] == "Zero" else long
        names |= {cell(m) for m in re.finditer(index, note[1])}
    for _, body in displays:
        body = re.sub(r"\\label\{[^}]*\}|\\notag|\\displaybreak\[0\]|\\(begin|end)\{gathered\}",
                      "", body).replace(r"\\*", r"\\")
        if matrix := re.search(rf"(?:^|\n){name} = \\begin\{{bmatrix\}}(.*?)\\end\{{bmatrix\}}",
                               body, re.DOTALL):
            if r"\end{bmatrix}^{\mathsf{T}}" in body:
                continue  # g = [0 g_2 ⋯ g_n]^T: the names of entries not written out
            for r, row in enumerate(matrix.group(1).split(r"\\")):
                for c, text in enumerate(row.split("&")):
                    written[(r, c)] = text.strip()
            continue
        names = entry = None
        for row in (row.strip() for row in body.split(r"\\")):
            if row.startswith(r"\text{"):  # "zero: M_{13}, …" or "not written out (…): …"
                names = zero if row.startswith(r"\text{zero:}") else long
                names |= {cell(m) for m in re.finditer(index, row)}
            elif names is not None:  # the list goes on
                names |= {cell(m) for m in re.finditer(index, row)}
            elif match := re.fullmatch(index + r" &= (.*)", row, re.DOTALL):
                entry = cell(match)
                written[entry] = match.group(2)
            elif row.startswith(r"&\quad") and entry is not None:
                written[entry] += " " + row[len(r"&\quad"):].strip()
    return written, zero, long


@pytest.mark.parametrize("robot", ["planar_2r", "dyn_scara_mm", pytest.param("puma560", marks=pytest.mark.exhaustive)])
def test_printed_entries_equal_the_numpy_module(fresh, rng, robot):
    loaded = load_robot(ROBOTS[robot])
    module = import_file(fresh / robot / "kinematics_numpy.py", f"{robot}_numpy_for_latex")
    tex = (fresh / robot / "equations.tex").read_text()
    joints = [joint.latex for joint in loaded.moving_joints]
    parameters = {default_latex(p.name): float(p.value) for p in loaded.parameters}
    checked = 0
    for _ in range(3):
        q = rng.uniform(-np.pi, np.pi, module.DOF)
        qd = rng.uniform(-1.0, 1.0, module.DOF)
        values = {**parameters, **length_values(tex), **dict(zip(joints, q, strict=True)),
                  **{dotted(latex, r"\dot"): rate for latex, rate in zip(joints, qd, strict=True)}}
        evaluate = LatexValue(values)
        expected = {"M": module.mass_matrix(q), "g": module.gravity(q)[:, None],
                    "C": module.coriolis(q, qd)}
        for name, matrix in expected.items():
            written, zero, long = stated_entries(tex, name)
            if name == "M":  # the upper triangle stands for both
                written |= {(c, r): text for (r, c), text in written.items()}
                zero |= {(c, r) for r, c in zero}
                long |= {(c, r) for r, c in long}
            cells = {(r, c) for r in range(matrix.shape[0]) for c in range(matrix.shape[1])}
            assert set(written) | zero | long == cells, name
            assert not (set(written) & zero) and not (set(written) & long)
            for r, c in zero:
                assert matrix[r, c] == pytest.approx(0, abs=1e-9), (name, r, c)
            for (r, c), text in written.items():
                tolerance = 1e-5 + 1e-4 * abs(matrix[r, c])
                assert evaluate(text) == pytest.approx(matrix[r, c], abs=tolerance), (name, r, c)
                checked += 1
    assert checked >= 3 * 2 * module.DOF
    if robot == "planar_2r":
        assert not any(stated_entries(tex, name)[2] for name in "MgC")  # all written out
    if robot == "puma560":
        assert (0, 0) in stated_entries(tex, "M")[2]  # M_11 is too long to print
        assert (0, 0) in stated_entries(tex, "g")[1]  # the vertical first joint: g_1 = 0
