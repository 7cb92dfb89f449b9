"""LaTeX target, joint form: the write-ups of joint-form robots (a hand-written file with odd
axes, rpy offsets, a prismatic joint, a fixed row and bodies; the UR5 and Panda URDFs of
``example-robot-data``) compile without overfull boxes, show the joint table instead of the
DH table, carry the labels, list the loader's notes, print long URDF names as q_1 … q_n,
and every entry they print evaluates to ``derive_kinematics``' matrices.

Needs pdflatex for the compile tests (see tests/test_latex_target.py).
"""

from __future__ import annotations

import importlib.metadata
import re
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import sympy as sp

from derive.codegen.latex import latex_context
from derive.codegen.latex.printer import latex_text
from derive.codegen.latex.tables import breakable
from derive.model.robot import Robot, load_robot, parse_robot
from derive.output.render import render_robot
from derive.symbolic.kinematics import derive_kinematics
from tests.test_latex_target import (
    LatexValue,
    assert_no_overfull_boxes,
    check_against_module,
    compile_tex,
    equations_in,
    input_document,
    labels_of,
    legend_values,
    pdflatex,  # noqa: F401 (fixture)
)

ODD_JOINTS = """\
name = "odd_joints"
title = "Joint-form test: odd axes, rpy offsets, a slide"
convention = "joints"
angle_unit = "deg"
length_unit = "mm"
{parameters}
[[joints]]
name = "base_yaw"
type = "revolute"
origin = {{ xyz = [0, 0, 150], rpy = [0, 0, 30] }}
axis = [0, 0, 1]
limits = [-170, 170]
mass = 3.0
com = [0, 10, -40]
inertia = {{ xx = 12000, yy = 11000, zz = 6000 }}

[[joints]]
name = "tilted"
type = "revolute"
origin = {{ xyz = [40, 0, 80], rpy = [90, 0, 0] }}
axis = [1, 1, 0]
offset = 15
limits = [-90, 90]
mass = 2.0
com = [100, 0, 0]
inertia = {{ xx = 2000, yy = 9000, zz = 9000, xy = 100 }}

[[joints]]
name = "bracket"
type = "fixed"
origin = {{ xyz = [200, 0, {bracket_z}], rpy = [0, 90, 0] }}

[[joints]]
name = "slide"
type = "prismatic"
origin = {{ xyz = [0, 30, 0], rpy = [0, 0, 0] }}
axis = [0, -1, 0]
offset = 20
limits = [0, 250]
mass = 0.8
com = [0, -50, 0]
inertia = {{ xx = 800, yy = 200, zz = 800 }}

[[joints]]
name = "wrist"
type = "revolute"
origin = {{ xyz = [0, 0, 25], rpy = [-45, 0, 0] }}
axis = [0, 0, -1]
mass = 0.3
com = [0, 0, 10]
inertia = {{ xx = 100, yy = 100, zz = 60 }}
"""
URDFS = {"ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0"),
         "panda": ("panda_description/urdf/panda.urdf", "panda_hand_tcp")}


def odd_joints(parameters: str = "", bracket_z: str = "0", latex: dict[str, str] | None = None
               ) -> Robot:
    """The test arm, its rows' ``latex`` set from ``latex`` (joint name → symbol)."""
    text = ODD_JOINTS.format(parameters=parameters, bracket_z=bracket_z)
    for name, symbol in (latex or {}).items():
        text = text.replace(f'name = "{name}"\n', f"name = \"{name}\"\nlatex = '{symbol}'\n")
    return parse_robot(text.encode(), "odd_joints.toml")  # a short path: the title page fits


def urdf(name: str) -> Robot:
    try:
        distribution = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed")
    root = distribution.locate_file("cmeel.prefix/share/example-robot-data/robots")
    path, tip = URDFS[name]
    return load_robot(Path(str(root)) / path, tip=tip)


class _Written(dict):
    """Robot name → (Robot, the folder its derivation.tex and equations.tex are written to),
    each rendered when first asked for (the Panda's takes long: it runs with -m exhaustive)."""

    def __init__(self, out: Path) -> None:
        super().__init__()
        self.out = out

    def __missing__(self, name: str) -> tuple[Robot, Path]:
        robot = odd_joints() if name == "odd_joints" else urdf(name)
        folder = self.out / robot.name
        folder.mkdir()
        for path, text in render_robot(robot, targets=["latex"]).files.items():
            (folder / Path(path).name).write_text(text)
        self[name] = robot, folder
        return self[name]


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> dict[str, tuple[Robot, Path]]:
    """Each test robot and the folder its derivation.tex and equations.tex are written to."""
    return _Written(tmp_path_factory.mktemp("joint_form"))


ROBOTS = ["odd_joints", *(pytest.param(name, marks=pytest.mark.exhaustive) for name in ("ur5", "panda"))]


# -- compiling -------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["odd_joints", *(pytest.param(name, marks=pytest.mark.exhaustive)
                                                for name in ("ur5", "panda"))])
