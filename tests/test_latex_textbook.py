"""The write-up as a textbook prints it (issue 29): transforms as matrices or [R p; 0 1],
breaks only between entries (pdftotext -bbox: no column of a compiled two-column
derivation starts inside an entry), DH lengths as symbols by default, J as [J_v; J_ω],
fragments that read on their own, headings and the legend.

The compile tests need pdflatex and pdftotext (Debian: poppler-utils); every built-in at both
two-column widths is ``exhaustive``, the Puma 560 at two columns runs always.
"""

from __future__ import annotations

import html
import re
import shutil
import subprocess
from pathlib import Path

import pytest
import sympy as sp

from derive.codegen import TARGETS
from derive.codegen.latex.factoring import trig_factored
from derive.codegen.latex.printer import LatexKinematicsPrinter
from derive.model.robot import builtin_robot_names, load_robot, parse_robot
from derive.output.render import template_environment
from derive.symbolic.kinematics import derive_kinematics
from tests.test_latex_target import PUMA, compile_tex, labels_of, pdflatex  # noqa: F401
from tests.test_latex_width import overfull_widths, render_latex

WORD = re.compile(r'<word xMin="([\d.]+)" yMin="([\d.]+)" xMax="[\d.]+" yMax="[\d.]+">(.*?)</word>')
PAGE = re.compile(r'<page width="([\d.]+)" height="([\d.]+)">(.*?)</page>', re.DOTALL)


@pytest.fixture(scope="session")
def pdftotext() -> str:
    path = shutil.which("pdftotext")
    if path is None:
        pytest.skip("pdftotext not found; install Debian's poppler-utils")
    return path


def column_starts(pdftotext_path: str, pdf: Path) -> list[str]:
    """The first line of each column of each page (the page number left out)."""
    text = subprocess.run([pdftotext_path, "-bbox", str(pdf), "-"], capture_output=True,
                          text=True, check=True).stdout
    starts = []
    for width, height, body in PAGE.findall(text):
        words = [(float(x), float(y), html.unescape(word)) for x, y, word in WORD.findall(body)]
        for left in (True, False):
            column = [w for w in words if (w[0] < float(width) / 2) == left
                      and w[1] < 0.93 * float(height)]
            if column:
                top = min(y for _, y, _ in column)
                starts.append(" ".join(w for x, y, w in sorted(column) if y < top + 4))
    return starts


