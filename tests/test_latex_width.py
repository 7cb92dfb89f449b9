"""LaTeX for real papers: ``--latex-width`` (onecolumn, twocolumn, ieee or pt), fragments
and the write-up that fit it (pdflatex finds no overfull box), the size policy for long
arms and the textbook notation.

The compile tests need pdflatex (see tests/test_latex_target.py). The sweep over every
built-in robot at every preset width is ``exhaustive``; the HSR at two columns runs always.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import sympy as sp

import derive
from derive.cli import main
from derive.codegen import TARGETS
from derive.codegen.latex import page_width
from derive.codegen.latex.layout import pieces
from derive.codegen.latex.measure import WIDTH_PRESETS
from derive.codegen.latex.printer import LatexKinematicsPrinter
from derive.model.robot import RobotFileError, builtin_robot_names, load_robot, parse_robot
from derive.output.render import MANIFEST, check, template_environment
from derive.symbolic.dynamics import derive_dynamics
from derive.symbolic.kinematics import derive_kinematics
from tests.conftest import TWO_LINKS
from tests.test_latex_target import (
    PUMA,
    check_against_module,
    compile_tex,
    import_file,
    labels_of,
    pdflatex,  # noqa: F401 (fixture)
)

MAX_OVERFULL_PT = 1.0
OVERFULL = re.compile(r"Overfull \\hbox \((\d+(?:\.\d+)?)pt too wide\)")
PAGES = re.compile(r"Output written on \S+ \((\d+) pages?")
# Documents of each preset's column width: the article class in one and two columns, and
# IEEEtran's 252 pt column (3.5 in; its text 516 pt with 12 pt between the columns).
PREAMBLES = {
    "onecolumn": "\\documentclass{article}\n",
    "twocolumn": "\\documentclass[twocolumn]{article}\n",
    "ieee": "\\documentclass[twocolumn]{article}\n"
            "\\usepackage[textwidth=516pt,columnsep=12pt]{geometry}\n",
}


def overfull_widths(log: str) -> list[float]:
    return [float(width) for width in OVERFULL.findall(log) if float(width) > MAX_OVERFULL_PT]


def render_latex(robot_name: str, width: str) -> dict[str, str]:
    """The LaTeX files of a built-in robot laid out for ``width``, rendered in memory."""
    robot = load_robot(robot_name)
    kin = derive_kinematics(robot)
    dyn = derive_dynamics(kin) if robot.has_dynamics else None
    return TARGETS["latex"].render(kin, (), template_environment(), dyn, width=width)


def compile_at_width(pdflatex_path: str, files: dict[str, str], width: str,
                     folder: Path) -> dict[str, tuple[list[float], int]]:
    """Compile the write-up and the fragments (the plain ones; the legend and the shorthand
    ones; all three files in one document, their labels distinct) in a document of
    ``width``'s column; per document, the overfull boxes over 1 pt and the page count."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (folder / name).write_text(text)
    documents = {"derivation": folder / "derivation.tex"}
    for variant, inputs in (("plain", ["equations.tex"]),
                            ("shorthand", ["equations_legend.tex", "equations_shorthand.tex"]),
                            ("both", ["equations.tex", "equations_legend.tex",
                                      "equations_shorthand.tex"])):
        labels = labels_of(files[inputs[-1]])
        document = folder / f"uses_{variant}.tex"
        document.write_text(
            PREAMBLES[width] + "\\usepackage{amsmath}\n\\usepackage{amssymb}\n"
            "\\begin{document}\n" + f"See \\eqref{{{labels[0]}}}.\n"
            + "".join(f"\\input{{{name}}}\n" for name in inputs) + "\\end{document}\n")
        documents[variant] = document
    results = {}
    for variant, document in documents.items():
        log = compile_tex(pdflatex_path, document, runs=2)
        assert "undefined references" not in log and "multiply defined" not in log, variant
        results[variant] = (overfull_widths(log), int(PAGES.search(log).group(1)))
    return results


# -- the width option ------------------------------------------------------------------------


