"""LaTeX: the write-up's section "Inverse kinematics" (derive/codegen/latex/inverse_kinematics.py).

For every arm with a closed form the section names the family and prints the solution's
steps as numbered equations; the first angle's formula, read back from the LaTeX with an
independent evaluator, gives the generated module's inverse_kinematics values at a pose from
its forward. An arm without a closed form gets one sentence. The section fits every preset
width (pdflatex, no overfull box).
"""

from __future__ import annotations

import math
import re
from functools import cache

import numpy as np
import pytest

from derive.codegen.latex import latex_context, page_width
from derive.codegen.latex.inverse_kinematics import inverse_kinematics_context
from derive.codegen.latex.measure import WIDTH_PRESETS
from derive.model.robot import load_robot, without_inertial_data
from derive.output.render import import_targets
from derive.symbolic.kinematics import derive_kinematics
from tests.test_latex_target import CRAIG, LatexValue
from tests.test_latex_target import pdflatex  # noqa: F401 (fixture)
from tests.test_latex_width import compile_at_width, render_latex

CLOSED = ["puma560", "ur5", "denso_hsr", "panda"]
ATAN2 = r"\operatorname"


@cache
def section(name: str, width: str = "onecolumn") -> dict:
    return inverse_kinematics_context(derive_kinematics(load_robot(name)), page_width(width),
                                      f"derive:{name}:")


def section_text(name: str) -> str:
    """The section as derivation.tex has it."""
    derivation = render_latex(name, "onecolumn")["derivation.tex"]
    return derivation[derivation.index(r"\section{Inverse kinematics}"):
                      derivation.index(r"\section{Geometric Jacobian}")]


class IkValue(LatexValue):
    """LatexValue with ``\\operatorname{atan2}\\bigl(y, x\\bigr)``; a comma ends a sum."""

    def product(self) -> float:
        value = self.power()
        while self.peek() not in (None, "+", "-", ")", "}", r"\right", r"\bigr", ","):
            if self.peek() == r"\cdot":
                self.take()
            value *= self.power()
        return value

    def atom(self) -> float:
        if self.peek() == ATAN2:
            self.take()
            self.take("{")
            while self.take() != "}":
                pass
            self.take(r"\bigl")
            self.take("(")
            y = self.sum()
            self.take(",")
            x = self.sum()
            self.take(r"\bigr")
            self.take(")")
            return math.atan2(y, x)
        return super().atom()


def equations(displays: list[dict]) -> list[tuple[str, str]]:
    """(left, right) of every equation of the section's displays, in order, its lines joined."""
    found = []
    for item in displays:
        if item["environment"] == "text":
            continue
        body = re.sub(r"\\label\{[^}]*\}|\\notag|\\displaybreak\[0\]", "", item["body"])
        body = re.sub(r"\\\\\*\s*&\\quad \{\}", " ", body)
        for row in body.split("\\\\"):
            left, right = row.split("&=")
            found.append((left.strip(), right.strip()))
    return found


def pose_values(pose: np.ndarray) -> dict[str, float]:
    values = {f"r_{{{r + 1}{c + 1}}}": float(pose[r, c]) for r in range(3) for c in range(3)}
    values |= {f"p_{{{axis}}}": float(pose[k, 3]) for k, axis in enumerate("xyz")}
    return values


@pytest.mark.parametrize("name", CLOSED)
def test_the_section_names_the_family_and_numbers_its_steps(name):
    text = section_text(name)
    context = section(name)
    assert context["closed"] and context["family"] in text.replace("\n", " ")
    assert text.count(r"\label{derive:" + name + ":ik:") >= 5
    assert r"\pm" in text and r"\operatorname{atan2}" in text
    if name == "panda":
        assert context["free_joint"] == "q_{6}"
        assert "$q_{6}$ is given" in text and "inverse\\_kinematics(pose, free)" in text
    else:
        assert context["free_joint"] is None and "is given" not in text


def test_the_elbow_comes_from_the_law_of_cosines():
    for name in ("puma560", "ur5", "denso_hsr"):
        assert "the law of cosines" in section_text(name)


def test_an_arm_without_closed_form_gets_one_sentence():
    robot = load_robot(CRAIG)
    context = latex_context(derive_kinematics(robot), ())
    assert context["inverse_kinematics"] == {"closed": False, "reason": context[
        "inverse_kinematics"]["reason"]}
    reason = context["inverse_kinematics"]["reason"]
    assert reason.startswith("A 4-joint arm is solved only when all its axes are parallel")
    assert reason.endswith(r"use derive.optimize.inverse\_kinematics.") and "\n" not in reason


@pytest.mark.parametrize("name", CLOSED)
def test_the_first_angle_evaluates_to_the_modules_solutions(name):
    """The equations up to the first angle, read from the LaTeX, at a pose from forward: the
    module's value of that joint in every real row is one of its branches (±)."""
    robot = without_inertial_data(load_robot(name))
    module = import_targets(robot, ["numpy"])["numpy"]
    rng = np.random.default_rng(7)
    q = np.array([rng.uniform(-1.0, 1.0) if kind == "revolute" else 0.2 * rng.uniform(0.5, 1.0)
                  * (1000 if robot.length_unit == "mm" else 1)
                  for kind in module.JOINT_TYPES])
    pose = module.forward(q)
    free = () if module.IK_FREE_JOINT is None else (q[module.JOINT_NAMES.index(
        module.IK_FREE_JOINT)],)
    rows = module.inverse_kinematics(pose, *free)
    context = section(name)
    values = pose_values(pose)
    joints = [joint.latex for joint in robot.moving_joints]
    if free:
        index = module.JOINT_NAMES.index(module.IK_FREE_JOINT)
        values[joints[index]] = float(free[0])
        values |= {f"c_{{{index + 1}}}": math.cos(free[0]), f"s_{{{index + 1}}}": math.sin(free[0])}
    symbols = {**values}
    for left, right in equations(context["displays"]):
        if left in joints:
            branches = [IkValue(symbols)(right.replace(r"\pm", sign)) for sign in "+-"]
            column = rows[:, joints.index(left)]
            real = column[~np.isnan(column)]
            assert real.size, "the pose from forward has a real solution"
            for value in real:  # every real row's value is one of the formula's branches
                gaps = np.angle(np.exp(1j * (value - np.array(branches))))
                assert np.abs(gaps).min() < 1e-4, (left, value, branches)
            return
        symbols[left] = IkValue(symbols)(right)
    pytest.fail("no joint's formula in the section")


@pytest.mark.parametrize("width", list(WIDTH_PRESETS))
@pytest.mark.parametrize("name", [
    pytest.param("puma560"), pytest.param("ur5"),
    pytest.param("denso_hsr", marks=pytest.mark.exhaustive),
    pytest.param("panda", marks=pytest.mark.exhaustive)])
def test_the_section_fits_every_width(pdflatex, tmp_path, name, width):  # noqa: F811
    files = render_latex(name, width)
    assert r"\section{Inverse kinematics}" in files["derivation.tex"]
    results = compile_at_width(pdflatex, files, width, tmp_path)
    assert results["derivation"][0] == []
