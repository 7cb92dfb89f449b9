"""LaTeX target: the write-up compiles with pdflatex without overfull boxes, has the required
structure, its matrices evaluate to the numbers of the NumPy modules, and no robot-file
field can inject LaTeX commands.

The compile tests need pdflatex (Debian: texlive-latex-base, texlive-latex-recommended).
Outside CI they skip when it is missing; under ``CI=true`` they fail instead.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
import os
import re
import shutil
import subprocess
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
import sympy as sp

import derive
from derive.codegen.latex import latex_context
from derive.codegen.latex.printer import LatexKinematicsPrinter, exact_decimal, latex_text
from derive.model.robot import RobotFileError, load_robot, parse_robot
from derive.output.render import render_robot
from derive.symbolic.kinematics import derive_kinematics
from tests.conftest import DATA, REPO

COMMITTED = REPO / "generated"
PUMA = DATA / "robots" / "puma_like.toml"
CRAIG = DATA / "robots" / "craig_arm.toml"
MAX_OVERFULL_PT = 5.0
OVERFULL = re.compile(r"Overfull \\hbox \((\d+(?:\.\d+)?)pt too wide\)")


# -- pdflatex ----------------------------------------------------------------------------


@pytest.fixture(scope="session")
def pdflatex() -> str:
    path = shutil.which("pdflatex")
    if path is None:
        message = ("pdflatex not found; install Debian's texlive-latex-base and "
                   "texlive-latex-recommended to run the LaTeX compile tests")
        if os.environ.get("CI") == "true":
            pytest.fail(message + " (CI=true: these tests must not skip)")
        pytest.skip(message)
    return path


def compile_tex(pdflatex: str, tex: Path, runs: int = 1) -> str:
    """Compile ``tex`` in its folder; fail on any LaTeX error; return the log."""
    for _ in range(runs):
        result = subprocess.run(
            [pdflatex, "-interaction=nonstopmode", "-halt-on-error", "-no-shell-escape", tex.name],
            cwd=tex.parent, capture_output=True, text=True, timeout=300,
        )
    log = tex.with_suffix(".log").read_text(encoding="latin-1")
    errors = [line for line in log.splitlines() if line.startswith("!")]
    assert result.returncode == 0 and not errors, f"{tex.name}: {errors or result.stdout[-2000:]}"
    return log


def assert_no_overfull_boxes(log: str) -> None:
    widths = [float(width) for width in OVERFULL.findall(log)]
    assert all(width <= MAX_OVERFULL_PT for width in widths), f"overfull hboxes: {widths} pt"


def import_file(path: Path, name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def fresh(tmp_path_factory) -> Path:
    """The 6-joint and the modified-DH test robots, generated now (NumPy and LaTeX)."""
    out = tmp_path_factory.mktemp("generated")
    derive.generate([PUMA, CRAIG], out, targets=["numpy", "latex"])
    return out


def input_document(folder: Path, labels: list[str]) -> Path:
    """An article loading only amsmath and amssymb that \\input's equations.tex."""
    references = ", ".join(rf"\eqref{{{label}}}" for label in labels)
    document = folder / "uses_equations.tex"
    document.write_text(
        "\\documentclass{article}\n\\usepackage{amsmath}\n\\usepackage{amssymb}\n"
        f"\\begin{{document}}\nThe matrices {references}.\n\\input{{equations.tex}}\n"
        "\\end{document}\n"
    )
    return document


def labels_of(tex: str) -> list[str]:
    return re.findall(r"\\label\{([^}]*)\}", tex)


# -- compiling -----------------------------------------------------------------------------


def test_committed_hsr_derivation_compiles_without_overfull_boxes(pdflatex, tmp_path):
    tex = tmp_path / "derivation.tex"
    shutil.copy(COMMITTED / "denso_hsr" / "derivation.tex", tex)
    assert_no_overfull_boxes(compile_tex(pdflatex, tex))
    assert (tmp_path / "derivation.pdf").stat().st_size > 0


@pytest.mark.parametrize("robot", ["puma_like", "craig_arm"])
def test_fresh_derivation_compiles_without_overfull_boxes(pdflatex, fresh, tmp_path, robot):
    tex = tmp_path / "derivation.tex"
    shutil.copy(fresh / robot / "derivation.tex", tex)
    assert_no_overfull_boxes(compile_tex(pdflatex, tex))


