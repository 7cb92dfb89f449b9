"""LaTeX target, the equations of motion in the base parameters (issue 25, the write-up):
every entry of M, g and C written in β evaluates, with the generated NumPy module's
``BASE_PARAMETERS``, the DH lengths as the write-up lists them and its trig sums κ_n
evaluated from their printed definitions, to its ``mass_matrix``, ``gravity`` and
``coriolis``; no entry of M, g or C is left out (the Panda's M_11 and C_11 too), C's ½ is
a fraction; every regrouped β written in the standard parameters (the lengths as symbols)
evaluates, with ``DYNAMIC_PARAMETERS``, to its ``BASE_PARAMETERS`` value,
and so does every value the text lists; the write-up compiles without overfull boxes at the
three widths. Needs pdflatex for the compile tests (see tests/test_latex_target.py).
"""

from __future__ import annotations

import re

import numpy as np
import pytest
import sympy as sp

import derive
from derive.codegen import TARGETS
from derive.codegen.identification_routines import identification
from derive.codegen.latex import LATEX_SYNTAX, latex_context, page_width
from derive.codegen.latex.base_form import parameter_latex
from derive.codegen.latex.christoffel import christoffel_coriolis, reduced_trig_polynomials
from derive.codegen.latex.measure import WIDTH_PRESETS
from derive.codegen.latex.notation import dotted, with_length_symbols
from derive.model.robot import default_latex, load_robot, parse_robot
from derive.output.render import template_environment
from derive.symbolic.base_parameters import expressions_in_lengths
from derive.symbolic.dynamics import derive_dynamics
from derive.symbolic.kinematics import derive_kinematics
from derive.symbolic.regressor import derive_regressor
from tests.conftest import REPO
from tests.test_latex_dynamics import SCARA, pdflatex, stated_entries  # noqa: F401
from tests.test_latex_target import (
    LatexValue,
    compile_tex,
    import_file,
    legend_values,
    length_values,
)
from tests.test_latex_width import overfull_widths

ROBOTS = {"planar_2r": "planar_2r", "dyn_scara_mm": SCARA, "puma560": "puma560",
          "panda": "panda"}
KAPPA = re.compile(r"^(\\kappa_\{\d+\}) &= ", re.MULTILINE)
SECTION = r"\subsection{In the base parameters}"
CONTINUED = re.compile(r" \\\\\*?\n&\\quad ")  # an equation's next line (page break or not)


def loaded(robot: str):
    source = ROBOTS[robot]
    return load_robot(source) if isinstance(source, str) else parse_robot(
        source.read_bytes(), str(source))


def derivation(robot: str, width: str = "onecolumn") -> str:
    """derivation.tex of ``robot`` rendered with its regressor and base parameters."""
    kin = derive_kinematics(loaded(robot))
    context = latex_context(kin, (), derive_dynamics(kin), page_width(width),
                            ident=identification(kin))
    files = TARGETS["latex"].rendered_artifacts(
        template_environment().overlay(**LATEX_SYNTAX), kin.robot, context, width)
    return files["derivation.tex"]


@pytest.fixture(scope="module")
def modules(tmp_path_factory):
    out = tmp_path_factory.mktemp("generated")
    derive.generate([SCARA], out, targets=["numpy"])
    paths = {"dyn_scara_mm": out / "dyn_scara_mm" / "kinematics_numpy.py",
             **{robot: REPO / "generated" / robot / "kinematics_numpy.py"
                for robot in ("planar_2r", "puma560", "panda")}}
    return {robot: import_file(path, f"{robot}_numpy_for_base") for robot, path in paths.items()}


class _WriteUps(dict):
    """derivation.tex per robot, rendered when first asked for (the Panda's takes ~80 s)."""

    def __missing__(self, robot: str) -> str:
        self[robot] = derivation(robot)
        return self[robot]


@pytest.fixture(scope="module")
def write_ups():
    return _WriteUps()