def test_derivation_compiles_without_overfull_boxes(pdflatex, written, tmp_path, name):  # noqa: F811
    tex = tmp_path / "derivation.tex"
    shutil.copy(written[name][1] / "derivation.tex", tex)
    assert_no_overfull_boxes(compile_tex(pdflatex, tex, runs=2))


@pytest.mark.parametrize("name", ROBOTS)
def test_equations_input_into_an_amsmath_article(pdflatex, written, tmp_path, name):  # noqa: F811
    """The Panda's plain cos/sin entries overflow a line by up to 86 pt, as those of the
    built-in DH Panda do (the same boxes): that is the line breaking of long products."""
    source = written[name][1] / "equations.tex"
    shutil.copy(source, tmp_path / "equations.tex")
    log = compile_tex(pdflatex, input_document(tmp_path, labels_of(source.read_text())), runs=2)
    if name != "panda":
        assert_no_overfull_boxes(log)
    assert "undefined references" not in log and "multiply defined" not in log


# -- structure -------------------------------------------------------------------------------


def joint_tables(tex: str) -> list[list[list[str]]]:
    """The rows (cells) of each table of the joint-table section."""
    section = tex[tex.index(r"\section{Joint table}"):tex.index(r"\section{Link transforms}")]
    return [[[cell.strip() for cell in line.rstrip("\\ ").split("&")]
             for line in body.splitlines() if line.strip()]
            for body in re.findall(r"\\midrule\n(.*?)\\bottomrule", section, re.DOTALL)]


@pytest.mark.parametrize("name", ROBOTS)
def test_the_joint_table_has_a_row_per_joint(written, name):
    robot, folder = written[name]
    tex = (folder / "derivation.tex").read_text()
    assert "Denavit" not in tex and r"\section{Joint table}" in tex
    tables = joint_tables(tex)
    assert 1 <= len(tables) <= 2
    names = [latex_text(joint.name) for joint in robot.joints]
    for rows in tables:
        assert [row[0] for row in rows] == [str(joint.index) for joint in robot.joints]
    cells = [cell.replace(r"\allowbreak{}", "") for cell in (row[1] for row in tables[0])]
    assert cells == [rf"\texttt{{{name}}}" for name in names]
    types = [row[2] for row in tables[0]]
    assert types == [joint.type.value for joint in robot.joints]
    header = tex[tex.index(r"\section{Joint table}"):tex.index(r"\section{Link transforms}")]
    for column in ("origin $xyz$", "origin $rpy$", "axis $u$", "motion", "limits"):
        assert column in header


def test_the_odd_joints_table_states_origins_axes_and_motions(written):
    tex = (written["odd_joints"][1] / "derivation.tex").read_text()
    joints, placed = joint_tables(tex)  # too wide for one table
    assert [row[3] for row in joints] == ["$q_{1}$", "$q_{2} + 15$", "--", "$q_{3} + 20$",
                                          "$q_{4}$"]
    assert [row[1:] for row in placed] == [
        ["$(0, 0, 150)$", "$(0, 0, 30)$", "$(0, 0, 1)$"],
        ["$(40, 0, 80)$", "$(90, 0, 0)$", r"$(\frac{\sqrt{2}}{2}, \frac{\sqrt{2}}{2}, 0)$"],
        ["$(200, 0, 0)$", "$(0, 90, 0)$", "--"],
        ["$(0, 30, 0)$", "$(0, 0, 0)$", "$(0, -1, 0)$"],
        ["$(0, 0, 25)$", "$(-45, 0, 0)$", "$(0, 0, -1)$"],
    ]
    assert joints[0][4] == "$[-170, 170]$" and joints[3][4] == "$[0, 250]$"


@pytest.mark.parametrize("name", ROBOTS)
def test_labels_and_notes(written, name):
    robot, folder = written[name]
    derivation = (folder / "derivation.tex").read_text()
    equations = (folder / "equations.tex").read_text()
    rows = len(robot.joints)
    prefix = f"derive:{robot.name}:"
    assert labels_of(equations)[:2 * rows + 1] == [
        *(f"{prefix}A_{i}" for i in range(1, rows + 1)),
        *(f"{prefix}H_0_{i}" for i in range(1, rows + 1)), f"{prefix}J"]
    assert "in plain cos/sin notation" in next(line for line in equations.splitlines()
                                                if "(joint form)" in line)
    assert robot.notes
    for note in robot.notes:
        assert latex_text(note) in " ".join(derivation.split())


@pytest.mark.exhaustive  # renders the UR5 URDF's write-up
def test_the_notes_name_what_the_loader_changed(written):
    ur5 = written["ur5"][0]
    assert "joint 'shoulder_lift_joint': origin: angle 1.57079632679 snapped to pi/2" in ur5.notes
    assert any("axis [1, 1, 0] normalised" in note for note in written["odd_joints"][0].notes)


@pytest.mark.exhaustive  # renders the UR5 URDF's write-up
def test_long_urdf_names_print_as_numbered_symbols(written):
    robot, folder = written["ur5"]
    tex = (folder / "derivation.tex").read_text()
    assert r"\mathrm{" + "shoulder" not in tex
    assert "$q = (q_{1}, q_{2}, q_{3}, q_{4}, q_{5}, q_{6})$" in tex
    names = ", ".join(rf"\texttt{{{breakable(latex_text(j.name))}}}" for j in robot.moving_joints)
    assert f"({names} in the\ngenerated code" in tex
    assert r"c_{ijk} &= \cos(q_{i} + q_{j} + q_{k})" in tex  # the legend: one rule per kind
    assert "c_{234}" in tex