@pytest.mark.parametrize("folder", ["committed", "puma_like"])
def test_equations_input_into_an_amsmath_article(pdflatex, fresh, tmp_path, folder):
    source = COMMITTED / "denso_hsr" if folder == "committed" else fresh / folder
    shutil.copy(source / "equations.tex", tmp_path / "equations.tex")
    labels = labels_of((source / "equations.tex").read_text())
    assert len(labels) == len(set(labels))
    if folder == "committed":
        assert labels == [*(f"derive:denso_hsr:A_{i}" for i in range(1, 5)),
                          *(f"derive:denso_hsr:H_0_{i}" for i in range(1, 5)), "derive:denso_hsr:J",
                          "derive:denso_hsr:Jdot",
                          *(f"derive:denso_hsr:{name}" for name in "MgC")]
    log = compile_tex(pdflatex, input_document(tmp_path, labels), runs=2)
    assert_no_overfull_boxes(log)
    assert "undefined references" not in log and "multiply defined" not in log


# -- structure -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def hsr_tex() -> str:
    return (COMMITTED / "denso_hsr" / "derivation.tex").read_text()


def test_sections_come_in_the_required_order(hsr_tex):
    title = hsr_tex.index(r"\title{Denso HSR048A1 SCARA: kinematics and dynamics}")
    sections = [(m.start(), m.group(1)) for m in re.finditer(r"\\section\{([^}]*)\}", hsr_tex)]
    assert [name for _, name in sections] == [
        "Convention", "Denavit--Hartenberg table", "Link transforms",
        "Frames in the base frame", "Inverse kinematics", "Geometric Jacobian",
        "Equations of motion",
    ]
    assert title < sections[0][0]
    starts = [start for start, _ in sections] + [len(hsr_tex)]
    body = {name: hsr_tex[starts[i]:starts[i + 1]] for i, (_, name) in enumerate(sections)}
    assert "standard (distal) Denavit--Hartenberg" in body["Convention"]
    assert r"\begin{tabular}" in body["Denavit--Hartenberg table"]
    assert all(f"A_{{{i}}} = " in body["Link transforms"] for i in range(1, 5))
    assert all(f"H_{{0}}^{{{i}}} = " in body["Frames in the base frame"] for i in range(1, 5))
    jacobian = body["Geometric Jacobian"]
    for fragment in (r"z_{i-1} \times (o_{n} - o_{i-1})",
                     r"\begin{bmatrix} z_{i-1} \\ 0 \end{bmatrix}", r"$[v; \omega]$",
                     r"\texttt{geometricJacobian}", r"$[\omega; v]$",
                     r"\label{derive:denso_hsr:J}"):
        assert fragment in jacobian
    assert jacobian.index("z_{0} = ") < jacobian.index("J = ")


def table_rows(tex: str) -> list[list[str]]:
    table = tex[tex.index(r"\midrule"):tex.index(r"\bottomrule")]
    return [[cell.strip() for cell in line.rstrip("\\ ").split("&")]
            for line in table.splitlines()[1:] if line.strip()]


def test_hsr_dh_table_is_the_seed_reports(hsr_tex):
    # The seed report's Figure 4 (theta, d, a, alpha in degrees and mm), plus the tool roll psi.
    assert table_rows(hsr_tex) == [
        ["1", r"\texttt{phi}", "revolute", r"$\phi$", "$146$", "$205$", "$0$"],
        ["2", r"\texttt{theta}", "revolute", r"$\theta$", "$-41$", "$275$", "$180$"],
        ["3", r"\texttt{d1}", "prismatic", "$0$", "$d_{1}$", "$0$", "$0$"],
        ["4", r"\texttt{psi}", "revolute", r"$\psi$", "$0$", "$0$", "$0$"],
    ]
    assert r"$\theta_i$ & $d_i$ & $a_i$ & $\alpha_i$" in hsr_tex
    assert "(deg) & (mm) & (mm) & (deg)" in hsr_tex


def test_puma_dh_table_prints_the_decimal_lengths(fresh):
    rows = table_rows((fresh / "puma_like" / "derivation.tex").read_text())
    # Corke's mdl_puma560: d = 0, 0, 0.15005, 0.4318, 0, 0; a = 0, 0.4318, 0.0203, 0, 0, 0.
    assert [row[4:7] for row in rows] == [
        ["$0$", "$0$", "$90$"], ["$0$", "$0.4318$", "$0$"], ["$0.15005$", "$0.0203$", "$-90$"],
        ["$0.4318$", "$0$", "$90$"], ["$0$", "$0$", "$-90$"], ["$0$", "$0$", "$0$"],
    ]
    assert rows[1][-1] == "$[-45, 225]$"