def assert_columns_start_between_entries(pdflatex_path: str, pdftotext_path: str,
                                         files: dict[str, str], folder: Path) -> None:
    """Compile derivation.tex (two columns); no column starts with a continued line
    (``+ q̇_5)``, ``− 0.425 c_1 c_2``: the tail of an entry) and no box is overfull."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "derivation.tex").write_text(files["derivation.tex"])
    log = compile_tex(pdflatex_path, folder / "derivation.tex", runs=2)
    assert not overfull_widths(log)
    starts = column_starts(pdftotext_path, folder / "derivation.pdf")
    assert len(starts) > 4
    inside = [start for start in starts if start[:1] in "+\u2212-"]
    assert not inside, inside


def test_puma_two_column_breaks_between_entries(pdflatex, pdftotext, tmp_path):  # noqa: F811
    assert_columns_start_between_entries(pdflatex, pdftotext, render_latex("puma560", "twocolumn"),
                                         tmp_path)


@pytest.mark.exhaustive
@pytest.mark.parametrize("width", ["twocolumn", "ieee"])
@pytest.mark.parametrize("robot", builtin_robot_names())
def test_every_two_column_derivation_breaks_between_entries(pdflatex, pdftotext, tmp_path,  # noqa: F811
                                                            robot, width):
    assert_columns_start_between_entries(pdflatex, pdftotext, render_latex(robot, width), tmp_path)


def puma_like(tmp_path: Path, width: str, extra: str = "") -> dict[str, str]:
    text = PUMA.read_text().replace('name = "puma_like"', f'name = "puma_like"\n{extra}')
    robot = parse_robot(text.encode(), str(tmp_path / "puma_like.toml"))
    return TARGETS["latex"].render(derive_kinematics(robot), (), template_environment(), None,
                                   width=width)


def test_transforms_are_matrices_at_two_columns(tmp_path):
    """Item 1: the link transforms fit a 221 pt column as matrices (never sixteen scalars)."""
    files = puma_like(tmp_path, "twocolumn", 'latex_lengths = "numbers"')
    for name in ("equations.tex", "derivation.tex"):
        assert r"\bigl(A_{" not in files[name], name
        assert len(re.findall(r"^A_\{\d\} = \\begin\{bmatrix\}", files[name], re.MULTILINE)) == 6


def test_entries_continue_without_a_break():
    """Item 2: the lines of one entry are joined by \\\\* (no break even with
    \\allowdisplaybreaks); \\displaybreak[0] only between entries."""
    tex = render_latex("puma560", "twocolumn")["derivation.tex"]
    continued = re.findall(r"(\\\\\*?)\n&\\quad", tex)
    assert continued and set(continued) == {r"\\*"}


def test_lengths_are_symbols_by_default_numbers_on_request(tmp_path):
    """Item 3: a_2 c_1 c_2 as in the books, factored as Craig does; the numbers an option."""
    tex = puma_like(tmp_path, "onecolumn")["derivation.tex"]
    assert "$a_{2} = 0.4318$, $a_{3} = 0.0203$, $d_{3} = 0.15005$, $d_{4} = 0.4318$" in tex
    assert r"c_{1} \left(a_{2} c_{2} + a_{3} c_{23} - d_{4} s_{23}\right)" in tex
    numbers = puma_like(tmp_path, "onecolumn", 'latex_lengths = "numbers"')["derivation.tex"]
    assert not re.search(r"(?<![a-z\\])a_\{2\}", numbers.split(r"\section{Link")[1])
    assert r"c_{1} \left(0.4318 c_{2}" in numbers


def test_hsr_keeps_its_d1_clash_handled():
    """The HSR's prismatic joint is d_1: row 1's d stays 146, its other lengths are symbols."""
    tex = render_latex("denso_hsr", "onecolumn")["derivation.tex"]
    assert r"Mind the names: $d_{1}$ is the variable of row~3" in tex
    assert "$a_{1} = 205$, $a_{2} = 275$, $d_{2} = -41$ (in mm)" in tex
    assert r"a_{1} c_{\phi} + a_{2} c_{\phi+\theta}" in tex


def test_jacobian_refers_to_the_printed_axes(tmp_path):
    """Item 4: J = [J_v; J_ω], J_ω = [z_0 ⋯ z_5], J_v by columns z × (o_6 − o)."""
    tex = puma_like(tmp_path, "twocolumn")["derivation.tex"]
    assert r"J_{\omega} = \begin{bmatrix} z_{0} & z_{1} & z_{2} & z_{3} & z_{4} & z_{5}" in tex
    assert r"J_{v,3} = z_{2} \times (o_{6} - o_{2}) = \begin{bmatrix}" in tex
    assert r"\sin" not in tex.split(r"J_{\omega} =")[1].split(r"\subsection")[0]


def test_fragments_read_on_their_own(tmp_path):
    """Item 5: the fragment states what z_i, o_i are and the column rule; notes are text,
    never numbered; the labels stay one per matrix."""
    files = puma_like(tmp_path, "twocolumn")
    fragment = files["equations.tex"]
    assert "the rule above" not in fragment
    assert r"Here $z_{i}$ and $o_{i}$ are the third and fourth columns of $H_{0}^{i}$" in fragment
    assert r"\text{zero:}" not in fragment and r"\text{not written" not in fragment
    labels = labels_of(fragment)
    assert labels == [f"derive:puma_like:{name}" for name in (
        *(f"A_{i}" for i in range(1, 7)), *(f"H_0_{i}" for i in range(1, 7)), "J")]


def test_headings_legend_and_the_one_column_warning(tmp_path):
    """Item 6: θ_i of variables alone has no unit, revolute limits are (deg); the legend is
    one rule per kind of angle; a one-column fragment warns about two-column documents."""
    files = puma_like(tmp_path, "onecolumn")
    tex = files["derivation.tex"]
    assert "(deg, m)" not in tex and "limits" in tex
    units = re.search(r"\\midrule", tex) and tex.split(r"\toprule")[1].split(r"\midrule")[0]
    assert r" &  & (m) & (m) & (deg)" in units  # θ_i of q_i alone: no unit
    legend = files["equations_legend.tex"]
    assert len(re.findall(r"\\\\$", legend, re.MULTILINE)) <= 2  # c_i, c_{ij}: two rows
    assert "in a two-column document" in files["equations.tex"]
    assert "in a two-column document" not in puma_like(tmp_path, "twocolumn")["equations.tex"]


def test_ur5_legend_is_short():
    legend = render_latex("ur5", "twocolumn")["equations_legend.tex"]
    rows = legend.split(r"\begin{alignat}")[1].count(r"\\") + 1
    assert rows <= 6, rows  # was 22
    assert load_robot("ur5").symbolic_lengths


def test_mirrored_entries_factor_alike():
    """Item 4: the UR5's J_21 factors as its J_11 does (from the expansion when the
    derivation's grouping is longer): s_1 (d_4 + d_6 c_5) + c_1 (… − d_6 c_234 s_5)."""
    q1, q2, q3, q4, q5 = sp.symbols("q1:6", real=True)
    a2, a3, d4, d5, d6 = sp.symbols("a2 a3 d4 d5 d6")
    c, s = sp.cos, sp.sin
    j21 = (d6 * (s(q1) * c(q5) - c(q1) * c(q2 + q3 + q4) * s(q5))
           + c(q1) * (a2 * c(q2) + a3 * c(q2 + q3) + d5 * s(q2 + q3 + q4)) + d4 * s(q1))
    assert trig_factored(j21, [q1, q2, q3, q4, q5]) == (
        s(q1) * (d4 + d6 * c(q5))
        + c(q1) * (a2 * c(q2) + a3 * c(q2 + q3) + d5 * s(q2 + q3 + q4) - d6 * c(q2 + q3 + q4) * s(q5)))


def test_a_factored_sum_gives_up_its_common_symbols():
    """The rate of the HSR's J_11 as a book prints it: −a_2 c_{12} (q̇_1 + q̇_2) − a_1 c_1 q̇_1."""
    q1, q2, qd1, qd2, a1, a2 = sp.symbols("q1 q2 qd1 qd2 a1 a2", real=True)
    rate = -(a1 * sp.cos(q1) + a2 * sp.cos(q1 + q2)) * qd1 - a2 * sp.cos(q1 + q2) * qd2
    printer = LatexKinematicsPrinter({qd1: r"\dot{q}_{1}", qd2: r"\dot{q}_{2}", a1: "a_{1}",
                                      a2: "a_{2}"}, (q1, q2), {q1: "1", q1 + q2: "12"},
                                     trailing=(qd1, qd2))
    assert printer.doprint(trig_factored(rate, [q1, q2])) == (
        r"- a_{2} c_{12} \left(\dot{q}_{1} + \dot{q}_{2}\right) - a_{1} c_{1} \dot{q}_{1}")