def test_presets_and_lengths():
    assert {name: page_width(name).points for name in WIDTH_PRESETS} == {
        "onecolumn": 345.0, "twocolumn": 221.0, "ieee": 252.0}
    assert page_width(None) == page_width("onecolumn")
    assert page_width("300pt").points == 300.0 and page_width("300").name == "300"
    assert page_width("221") == page_width("twocolumn")  # the preset's name is recorded
    for bad in ("100", "600pt", "wide", "nan", "12cm"):
        with pytest.raises(ValueError, match="expected onecolumn, twocolumn, ieee or a width"):
            page_width(bad)


def test_a_bad_width_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["generate", "planar_2r", "--out", str(tmp_path / "out"),
                 "--latex-width", "wide"]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "--latex-width: LaTeX width 'wide': expected" in error
    assert not (tmp_path / "out").exists()


def test_the_width_is_recorded_and_check_stays_exact(tmp_path):
    """On the two-link robot: the recording of the width does not depend on the robot."""
    out = tmp_path / "generated"
    derive.generate(TWO_LINKS, out, latex_width="twocolumn")
    entry = json.loads((out / MANIFEST).read_text())["robots"]["two_links"]
    assert entry["latex_width"] == "twocolumn"
    for name in ("derivation.tex", "equations.tex", "equations_shorthand.tex",
                 "equations_legend.tex"):
        text = (out / "two_links" / name).read_text()
        assert f"Regenerate: derive generate {TWO_LINKS} --latex-width twocolumn" in text, name
        assert "Laid out for a 221 pt column" in text, name
    assert r"\documentclass[a4paper,twocolumn]{article}" in (
        out / "two_links" / "derivation.tex").read_text()
    assert check(TWO_LINKS, out) == []  # the recorded width is used
    assert check(TWO_LINKS, out, latex_width="twocolumn") == []
    stale = check(TWO_LINKS, out, latex_width="onecolumn")
    assert any("derivation.tex" in problem for problem in stale)
    assert any("MANIFEST.json" in problem for problem in stale)