def test_craig_table_is_modified_dh_in_radians(fresh):
    tex = (fresh / "craig_arm" / "derivation.tex").read_text()
    assert r"$\alpha_{i-1}$ & $a_{i-1}$ & $\theta_i$ & $d_i$" in tex
    assert table_rows(tex)[1][3:8] == [
        r"$- \frac{\pi}{2}$", "$0.1$", r"$q_{2} + \frac{\pi}{6}$", "$0.05$",
        r"$[- \frac{\pi}{2}, \frac{\pi}{2}]$"]
    assert r"J_{1} &= \begin{bmatrix} z_{1} \times (o_{4} - o_{1}) \\ z_{1} \end{bmatrix}" in tex


def test_hsr_joint_symbols_and_shorthand(hsr_tex):
    equations = (COMMITTED / "denso_hsr" / "equations.tex").read_text()
    assert r"q = (\phi, \theta, d_{1}, \psi)" in hsr_tex
    assert r"c_{\phi+\theta} &= \cos(\phi + \theta)" in hsr_tex
    assert r"c_{\phi+\theta-\psi} &= \cos(\phi + \theta - \psi)" in hsr_tex
    assert r"a_{1} c_{\phi} + a_{2} c_{\phi+\theta}" in hsr_tex  # lengths as symbols
    assert r"- d_{1} + d_{2} + 146" in hsr_tex  # row 1's d stays 146: d_1 is joint 3
    # equations.tex is in the plain form and needs no legend.
    assert r"a_{1} \cos \phi + a_{2} \cos(\phi + \theta)" in equations
    assert "c_{" not in equations and "s_{" not in equations


def test_puma_shorthand_uses_joint_numbers(fresh):
    tex = (fresh / "puma_like" / "derivation.tex").read_text()
    assert r"c_{ij} &= \cos(\theta_{i} + \theta_{j})" in tex  # the textbook's rule
    assert r"c_{1} \left(a_{2} c_{2} + a_{3} c_{23}" in tex  # Craig's factoring, the symbols
    assert "$a_{2} = 0.4318$" in tex


# -- numbers -------------------------------------------------------------------------------


class LatexValue:
    """Evaluates the LaTeX math derive prints (an independent reading of the text).

    Grammar: sums of products of numbers, known symbols, ``\\cos``/``\\sin``, ``\\sqrt``,
    ``\\frac``/``\\tfrac``, powers ``^{…}`` and parenthesised sums (``( )``, ``\\left( \\right)``,
    ``\\bigl( \\bigr)``), with ``\\cdot`` or juxtaposition as multiplication.
    """

    TOKEN = re.compile(r"\s*(\d+\.\d+|\d+|\\[A-Za-z]+|\S)")

    def __init__(self, values: dict[str, float]) -> None:
        self.symbols = sorted(values, key=len, reverse=True)
        self.values = {**values, r"\pi": math.pi}

    def __call__(self, text: str) -> float:
        self.tokens = []
        position = 0
        while position < len(text):
            if text[position].isspace():
                position += 1
                continue
            symbol = next((s for s in self.symbols if text.startswith(s, position)), None)
            if symbol is not None:
                self.tokens.append(symbol)
                position += len(symbol)
                continue
            match = self.TOKEN.match(text, position)
            assert match, f"cannot read {text[position:]!r}"
            self.tokens.append(match.group(1))
            position = match.end()
        self.position = 0
        value = self.sum()
        rest = self.tokens[self.position:]
        assert not rest, f"unparsed {rest} in {text}"
        return value

    def peek(self) -> str | None:
        return self.tokens[self.position] if self.position < len(self.tokens) else None

    def take(self, expected: str | None = None) -> str:
        token = self.tokens[self.position]
        assert expected is None or token == expected, f"expected {expected}, got {token}"
        self.position += 1
        return token

    def sum(self) -> float:
        sign = 1.0
        if self.peek() == "-":
            self.take()
            sign = -1.0
        total = sign * self.product()
        while self.peek() in ("+", "-"):
            sign = 1.0 if self.take() == "+" else -1.0
            total += sign * self.product()
        return total

    def product(self) -> float:
        value = self.power()
        while self.peek() not in (None, "+", "-", ")", "}", r"\right", r"\bigr"):
            if self.peek() == r"\cdot":
                self.take()
            value *= self.power()
        return value

    def power(self) -> float:
        value = self.atom()
        if self.peek() == "^":
            value **= self.group()
        return value

    def group(self) -> float:
        if self.peek() == "^":
            self.take()
        self.take("{")
        value = self.sum() if self.peek() != "}" else 1.0
        self.take("}")
        return value

    def atom(self) -> float:
        token = self.take()
        if token in self.values:
            return self.values[token]
        if re.fullmatch(r"\d+(\.\d+)?", token):
            return float(token)
        if token in (r"\cos", r"\sin"):
            exponent = self.group() if self.peek() == "^" else 1.0
            function = math.cos if token == r"\cos" else math.sin
            return function(self.atom()) ** exponent
        if token in (r"\frac", r"\tfrac"):
            top = self.group()
            return top / self.group()
        if token == r"\sqrt":
            return math.sqrt(self.group())
        if token in ("(", r"\left", r"\bigl"):
            if token != "(":
                self.take("(")
            value = self.sum()
            closing = {r"\left": r"\right", r"\bigl": r"\bigr"}.get(token)
            if closing:
                self.take(closing)
            self.take(")")
            return value
        if token == "{":
            self.position -= 1
            return self.group()
        raise AssertionError(f"unexpected token {token!r}")