def abbreviation_values(section: str, evaluate: LatexValue) -> dict[str, float]:
    """The value of every trig sum κ_n the section defines (after "where"), from its printed
    definition (c_{i}, s_{i} known to ``evaluate``); each κ only in earlier ones."""
    where = section.split("\nwhere\n")[1]
    body = "\\\\\n".join(re.findall(r"\\begin\{align\*\}\n(.*?)\n\\end\{align\*\}", where,
                                  re.DOTALL))
    body = re.sub(r"\\notag|\\displaybreak\[0\]", "", body)
    definitions = re.split(r"\\\\\n(?=\\kappa_)", body.strip())
    values = {}
    for definition in definitions:
        name, text = CONTINUED.sub(" ", definition).split(" &= ")
        values[name.strip()] = evaluate(text.strip().rstrip("\\").strip())
    assert len(values) == len(KAPPA.findall(section))
    return values


def parameter_values(module) -> dict[str, float]:
    """LaTeX name → value of every standard (π) and base (β) parameter of ``module``."""
    values = {parameter_latex(name): float(value) for name, value in
              zip(module.DYNAMIC_PARAMETER_NAMES, module.DYNAMIC_PARAMETERS, strict=True)}
    return values | {parameter_latex(name): float(value) for name, value in
                     zip(module.BASE_PARAMETER_NAMES, module.BASE_PARAMETERS, strict=True)}


@pytest.mark.parametrize("robot", list(ROBOTS))
def test_m_g_and_c_in_base_parameters_equal_the_numpy_module(write_ups, modules, rng, robot):
    module, tex = modules[robot], write_ups[robot]
    section = tex.split(SECTION)[1].split(r"\subsection{")[0]
    robot_file = loaded(robot)
    joints = [joint.latex for joint in robot_file.moving_joints]
    known = {default_latex(p.name): float(p.value) for p in robot_file.parameters}
    known |= length_values(tex)
    if robot in ("puma560", "panda"):  # the lengths as symbols, no decimal in M
        assert "a_{3}" in section and not re.search(r"M_\{11\} &= [^\n]*\d\.\d", section)
    checked = 0
    for _ in range(3):
        q = rng.uniform(-np.pi, np.pi, module.DOF)
        qd = rng.uniform(-1.0, 1.0, module.DOF)
        values = {**known, **parameter_values(module), **dict(zip(joints, q, strict=True)),
                  **{dotted(latex, r"\dot"): rate for latex, rate in zip(joints, qd, strict=True)}}
        values |= legend_values(tex, LatexValue(values))  # the shorthand c_{1}, s_{23}
        if KAPPA.search(section):
            values |= abbreviation_values(section, LatexValue(values))
        evaluate = LatexValue(values)
        for name, matrix in (("M", module.mass_matrix(q)), ("g", module.gravity(q)[:, None]),
                             ("C", module.coriolis(q, qd))):
            written, zero, long = stated_entries(section, name)
            if name == "M":
                written |= {(c, r): text for (r, c), text in written.items()}
                zero |= {(c, r) for r, c in zero}
                long |= {(c, r) for r, c in long}
            assert not long, (name, long)  # nothing "not written out"
            cells = {(r, c) for r in range(matrix.shape[0]) for c in range(matrix.shape[1])}
            assert set(written) | zero | long == cells, name
            for r, c in zero:
                assert matrix[r, c] == pytest.approx(0, abs=1e-9), (name, r, c)
            for (r, c), text in written.items():
                tolerance = 1e-5 + 1e-4 * abs(matrix[r, c])
                assert evaluate(text) == pytest.approx(matrix[r, c], abs=tolerance), (name, r, c)
                checked += 1
    assert checked >= 3 * 3 * module.DOF
    if robot == "panda":
        assert (0, 0) in stated_entries(section, "M")[0]  # M_11, in β with its κ
        assert (0, 0) in stated_entries(section, "C")[0]  # C_11 too
    assert "Christoffel" not in section
    equations = section.split("In these parameters")[1]  # M, g, C and their κ
    assert not re.search(r"(?<![\d.])0\.5(?!\d)", equations)  # ½ as a fraction