def test_the_default_width_has_no_option_in_the_headers(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # ./generated: the header's command needs no --out either
    out = tmp_path / "generated"
    derive.generate(TWO_LINKS, out)
    assert json.loads((out / MANIFEST).read_text())["robots"]["two_links"][
        "latex_width"] == "onecolumn"
    text = (out / "two_links" / "derivation.tex").read_text()
    assert f"Regenerate: derive generate {TWO_LINKS}\n" in text
    assert r"\documentclass[a4paper]{article}" in text and "geometry" not in text


# -- fitting the column ------------------------------------------------------------------------


def test_hsr_fits_two_columns(pdflatex, tmp_path):  # noqa: F811
    results = compile_at_width(pdflatex, render_latex("denso_hsr", "twocolumn"), "twocolumn",
                               tmp_path)
    assert {variant: overfull for variant, (overfull, _) in results.items()} == {
        "derivation": [], "plain": [], "shorthand": [], "both": []}


@pytest.mark.exhaustive
@pytest.mark.parametrize("width", list(WIDTH_PRESETS))
@pytest.mark.parametrize("robot", builtin_robot_names())
def test_every_builtin_fits_every_preset(pdflatex, tmp_path, robot, width):  # noqa: F811
    results = compile_at_width(pdflatex, render_latex(robot, width), width, tmp_path)
    assert {variant: overfull for variant, (overfull, _) in results.items()} == {
        "derivation": [], "plain": [], "shorthand": [], "both": []}


@pytest.mark.exhaustive
def test_pandas_write_up_is_about_as_long_as_the_pumas(pdflatex, tmp_path):  # noqa: F811
    pages = {robot: compile_at_width(pdflatex, render_latex(robot, "onecolumn"), "onecolumn",
                                     tmp_path / robot)["derivation"][1]
             for robot in ("puma560", "panda")}
    assert pages["panda"] <= pages["puma560"] + 1, pages


# -- the size policy -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def panda_write_ups() -> dict[str, str]:
    """The Panda's committed write-ups (onecolumn; equal to a fresh run by ``--check``)."""
    folder = Path(derive.__file__).parent.parent / "generated" / "panda"
    return {name: (folder / name).read_text() for name in ("derivation.tex", "equations.tex")}


def test_long_frames_are_written_by_columns_and_equal_the_module(panda_write_ups, rng):
    tex = panda_write_ups["derivation.tex"]
    assert r"H_{0}^{7} = H_{0}^{6} A_{7} = \begin{bmatrix} x_{7} & y_{7} & z_{7} & o_{7}" in tex
    assert re.search(r"^o_\{8\} &= o_\{7\} \+ d_\{8\} z_\{7\}$", tex, re.MULTILINE)  # the flange
    assert r"J = \begin{bmatrix} J_{v} \\ \hline J_{\omega} \end{bmatrix}" in tex
    assert r"J_{\omega} = \begin{bmatrix} z_{1} & z_{2} & z_{3}" in tex  # the axes printed
    assert ": over 40 operations each, not written out" in tex
    fragment = panda_write_ups["equations.tex"]  # states the rule the derivation's section has
    assert r"Here $z_{i}$ and $o_{i}$ are the third and fourth columns of $H_{0}^{i}$" in fragment
    assert r"$[z \times (o_{n} - o);\ z]$ for a revolute joint" in fragment
    module = import_file(Path(derive.__file__).parent.parent / "generated" / "panda"
                         / "kinematics_numpy.py", "panda_numpy_for_latex")
    symbols = {f"q_{{{k}}}": k - 1 for k in range(1, 8)}
    for name, legend in (("derivation.tex", True), ("equations.tex", False)):
        assert check_against_module(panda_write_ups[name], module, symbols, legend, rng) > 50


# -- notation ----------------------------------------------------------------------------------


def test_signs_are_pulled_out_of_products():
    q1, q3, q4, q5, x = sp.symbols("q1 q3 q4 q5 x")
    printer = LatexKinematicsPrinter({}, (q1, q3, q4, q5))
    inner = -sp.sin(q1) * sp.sin(q4) + sp.cos(q1) * sp.cos(q3) * sp.cos(q4)
    assert printer.doprint(-inner * sp.sin(q5)) == (  # Craig's order: the factor, then the sum
        r"\sin q_{5} \left(\sin q_{1} \sin q_{4} - \cos q_{1} \cos q_{3} \cos q_{4}\right)")
    assert printer.doprint(x - inner * sp.sin(q5)) == (  # the factored term first
        r"\sin q_{5} \left(\sin q_{1} \sin q_{4} - \cos q_{1} \cos q_{3} \cos q_{4}\right) + x")
    assert pieces(printer, x - inner * sp.sin(q5), 3) == [
        r"\sin q_{5} \bigl(\sin q_{1} \sin q_{4}", r" - \cos q_{1} \cos q_{3} \cos q_{4}\bigr)", " + x"]


@pytest.fixture(scope="module")
def puma(tmp_path_factory) -> dict[str, str]:
    out = tmp_path_factory.mktemp("generated")
    derive.generate(PUMA, out, targets=["latex"])
    return {path.name: path.read_text() for path in (out / "puma_like").iterdir()}


def test_no_double_negatives(puma):
    for name, text in puma.items():
        assert not re.search(r"-\s*(\\left\(|\\bigl\(|\()\s*-", text), name


def test_repeated_vectors_are_written_once(puma):
    tex = puma["derivation.tex"]
    # The wrist centre: o_4 = o_5 = o_6, written out once.
    assert "o_{5} = o_{4}" in tex and "o_{6} = o_{4}" in tex
    assert tex.count("o_{5} = o_{4}") == 1
    assert r"o_{n} = o_{6}" in tex


def test_the_shorthand_fragments_and_their_legend(puma):
    plain, short = puma["equations.tex"], puma["equations_shorthand.tex"]
    assert [label.replace("derive:puma_like:", "derive:puma_like:short:")
            for label in labels_of(plain)] == labels_of(short)
    assert "c_{23}" in short and "c_{" not in plain
    legend = puma["equations_legend.tex"]
    assert labels_of(legend) == ["derive:puma_like:legend"]
    assert r"c_{ij} &= \cos(\theta_{i} + \theta_{j})" in legend  # one rule per kind of angle


def test_title_and_hsr_notation():
    files = render_latex("denso_hsr", "onecolumn")
    tex = files["derivation.tex"]
    assert r"\title{Denso HSR048A1 SCARA: kinematics and dynamics}" in tex
    assert r"c_{\phi+\theta}" in files["equations_legend.tex"]
    assert (r"Mind the names: $d_{1}$ is the variable of row~3 (\texttt{d1}), not the $d_{i}$ "
            r"of row~1 ($146$ mm)") in tex
    assert r"\\ \hline" in tex.split(r"\section{Geometric Jacobian}")[1]  # [v; ω] ruled off


def test_constant_lengths_as_symbols(tmp_path, rng):
    text = PUMA.read_text().replace('name = "puma_like"', 'name = "puma_like"\nlatex_lengths = "symbols"')
    robot = parse_robot(text.encode(), str(tmp_path / "puma_symbols.toml"))
    assert robot.symbolic_lengths
    kin = derive_kinematics(robot)
    files = TARGETS["latex"].render(kin, (), template_environment(), None, width="onecolumn")
    tex = files["derivation.tex"]
    lengths = {"a_{2}": 0.4318, "d_{3}": 0.15005, "a_{3}": 0.0203, "d_{4}": 0.4318}
    assert "$a_{2} = 0.4318$, $a_{3} = 0.0203$, $d_{3} = 0.15005$, $d_{4} = 0.4318$" in tex
    assert "a_{2} c_{1} c_{2}" in tex and "0.4318 c_{1}" not in tex.split(r"\section{Link")[1]
    assert "$0.4318$" in tex.split(r"\section{Denavit")[1]  # the table keeps the values
    out = tmp_path / "numeric"
    derive.generate(PUMA, out, targets=["numpy"])
    module = import_file(out / "puma_like" / "kinematics_numpy.py", "puma_like_numpy_lengths")
    symbols = {rf"\theta_{{{i}}}": i - 1 for i in range(1, 7)}
    checked = check_against_module(tex, module, symbols, True, rng, constants=lengths)
    assert checked > 100


def test_length_symbols_must_not_be_joint_variables():
    text = (Path(derive.__file__).parent / "robots" / "denso_hsr.toml").read_text()
    text = text.replace('convention = "standard"', 'convention = "standard"\nlatex_lengths = "symbols"')
    with pytest.raises(RobotFileError, match=r"field 'latex_lengths': the length symbol \$d_\{1\}\$ "
                                             r"would be the variable of joint 3 \(d1\)"):
        parse_robot(text.encode(), "hsr_symbols.toml")
    with pytest.raises(RobotFileError, match=r"field 'latex_lengths': expected \"numbers\" or"):
        parse_robot(text.replace('"symbols"', '"short"').encode(), "hsr_symbols.toml")


def test_two_column_entries_equal_the_module(tmp_path, rng):
    """At 221 pt the Puma's frames go column by column and J entry by entry, its zero
    entries named in one line: every value still that of the NumPy module."""
    out = tmp_path / "generated"
    derive.generate(PUMA, out, targets=["numpy", "latex"], latex_width="twocolumn")
    module = import_file(out / "puma_like" / "kinematics_numpy.py", "puma_like_numpy_narrow")
    symbols = {rf"\theta_{{{i}}}": i - 1 for i in range(1, 7)}
    tex = (out / "puma_like" / "derivation.tex").read_text()
    assert r"J = \begin{bmatrix} J_{v} \\ \hline J_{\omega} \end{bmatrix}" in tex
    assert r"J_{\omega} = \begin{bmatrix} z_{0} & z_{1}" in tex
    assert r"J_{v,4} = z_{3} \times (o_{6} - o_{3}) = 0" in tex  # the wrist centre
    for name, legend in (("derivation.tex", True), ("equations.tex", False)):
        tex = (out / "puma_like" / name).read_text()
        assert check_against_module(tex, module, symbols, legend, rng) > 100, name