BMATRIX = r"(\S+) = \\begin\{bmatrix\}(.*?)\\end\{bmatrix\}"


VECTOR = r"[xyzo]_\{\w+\}"
NAMES = r"[xyzo]_\{\w+\}|J_\{(\d+|v|\\omega)\}|[Rp]_\{\d+\}|0|1|\\cdots|(\{\}\^\{0\}u|z)_\{\w+\}"


def zero_names(tex: str) -> list[str]:
    """The entries the text notes ``Zero: $J_{31}$, $J_{32}$.`` name."""
    return [name for note in re.findall(r"^Zero: (.*)\.$", tex, re.MULTILINE)
            for name in re.findall(r"\$([^$]*)\$", note)]


def equations_in(tex: str) -> dict[tuple[str, int, int], str]:
    """Every scalar the displays of ``tex`` state: (matrix name, row, column) → LaTeX; and
    every column of a frame written in terms of the previous frame's (``x_{5} &= c_{5} x_{4}
    - s_{5} z_{4}``, ``o_{5} = o_{4}``) as (column name, -1, -1) → LaTeX; the columns of J
    written as an axis (``J_{\\omega} = [z_{0} \\cdots]``, ``J_{v,3} = z_{2}``) as
    (``J_{\\omega}`` or ``J_{v,k}``, -2, column) → the axis's name."""
    stated: dict[tuple[str, int, int], str] = {}
    tex = tex.split(r"\section{Equations of motion}")[0]  # tests/test_latex_dynamics.py
    tex = re.sub(r"\\section\{Inverse kinematics\}.*?(?=\\section)", "", tex,
                 flags=re.DOTALL)  # tests/test_latex_inverse_kinematics.py
    for name in zero_names(tex):  # J's zero entries, named in a line of text
        if match := re.fullmatch(r"J_\{(\d),?(\d+)\}", name):
            stated[("J", int(match.group(1)) - 1, int(match.group(2)) - 1)] = "0"
    displays = re.findall(r"\\begin\{(equation|align|gather)\*?\}(.*?)\\end\{\1\*?\}", tex, re.DOTALL)
    for _, body in displays:
        if r"\text{(" in body or r"\begin{split}" in body:
            continue  # the column rules J_k = [z × (o_n - o); z], H_0^i = H_0^{i-1} A_i = […]
        body = re.sub(r"\\label\{[^}]*\}|\\notag|\\displaybreak\[0\]|\\hline|\\\\\*", lambda m:
                      r"\\" if m.group(0) == r"\\*" else "", body)
        body = re.sub(r"(J_\{v,\d+\}) = (?:(?!\\begin)[^=,])*? = ", r"\1 = ", body)  # J_{v,k} = z × (…) = […]
        for name, other in re.findall(rf"({VECTOR}) = ({VECTOR})(?=,|\s*(?:\\\\|$))", body):
            stated[(name, -1, -1)] = other  # o_{5} = o_{4}
        for name, other in re.findall(r"(J_\{v,\d+\}) = (z_\{\w+\}|\{\}\^\{0\}u_\{\d+\}|0)(?=,|\s*(?:\\\\|$))", body):
            stated[(name, -2, 0)] = other  # a prismatic joint's J_{v,k} = z_{k-1}; zero columns
        match = re.search(r"J_\{\\omega\} = \\begin\{bmatrix\}(.*?)\\end\{bmatrix\}", body)
        if match and r"\\" not in match.group(1):
            for column, cell in enumerate(cell.strip() for cell in match.group(1).split("&")):
                if cell != r"\cdots":
                    stated[(r"J_{\omega}", -2, column)] = cell
            continue
        for name, matrix in re.findall(BMATRIX, body, re.DOTALL):
            cells = [[cell.strip() for cell in row.split("&")] for row in matrix.split(r"\\")]
            if all(re.fullmatch(NAMES, cell) for row in cells for cell in row) and any(
                    not re.fullmatch(r"0|1", cell) for cell in cells[0]):
                continue  # [x_i y_i z_i o_i; 0 0 0 1], [J_v; J_ω], [R p; 0 1]: parts follow
            for r, row in enumerate(cells):
                for c, cell in enumerate(row):
                    stated[(name, r, c)] = cell
        body = re.sub(BMATRIX + r",?(\\quad)?", "", body, flags=re.DOTALL)
        left = None
        for row in (row.strip() for row in body.split(r"\\")):
            if row.startswith(r"&\quad"):
                if left is not None:
                    stated[left] += " " + row[len(r"&\quad"):].strip()
            elif "&=" in row:  # rows without are prose formulas (A_i = R_z … , ξ = J q̇)
                name, text = (part.strip() for part in row.split("&=", 1))
                if re.fullmatch(r"[MgC]_\{[\d,]+\}|\{\}\^\{0\}u_\{\d+\}", name):
                    left = None  # equations.tex's M, g, C; joint-form axes u_x x_i + … (the
                    continue     # joint-form tests check those)
                if re.fullmatch(VECTOR, name):  # a column from the previous frame's
                    left = (name, -1, -1)
                    stated[left] = text
                    continue
                match = (re.fullmatch(r"\\bigl\((.*)\\bigr\)_\{(\d)(\d?)\}", name)
                         or re.fullmatch(r"(J)_\{(\d)(\d)\}", name))
                assert match, f"unknown left-hand side {name}"
                left = (match.group(1), int(match.group(2)) - 1, int(match.group(3) or 1) - 1)
                stated[left] = text
    return stated