@pytest.mark.parametrize("robot", list(ROBOTS))
def test_the_base_parameters_table(write_ups, modules, robot):
    """Each regrouped β = K π as printed, with the file's π, is the module's β; the listed
    values are the module's."""
    module, section = modules[robot], write_ups[robot].split(SECTION)[1]
    standard = {parameter_latex(name): float(value) for name, value in
                zip(module.DYNAMIC_PARAMETER_NAMES, module.DYNAMIC_PARAMETERS, strict=True)}
    known = {default_latex(p.name): float(p.value) for p in loaded(robot).parameters}
    known |= length_values(write_ups[robot])
    evaluate = LatexValue(known | standard)
    base = {parameter_latex(name): float(value) for name, value in
            zip(module.BASE_PARAMETER_NAMES, module.BASE_PARAMETERS, strict=True)}
    regrouped = section.split(r"\begin{align*}")[1].split(r"\end{align*}")[0]
    entries = re.split(r" \\displaybreak\[0\] \\\\\n", regrouped.strip())
    assert entries
    if robot in ("puma560", "panda"):  # the coefficients in the DH lengths' symbols
        assert "a_{3}" in regrouped and not re.search(r"\d\.\d", regrouped)
    for entry in entries:
        name, text = CONTINUED.sub(" ", entry).split(" &= ")
        assert r"\mathrm{R}" in name
        assert evaluate(text) == pytest.approx(base[name], rel=1e-5, abs=1e-9), name
    listed = re.search(r"For this arm \(SI\): (.*?)\.\n", section, re.DOTALL).group(1)
    for name, value in re.findall(r"\$(.*?) = (-?[\d.]+(?: \\cdot 10\^\{-?\d+\})?)\$", listed):
        number = float(value.replace(r" \cdot 10^{", "e").rstrip("}"))
        assert number == pytest.approx(base[name], rel=1e-5), name


@pytest.mark.parametrize("width", list(WIDTH_PRESETS))
@pytest.mark.parametrize("robot", ["dyn_scara_mm", "puma560"])
def test_the_section_compiles_without_overfull_boxes(pdflatex, tmp_path, robot, width):  # noqa: F811
    tex = tmp_path / "derivation.tex"
    tex.write_text(derivation(robot, width))
    assert not overfull_widths(compile_tex(pdflatex, tex, runs=2))


def test_without_the_identification_there_is_no_section():
    kin = derive_kinematics(load_robot("planar_2r"))
    assert latex_context(kin, (), derive_dynamics(kin))["base"] is None


def test_names():
    assert parameter_latex("ZZ1R") == r"\mathrm{ZZ}_{1\mathrm{R}}"
    assert parameter_latex("m12") == "m_{12}"
    assert parameter_latex("fcp3") == r"\mathrm{fcp}_{3}"


def test_christoffel_symbols_give_the_textbook_planar_2r_coriolis():
    """Spong's 2R: M_11 = a + 2 h c_2, M_12 = b + h c_2, M_22 = b gives
    C = h s_2 [[−q̇_2, −(q̇_1 + q̇_2)], [q̇_1, 0]] (h = m_2 a_1 lc_2)."""
    q, qd = sp.symbols("q1:3", real=True), sp.symbols("qd1:3")
    a, b, h = sp.symbols("a b h")
    c2, s2 = sp.cos(q[1]), sp.sin(q[1])
    mass = sp.Matrix([[a + 2 * h * c2, b + h * c2], [b + h * c2, b]])
    coriolis = christoffel_coriolis(mass, q, qd, [1, 1])
    expected = h * s2 * sp.Matrix([[-qd[1], -qd[0] - qd[1]], [qd[0], 0]])
    assert (coriolis - expected).expand() == sp.zeros(2, 2)
    assert reduced_trig_polynomials(sp.Matrix([[s2**3 + c2**2 * s2]]), q)[0] == s2


def test_the_puma_regrouping_in_its_lengths_is_khalil_and_gautiers():
    """The regrouped β in the DH lengths' symbols: a body's mass moves with a² and a into
    its parent's ZZ and mx (Khalil & Dombre's rules), exactly."""
    kin = derive_kinematics(load_robot("puma560"))
    ident = identification(kin)
    symbolic, lengths = with_length_symbols(kin)
    names = {name: symbol for symbol, (name, _) in lengths.items()}
    expressions = dict(zip(ident.base.names, expressions_in_lengths(
        ident.base, derive_regressor(symbolic), {s: v for s, (_, v) in lengths.items()}),
        strict=True))
    m = sp.symbols("m2:7")
    a2 = names["a_{2}"]
    xx2, yy2, mx2 = sp.symbols("XX2 YY2 mx2")
    assert sp.expand(expressions["XX2R"] - (xx2 - yy2 + a2**2 * sum(m))) == 0
    assert sp.expand(expressions["mx2R"] - (mx2 + a2 * sum(m))) == 0