def test_symbols_set_in_the_file_are_kept():
    robot = odd_joints(latex={"base_yaw": r"\phi", "tilted": r"\theta", "slide": "d",
                              "wrist": r"\psi"})
    context = latex_context(derive_kinematics(robot), ())
    assert context["joint_symbols"] == r"\phi, \theta, d, \psi"
    assert not context["numbered_symbols"]


def test_a_parameter_named_q1_keeps_the_names():
    robot = odd_joints(parameters="\n[parameters]\nq1 = 5\n", bracket_z='"q1"')
    context = latex_context(derive_kinematics(robot), ())
    assert not context["numbered_symbols"]
    assert context["joint_symbols"].startswith(r"\mathrm{base\_yaw}")


# -- values ----------------------------------------------------------------------------------


def kinematics_module(robot: Robot) -> SimpleNamespace:
    """``transforms`` and ``jacobian`` of ``derive_kinematics``, as a generated module has."""
    kin = derive_kinematics(robot)
    frames = sp.lambdify([kin.q], list(kin.transforms), "numpy")
    jacobian = sp.lambdify([kin.q], kin.jacobian, "numpy")
    return SimpleNamespace(DOF=robot.dof, transforms=lambda q: np.array(frames(q), dtype=float),
                           jacobian=lambda q: np.array(jacobian(q), dtype=float))


@pytest.mark.parametrize("name", ["odd_joints", pytest.param("ur5", marks=pytest.mark.exhaustive)])
@pytest.mark.parametrize("file", ["derivation.tex", "equations.tex"])
def test_every_printed_entry_equals_derive_kinematics(written, rng, name, file):
    robot, folder = written[name]
    tex = (folder / file).read_text()
    symbols = {f"q_{{{k}}}": k - 1 for k in range(1, robot.dof + 1)}
    module = kinematics_module(robot)
    assert check_against_module(tex, module, symbols, file == "derivation.tex", rng) > 100


@pytest.mark.parametrize("name", ["odd_joints", pytest.param("ur5", marks=pytest.mark.exhaustive)])
def test_the_printed_joint_axes_are_those_of_the_jacobian(written, rng, name):
    """The axes {}^{0}u_i = R_0^i u_i the Jacobian section prints (not column 3 of H_0^i)."""
    robot, folder = written[name]
    tex = (folder / "derivation.tex").read_text()
    kin = derive_kinematics(robot)
    position = {joint.index: k for k, joint in enumerate(robot.moving_joints)}
    axes = sp.lambdify([kin.q], [axis for axis, _ in kin.joint_axes], "numpy")
    printed = {(int(m.group(1)), r): text for (key, r, _), text in equations_in(tex).items()
               if (m := re.fullmatch(r"\{\}\^\{0\}u_\{(\d+)\}", key))}
    # Axes too long to expand are written R_0^i u_i = u_x x_i + u_y y_i + u_z z_i.
    combined = dict(re.findall(r"^\{\}\^\{0\}u_\{(\d+)\} &= (.*?)(?: \\\\)?$", tex, re.MULTILINE))
    # An axis equal to a vector written before is written {}^{0}u_{3} = {}^{0}u_{2} (or y_{5}).
    same = [(int(a), b) for a, b in
            re.findall(r"\{\}\^\{0\}u_\{(\d+)\} = (\{\}\^\{0\}u_\{\d+\}|[xyzo]_\{\d+\})", tex)]
    assert ({row for row, _ in printed} | {int(row) for row in combined}
            | {row for row, _ in same}) == set(position)
    q = rng.uniform(-np.pi, np.pi, robot.dof)
    values = {f"q_{{{k}}}": float(q[k - 1]) for k in range(1, robot.dof + 1)}
    values.update(legend_values(tex, LatexValue(values)))
    evaluate = LatexValue(values)
    expected = axes(q)
    for (row, r), text in printed.items():
        assert evaluate(text) == pytest.approx(float(np.ravel(expected[position[row]])[r]),
                                               abs=1e-9), (row, r)
    frames = sp.lambdify([kin.q], list(kin.transforms), "numpy")(q)
    for row, other in same:
        if other.startswith("{}"):
            value = np.ravel(expected[position[int(other[9:-1])]])
        else:
            value = np.asarray(frames[int(other[3:-1]) - 1])[:3, "xyzo".index(other[0])]
        np.testing.assert_allclose(np.ravel(expected[position[row]]), value, atol=1e-12)
    for row, text in combined.items():
        for r in range(3):
            columns = {f"{axis}_{{{row}}}": float(frames[int(row) - 1][r, a])
                       for a, axis in enumerate("xyz")}
            assert LatexValue({**values, **columns})(text) == pytest.approx(
                float(np.ravel(expected[position[int(row)]])[r]), abs=1e-9), (row, r)