def expected_values(name: str, transforms: np.ndarray, jacobian: np.ndarray) -> np.ndarray | None:
    """The numeric matrix a LaTeX name stands for (frames 1..N, no base or tool)."""
    frames = np.concatenate([np.eye(4)[None], transforms])
    if match := re.fullmatch(r"A_\{(\d+)\}", name):
        i = int(match.group(1))
        return np.linalg.solve(frames[i - 1], frames[i])
    if match := re.fullmatch(r"([Rp])_\{(\d+)\}", name):  # A_i = [R_i p_i; 0 1]
        i = int(match.group(2))
        link = np.linalg.solve(frames[i - 1], frames[i])
        return link[:3, :3] if match.group(1) == "R" else link[:3, 3:]
    if match := re.fullmatch(r"H_\{0\}\^\{(\d+)\}", name):
        return frames[int(match.group(1))]
    if match := re.fullmatch(r"([xyzo])_\{(\d+)\}", name):
        return frames[int(match.group(2))][:3, "xyzo".index(match.group(1))][:, None]
    if name == "J":
        return jacobian
    if name in ("J_{v}", r"J_{\omega}"):
        return jacobian[:3] if name == "J_{v}" else jacobian[3:]
    if match := re.fullmatch(r"J_\{(\d+)\}", name):
        return jacobian[:, int(match.group(1)) - 1][:, None]
    if match := re.fullmatch(r"J_\{v,(\d+)\}", name):
        return jacobian[:3, int(match.group(1)) - 1][:, None]
    return None


def covered_entry(name: str, r: int, c: int) -> tuple[str, int, int]:
    """The entry of A_i, H_0^i or J that (name, r, c) states."""
    if match := re.fullmatch(r"([xyzo])_\{(\d+)\}", name):
        return f"H_{{0}}^{{{match.group(2)}}}", r, "xyzo".index(match.group(1))
    if match := re.fullmatch(r"([Rp])_\{(\d+)\}", name):
        return f"A_{{{match.group(2)}}}", r, c if match.group(1) == "R" else 3
    if match := re.fullmatch(r"J_\{v?,?(\d+)\}", name):
        return "J", r, int(match.group(1)) - 1
    if name in ("J_{v}", r"J_{\omega}"):
        return "J", r + (3 if name != "J_{v}" else 0), c
    return name, r, c


def legend_values(tex: str, evaluate: LatexValue) -> dict[str, float]:
    """The value of each abbreviation the legend of ``tex`` defines (``c_{23} &= \\cos(…)``);
    with the textbook's rules (``c_{ij} &= \\cos(q_{i} + q_{j})``), of each one ``tex`` uses."""
    body = re.search(r"\\begin\{alignat\*?\}\{\d\}(.*?)\\end\{alignat", tex, re.DOTALL).group(1)
    body = re.sub(r"\\label\{[^}]*\}|\\notag", "", body)
    values = {}
    for part in (part for row in body.split(r"\\") for part in row.split(r"&\qquad")):
        short, plain = (text.strip().rstrip(",") for text in part.split("&="))
        if re.fullmatch(r"[cs]_\{[a-z,\-]+\}", short):
            continue  # a rule: its instances below
        values[short] = evaluate(plain)
    if rule := re.search(r"c_\{i\} &= \\cos (.+?)_\{i\}", body):
        stem = rule.group(1)
        for letter, sub in set(re.findall(r"\b([cs])_\{([\d,\-]+)\}", tex)):
            numbers = re.findall(r"-?\d+", sub.replace(",", " ")) if "," in sub else re.findall(
                r"-?\d", sub)
            angle = sum(-evaluate(f"{stem}_{{{n[1:]}}}") if n.startswith("-")
                        else evaluate(f"{stem}_{{{n}}}") for n in numbers)
            values[f"{letter}_{{{sub}}}"] = math.cos(angle) if letter == "c" else math.sin(angle)
    return values


def length_values(tex: str) -> dict[str, float]:
    """The constant lengths a write-up prints as symbols, as it states them (``$a_{2} =
    0.4318$`` in derivation.tex, a header comment in the fragments)."""
    listed = re.search(r"the symbols of their table entries:\n(.*?) \(in", tex, re.DOTALL)
    if listed:
        pairs = re.findall(r"\$([^$=]+) = ([-\d.]+)\$", listed.group(1))
    else:
        header = re.search(r"written as the symbols\n% (.*)\.", tex)
        pairs = re.findall(r"([^,=]+?) = ([-\d.]+)", header.group(1)) if header else []
    return {name.strip(): float(value) for name, value in pairs}


def check_against_module(tex: str, module: ModuleType, symbols: dict[str, int],
                         legend: bool, rng: np.random.Generator,
                         constants: dict[str, float] | None = None) -> int:
    """Evaluate every stated entry of ``tex`` at random q; compare with the NumPy module.

    Every entry of every A_i, of the top three rows of every H_0^i and of J must be stated,
    whole or through the columns x_i, y_i, z_i, o_i (also in terms of the previous frame's),
    the blocks R_i, p_i and J's columns and axes, except the columns of J the document does
    not write out. The constant lengths' symbols take the values ``tex`` states.
    """
    stated = equations_in(tex)
    checked = 0
    # Columns of J longer than the write-up's budget are not written out.
    long = re.search(r"^(.*): over \d+ operations each, not written out", tex, re.MULTILINE)
    by_rule = {int(k) - 1 for k in re.findall(r"J_\{v,(\d+)\}", long.group(1))} if long else set()
    for _ in range(3):
        q = rng.uniform(-np.pi, np.pi, module.DOF)
        values = {latex: float(q[index]) for latex, index in symbols.items()}
        values.update(length_values(tex))
        values.update(constants or {})
        if legend:
            evaluate = LatexValue(values)
            values.update(legend_values(tex, evaluate))
        evaluate = LatexValue(values)
        # The joint form's axes u_i in frame i: the fragments' note, the derivation's table.
        axes = {int(i): [u.strip() for u in text.split(",")]
                for i, text in re.findall(r"\$u_\{(\d+)\} = \(([^)]*)\)\$", tex)}
        for i, text in re.findall(r"^(\d+) & .*\$\(([^)]*)\)\$ \\\\$", tex, re.MULTILINE):
            axes.setdefault(int(i), [u.strip() for u in text.split(",")])
        transforms, jacobian = module.transforms(q), module.jacobian(q)
        covered: set[tuple[str, int, int]] = set()
        frames = np.concatenate([np.eye(4)[None], transforms])
        for (name, r, c), text in stated.items():
            if (r, c) == (-1, -1):  # x_{5} = c_{5} x_{4} - …: each component, frames from q
                frame, column = int(name[3:-1]), "xyzo".index(name[0])
                for component in range(3):
                    columns = {f"{axis}_{{{k}}}": float(frames[k][component, a])
                               for k in range(len(frames)) for a, axis in enumerate("xyzo")}
                    assert LatexValue({**values, **columns})(text) == pytest.approx(
                        frames[frame][component, column], abs=1e-9), f"{name}[{component}]"
                    covered.add((f"H_{{0}}^{{{frame}}}", component, column))
                checked += 1
                continue
            if r == -2:  # a column of J as an axis: J_ω's z_{k-1}, a prismatic J_{v,k}
                if match := re.fullmatch(r"\{\}\^\{0\}u_\{(\d+)\}", text):  # R_0^i u_i
                    i = int(match.group(1))
                    axis = frames[i][:3, :3] @ np.array([evaluate(u) for u in axes[i]])
                else:
                    axis = np.zeros(3) if text == "0" else frames[int(text[3:-1])][:3, 2]
                column = c if name == r"J_{\omega}" else int(name[5:-1]) - 1
                top = 3 if name == r"J_{\omega}" else 0
                assert jacobian[top:top + 3, column] == pytest.approx(axis, abs=1e-9), name
                covered.update(("J", top + k, column) for k in range(3))
                checked += 1
                continue
            expected = expected_values(name, transforms, jacobian)
            if expected is None:
                continue  # not a matrix of the robot (the convention's A_i, ξ = [v; ω])
            assert evaluate(text) == pytest.approx(expected[r, c], abs=1e-9), f"{name}[{r},{c}]"
            covered.add(covered_entry(name, r, c))
            checked += 1
        rows = len(transforms)
        for i in range(1, rows + 1):
            if any(key[0] == f"A_{{{i}}}" and key[1] < 3 for key in covered) and not any(
                    key[0] == f"A_{{{i}}}" and key[1] == 3 for key in covered):
                covered.update((f"A_{{{i}}}", 3, c) for c in range(4))  # [R p; 0 1]
            assert {(f"A_{{{i}}}", r, c) for r in range(4) for c in range(4)} <= covered, f"A_{i}"
            assert {(f"H_{{0}}^{{{i}}}", r, c) for r in range(3) for c in range(4)} <= covered, i
        assert {("J", r, c) for r in range(6) for c in range(module.DOF)
                if c not in by_rule or r >= 3} <= covered, "J"
    return checked


HSR_SYMBOLS = {r"\phi": 0, r"\theta": 1, "d_{1}": 2, r"\psi": 3}
PUMA_SYMBOLS = {rf"\theta_{{{i}}}": i - 1 for i in range(1, 7)}


@pytest.mark.parametrize("name", ["derivation.tex", "equations.tex"])
def test_committed_hsr_matrices_equal_the_committed_numpy_module(hsr, rng, name):
    tex = (COMMITTED / "denso_hsr" / name).read_text()
    assert check_against_module(tex, hsr, HSR_SYMBOLS, name == "derivation.tex", rng) > 100


@pytest.mark.parametrize("name", ["derivation.tex", "equations.tex"])
def test_puma_matrices_equal_its_numpy_module(fresh, rng, name):
    module = import_file(fresh / "puma_like" / "kinematics_numpy.py", "_latex_puma_like")
    tex = (fresh / "puma_like" / name).read_text()
    assert check_against_module(tex, module, PUMA_SYMBOLS, name == "derivation.tex", rng) > 200


def test_the_evaluator_reads_derives_notation():
    evaluate = LatexValue({r"\phi": 0.3, "d_{1}": 2.0})
    assert evaluate(r"- 205 \sin \phi - 275 \cos^{2}(\phi + 0.5)") == pytest.approx(
        -205 * math.sin(0.3) - 275 * math.cos(0.8) ** 2)
    text = r"\frac{\sqrt{3}}{2} d_{1} \bigl(1.5 + \phi\bigr) \cdot 10^{-2}"
    assert evaluate(text) == pytest.approx(math.sqrt(3) / 2 * 2.0 * 1.8 / 100)


# -- printer -------------------------------------------------------------------------------


def test_numbers_print_readably():
    theta, l1 = sp.symbols("theta1 l1", real=True)
    printer = LatexKinematicsPrinter({theta: r"\theta_{1}", l1: "l_{1}"}, (theta,))
    assert exact_decimal(sp.Rational(2159, 5000)) == "0.4318"
    assert exact_decimal(sp.Rational(-3001, 20000)) == "-0.15005"
    assert exact_decimal(sp.Rational(1, 3)) is None
    assert printer.doprint(sp.Rational(2159, 5000) * sp.cos(theta)) == r"0.4318 \cos \theta_{1}"
    assert printer.doprint(sp.sqrt(3) * sp.sin(theta) / 2) == r"\frac{\sqrt{3}}{2} \sin \theta_{1}"
    assert printer.doprint(sp.Float("0.08682408883346517") * l1) == "0.0868241 l_{1}"
    assert printer.doprint(sp.Float("8.1587955583267413e-5")) == r"8.1588 \cdot 10^{-5}"
    assert printer.doprint(-sp.pi / 2) == r"- \frac{\pi}{2}"
    assert printer.doprint(sp.cos(theta + sp.pi / 6)) == r"\cos(\theta_{1} + \tfrac{\pi}{6})"


# -- untrusted robot files -------------------------------------------------------------------

HOSTILE_ROBOT = """
name = "hostile"
title = 'Evil \\input{/etc/passwd} \\write18{touch pwned} \\def\\x{} $x$ & # ^^5c % ~ _ {} < > | "'
length_unit = "mm"

[[joints]]
name = "q1"
type = "revolute"
d = 1
a = 2
alpha = 0
"""
# Commands a robot file must never reach; the templates use none of them outside % comments.
FORBIDDEN = ("input", "include", "write", "def", "edef", "gdef", "let", "catcode", "csname",
             "immediate", "openout", "openin", "read", "newcommand", "renewcommand")


def control_sequences(tex: str) -> set[str]:
    return set(re.findall(r"\\([A-Za-z]+)", tex))


def test_hostile_title_is_escaped_and_adds_no_command(tmp_path):
    hostile = parse_robot(HOSTILE_ROBOT.encode(), "hostile.toml")
    benign = dataclasses.replace(hostile, title="Plain")
    files = {}
    for robot in (hostile, benign):
        rendered = render_robot(robot, targets=["latex"]).files
        files[robot.title] = rendered["hostile/derivation.tex"] + rendered["hostile/equations.tex"]
    tex = files[hostile.title]
    assert (r"Evil \textbackslash{}input\{/etc/passwd\} \textbackslash{}write18\{touch pwned\} "
            r"\textbackslash{}def\textbackslash{}x\{\} \$x\$ \& \# \textasciicircum{}"
            r"\textasciicircum{}5c \% \textasciitilde{} \_ \{\} \textless{} \textgreater{} "
            r"\textbar{} ''") in tex
    escapes = {"textbackslash", "textasciicircum", "textasciitilde", "textless", "textgreater",
               "textbar"}
    assert control_sequences(tex) - control_sequences(files["Plain"]) <= escapes
    code = "\n".join(line for line in tex.splitlines() if not line.startswith("%"))
    assert not control_sequences(code) & set(FORBIDDEN)
    assert "^^" not in tex


def test_hostile_title_compiles_to_its_text(pdflatex, tmp_path):
    hostile = parse_robot(HOSTILE_ROBOT.encode(), "hostile.toml")
    text = render_robot(hostile, targets=["latex"]).files["hostile/derivation.tex"]
    (tmp_path / "derivation.tex").write_text(text)
    compile_tex(pdflatex, tmp_path / "derivation.tex")
    assert not (tmp_path / "pwned").exists()


GOOD_JOINT = '[[joints]]\nname = "q1"\ntype = "revolute"\nd = 1\na = 2\nalpha = 0\n'


@pytest.mark.parametrize("latex", [
    r"\input{x}", r"\write18{ls}", r"\def\x{1}", r"\phi\input{x}", r"\phi}", r"\catcode",
    r"^^5cinput", r"\csname x\endcsname", r"\phi_{\input}", "\\phi\n", r"\phix", r"x^{2}",
    r"\mathrm{q}", "$x$", r"\phi%",
])
def test_a_latex_field_is_one_symbol(latex):
    toml = f'name = "r"\n{GOOD_JOINT}latex = {json.dumps(latex)}\n'
    with pytest.raises(RobotFileError, match="field 'latex': expected one symbol"):
        parse_robot(toml.encode(), "r.toml")


@pytest.mark.parametrize("field, value", [
    ("length_unit", r"m}\input{x}"), ("length_unit", "m m"), ("title", "two\nlines"),
    ("name", r"a\input"),
])
def test_other_text_fields_reject_tex(field, value):
    fields = {"name": "r", field: value}
    toml = "".join(f"{key} = {json.dumps(text)}\n" for key, text in fields.items()) + GOOD_JOINT
    with pytest.raises(RobotFileError, match=f"field '{field}'"):
        parse_robot(toml.encode(), "r.toml")


def test_joint_and_parameter_names_with_a_backslash_are_rejected():
    name = json.dumps(r"q\input")
    joint = 'name = "r"\n' + GOOD_JOINT.replace('name = "q1"', "name = " + name)
    with pytest.raises(RobotFileError, match="field 'name'"):
        parse_robot(joint.encode(), "r.toml")
    parameter = 'name = "r"\n[parameters]\n' + json.dumps(r"l\def") + " = 1\n" + GOOD_JOINT
    with pytest.raises(RobotFileError, match="parameter"):
        parse_robot(parameter.encode(), "r.toml")


def test_context_refuses_a_latex_field_that_bypassed_the_loader():
    robot = load_robot("denso_hsr")
    joints = (dataclasses.replace(robot.joints[0], latex=r"\input{x}"), *robot.joints[1:])
    kin = derive_kinematics(dataclasses.replace(robot, joints=joints))
    with pytest.raises(ValueError, match="is not one symbol"):
        latex_context(kin, ())


def test_text_escape():
    assert latex_text("a_b & 50% #1 $x$ {y} ~ ^ \\") == (
        r"a\_b \& 50\% \#1 \$x\$ \{y\} \textasciitilde{} \textasciicircum{} \textbackslash{}")
    assert latex_text("Müller – Ångström") == r'M\"{u}ller -- \r{A}ngstr\"{o}m'
    assert latex_text("arm → 😀") == "arm ? ?"
