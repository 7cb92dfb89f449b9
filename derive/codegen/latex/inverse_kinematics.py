"""The write-up's inverse-kinematics section: the closed form's steps as numbered equations.

The section retells :func:`derive.symbolic.ik.closed_form_ik`'s solution as Craig (ch. 4) and
Spong (§ 5.3) write one: the family's solver is run again with a :class:`_Narrator`, a
:class:`~derive.symbolic.ik_program.Program` that names nothing but records each subproblem
(an angle from ``atan2`` of two expressions, a pair of angles from
A cos θ + B sin θ = e, a prismatic joint's root) in the pose's entries (r_ij, p_x, p_y, p_z),
the earlier joint angles' sines and cosines and a few named vectors (the wrist centre
x_c, y_c, z_c) — the same formulas the generated code evaluates, each branch's ± written
once. Numbers print with the printer's 6 significant digits.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import sympy as sp

from derive.codegen.latex.layout import EQUALS, Layout, OperationBudget, display, text_note
from derive.codegen.latex.measure import PageWidth, latex_width
from derive.codegen.latex.notation import numbered_symbols, shorthand_subscripts
from derive.codegen.latex.printer import LatexKinematicsPrinter, latex_text
from derive.model.robot import JointType, default_latex
from derive.symbolic import ik as ik_module
from derive.symbolic.ik import FREE, POSE, ClosedFormIk, NoClosedForm, closed_form_ik
from derive.symbolic.ik_families import Family
from derive.symbolic.ik_geometry import chain_of, reversed_chain, reversed_target, rotation
from derive.symbolic.ik_program import Program
from derive.symbolic.kinematics import Kinematics

MAX_STEP_OPERATIONS = 400  # a quantity longer than this is named, not written out
ROUNDING = 1e-12  # a float this close to an integer (relative) prints as that integer
ATAN2 = r"\operatorname{atan2}"
# POSE is row-major over the top three rows of T: r_11 r_12 r_13 p_x r_21 …
_POSE_NAMES = [f"p_{{{'xyz'[r]}}}" if c == 3 else f"r_{{{r + 1}{c + 1}}}"
               for r in range(3) for c in range(4)]
_FAMILY_TEXT = {
    Family.SPHERICAL_WRIST: (
        "its last three axes meet in one point, the wrist centre (Pieper's condition: a "
        "spherical wrist), so the first three joints place the wrist centre and the last "
        "three turn the tool about it"),
    Family.THREE_PARALLEL: (
        "three consecutive axes are parallel and the last two meet (the UR family): the "
        "first joint follows from the height of the meeting point along the parallel axes, "
        "the wrist from the tool's orientation, and the parallel joints from a planar "
        "two-link problem"),
    Family.PARALLEL_AXES: (
        "all its axes are parallel (a SCARA or planar arm): a prismatic joint sets the height, "
        "the elbow follows from the law of cosines in the plane"),
}


@dataclass
class Step:
    """One recorded subproblem: ``kind`` ``atan2`` (θ = atan2(y, x)), ``cosine``
    (A cos θ + B sin θ = e, two branches), ``quadratic`` (x² + 2 b x + c = 0) or ``vector``
    (a named 3×1); ``values`` its inputs, ``output`` the placeholder symbol it defines."""

    kind: str
    values: tuple[sp.Expr, ...]
    output: sp.Expr
    distance: bool = False  # a cosine step from a distance: the law of cosines


@dataclass
class _Record:
    steps: list[Step] = field(default_factory=list)
    keys: dict[tuple[Any, ...], sp.Expr] = field(default_factory=dict)


class _Narrator(Program):
    """A program that names nothing and records each subproblem once (see the module)."""

    def __init__(self) -> None:
        super().__init__()
        self.record = _Record()
        self.named: set[sp.Symbol] = set(POSE)  # a vector holding one of these is named
        self.shapes: dict[sp.Symbol, tuple[int, int]] = {}
        self._placeholders = (sp.Symbol(f"_step{k}", real=True) for k in itertools.count())
        self._vectors = (sp.Symbol(f"_vector{k}", real=True) for k in itertools.count())
        self._distance = False

    def _step(self, kind: str, values: Sequence[sp.Expr], vector: bool = False) -> sp.Expr:
        values = tuple(_cleaned(sp.expand(sp.sympify(value))) for value in values)
        key = (kind, values)
        if key not in self.record.keys:
            output = next(self._vectors if vector else self._placeholders)
            self.record.keys[key] = output
            self.record.steps.append(Step(kind, values, output, self._distance))
        return self.record.keys[key]

    def name(self, expression: sp.Expr) -> sp.Expr:
        return sp.sympify(expression)

    def cosine_sine(self, angle: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
        return sp.cos(angle), sp.sin(angle)

    def turn(self, direction: sp.Matrix, angle: sp.Expr) -> sp.Matrix:
        return rotation(direction, sp.cos(angle), sp.sin(angle))

    def vector(self, matrix: sp.Matrix) -> sp.Matrix:
        """A 3×1 or 3×3 that holds the pose is named (its entries a step), others inline."""
        matrix = matrix.applyfunc(lambda entry: _cleaned(sp.expand(entry)))
        if matrix.rows != 3 or not any(entry.free_symbols & self.named for entry in matrix):
            return matrix
        symbol = self._step("vector", tuple(matrix), vector=True)
        self.shapes[symbol] = matrix.shape
        components = sp.Matrix(*matrix.shape, [
            sp.Symbol(f"{symbol.name}_{k}", real=True) for k in range(len(matrix))])
        self.named |= set(components)
        return components

    def rotation_angle(self, axis: sp.Matrix, start: sp.Matrix, end: sp.Matrix) -> sp.Expr:
        along = axis.dot(start) * axis.dot(end)
        return self._step("atan2", (axis.dot(start.cross(end)), start.dot(end) - along))

    def cosine_angles(self, h: sp.Matrix, axis: sp.Matrix, p: sp.Matrix, d: sp.Expr
                      ) -> tuple[tuple[sp.Expr, sp.Expr], sp.Expr]:
        along = h.dot(axis) * axis.dot(p)
        a, b, e = h.dot(p) - along, h.dot(axis.cross(p)), d - along
        angle = self._step("cosine", (a, b, e))
        self._distance = False
        return (angle, angle), a * a + b * b - e * e

    def distance_angles(self, axis: sp.Matrix, p: sp.Matrix, q: sp.Matrix,
                        distance_squared: sp.Expr) -> tuple[tuple[sp.Expr, sp.Expr], sp.Expr]:
        self._distance = True
        return super().distance_angles(axis, p, q, distance_squared)

    def quadratic_roots(self, b: sp.Expr, c: sp.Expr) -> tuple[tuple[sp.Expr, sp.Expr], sp.Expr]:
        root = self._step("quadratic", (b, c))
        return (root, root), b * b - c


def _cleaned(expr: sp.Expr) -> sp.Expr:
    """Floats within ``ROUNDING`` of an integer as that integer (0.0 r_13 dropped)."""
    scale = max([1.0, *(abs(float(f)) for f in expr.atoms(sp.Float))])
    replaced = {}
    for number in expr.atoms(sp.Float):
        nearest = round(float(number))
        if abs(float(number) - nearest) <= ROUNDING * scale:
            replaced[number] = sp.Integer(nearest)
    return sp.expand(expr.xreplace(replaced)) if replaced else expr


@dataclass(frozen=True)
class Narrative:
    """The recorded steps of one solution and how its placeholders print.

    Attributes:
        steps: in the solver's order.
        joints: placeholder → (joint index, the joint's symbol) for the steps that give a
            joint's value; the others are auxiliary angles.
        finals: (joint index, expression) of joints given by a formula of the angles
            (θ4 of the UR family, a SCARA's yaw joint, a prismatic height).
    """

    steps: tuple[Step, ...]
    joints: dict[sp.Expr, int]
    finals: tuple[tuple[int, sp.Expr], ...]
    shapes: dict[sp.Symbol, tuple[int, int]]
    free_index: int | None


def narrative(kin: Kinematics, ik: ClosedFormIk) -> Narrative:
    """Re-run ``ik``'s family solver on ``kin``'s chain with a :class:`_Narrator`."""
    plan = ik_module.solver_plan(chain_of(kin))  # the solver closed_form_ik chose
    assert not isinstance(plan, str)
    solver, solved, backwards, free_index = plan
    target = sp.Matrix(3, 4, POSE).col_join(sp.Matrix([[0, 0, 0, 1]]))
    narrator = _Narrator()
    if backwards:
        target = reversed_target(solved, target).applyfunc(lambda e: _cleaned(sp.expand(e)))
        solved = reversed_chain(solved)
    branch = solver.solve(narrator, solved, target)[0]
    values = list(reversed(branch.values) if backwards else branch.values)
    if free_index is not None:
        values.insert(free_index, FREE)
    joints: dict[sp.Expr, int] = {}
    finals = []
    for index, value in enumerate(values):
        if value in joints or value == FREE:
            continue
        if value.is_Symbol and value.name.startswith("_step"):
            joints[value] = index
        else:
            finals.append((index, value))
    return Narrative(tuple(narrator.record.steps), joints, tuple(finals), narrator.shapes,
                     free_index)


# -- printing --------------------------------------------------------------------------------


_VECTOR_NAMES = (("c", ("x_{c}", "y_{c}", "z_{c}")), ("u", ("u_{x}", "u_{y}", "u_{z}")),
                 ("v", ("v_{x}", "v_{y}", "v_{z}")), ("t", ("t_{x}", "t_{y}", "t_{z}")))
_MATRIX_NAMES = ("W", "V", "U")
_AUXILIARY = r"\gamma"


class _Writer:
    """Prints one narrative's steps as displays (see :func:`inverse_kinematics_context`)."""

    def __init__(self, kin: Kinematics, story: Narrative, width: PageWidth,
                 prefix: str) -> None:
        robot = numbered_symbols(kin.robot)
        self.robot, self.story, self.width, self.prefix = robot, story, width, prefix
        self.q = kin.q
        names: dict[sp.Symbol, str] = dict(zip(POSE, _POSE_NAMES, strict=True))
        names |= {symbol: joint.latex
                  for symbol, joint in zip(kin.q, robot.moving_joints, strict=True)}
        names |= {p.symbol: default_latex(p.name) for p in robot.parameters}
        self.rename: dict[sp.Expr, sp.Expr] = {}
        if story.free_index is not None:
            self.rename[FREE] = kin.q[story.free_index]
        for placeholder, index in story.joints.items():
            self.rename[placeholder] = kin.q[index]
        auxiliary = itertools.count(1)
        self.vector_names: dict[sp.Symbol, str] = {}
        vectors, matrices = iter(_VECTOR_NAMES), iter(_MATRIX_NAMES)
        for step in story.steps:
            if step.kind == "vector":
                shape = story.shapes[step.output]
                if shape == (3, 1):
                    name, components = next(vectors)
                else:
                    name = next(matrices)
                    components = tuple(f"{name.lower()}_{{{r + 1}{c + 1}}}"
                                       for r in range(3) for c in range(3))
                self.vector_names[step.output] = name
                for k, component in enumerate(components):
                    names[sp.Symbol(f"{step.output.name}_{k}", real=True)] = component
            elif step.output not in self.rename:
                number = next(auxiliary)
                symbol = sp.Symbol(f"_auxiliary{number}", real=True)
                names[symbol] = f"{_AUXILIARY}_{{{number}}}"
                self.rename[step.output] = symbol
        angles = [sp.Add(*kin.q[i:j]) for i in range(len(kin.q))
                  for j in range(i + 1, len(kin.q) + 1)]  # c_23 as the legend's rule has it
        subscripts = shorthand_subscripts(robot, kin.q, angles)
        if not all(subscript.isdigit() for subscript in subscripts.values()):
            subscripts = {}  # c_{\phi} only where the legend has it: the plain form here
        self.names = names
        self.printer = LatexKinematicsPrinter(names, kin.q, subscripts)
        self.layout = Layout(self.printer, OperationBudget(MAX_STEP_OPERATIONS), width)
        self.labels = itertools.count(1)

    def label(self) -> str:
        return f"{self.prefix}ik:{next(self.labels)}"

    def expression(self, expr: sp.Expr) -> sp.Expr:
        return _cleaned(_folded(_cleaned(sp.expand(expr.xreplace(self.rename))), self.q))

    def symbol_text(self, placeholder: sp.Expr) -> str:
        return self.printer.doprint(self.rename[placeholder])

    def subscript(self, placeholder: sp.Expr) -> str:
        target = self.rename[placeholder]
        return (str(self.q.index(target) + 1) if target in self.q
                else self.names[target].split("_", 1)[1].strip("{}"))

    def named(self, name: str, expr: sp.Expr) -> tuple[sp.Expr, list[dict[str, str]]]:
        """``expr`` itself when it is one symbol or number (signed), else a symbol printed
        ``name`` and its defining display."""
        if expr.is_Atom or (-expr).is_Atom:
            return expr, []
        symbol = sp.Symbol(f"_named{len(self.names)}", real=True)
        self.names[symbol] = name
        self.printer = self.printer.with_symbols({symbol: name})
        self.layout = Layout(self.printer, self.layout.budget, self.width)
        return symbol, self.layout.entry_displays([(name, expr)], self.label())

    def angle_line(self, left: str, parts: Sequence[str]) -> dict[str, str]:
        """``left = parts…`` numbered, broken between the parts where wider than the line."""
        lines: list[str] = [""]
        room = self.width.display - latex_width(left) - EQUALS
        used = 0.0
        for part in parts:
            width = latex_width(part)
            if lines[-1] and used + width > room:
                lines.append("{}" + part.lstrip())
                used = width
                room = self.width.line - latex_width(left) - EQUALS - 1.0
                continue
            lines[-1] += part
            used += width
        body = f"{left} &= {lines[0]} \\label{{{self.label()}}}"
        body += "".join(f" \\\\*\n&\\quad {line} \\notag" for line in lines[1:])
        return display("align", body)

    def displays(self) -> list[dict[str, str]]:
        result: list[dict[str, str]] = []
        for step in self.story.steps:
            result += getattr(self, f"_{step.kind}")(step)
        for index, expr in self.story.finals:
            name = self.printer.doprint(self.q[index])
            result.append(text_note(f"and ${name}$ follows from the angles above:"))
            result += self.layout.entry_displays([(name, self.expression(expr))], self.label())
        return result

    def _vector(self, step: Step) -> list[dict[str, str]]:
        name = self.vector_names[step.output]
        values = [self.expression(value) for value in step.values]
        components = [self.names[sp.Symbol(f"{step.output.name}_{k}", real=True)]
                      for k in range(len(values))]
        used = [k for k in range(len(values)) if any(
            sp.Symbol(f"{step.output.name}_{k}", real=True) in later.free_symbols
            for other in self.story.steps for later in other.values)
            or any(sp.Symbol(f"{step.output.name}_{k}", real=True) in e.free_symbols
                   for _, e in self.story.finals)]
        entries = [(components[k], values[k]) for k in used]
        if not entries:
            return []
        if name == "c" and step is self.story.steps[0]:
            intro = (f"The pose gives the point ${name}$ the first joints must place "
                     f"(${', '.join(components)}$):")
        elif len(values) == 9:
            intro = f"The orientation the remaining joints must make, ${name}$:"
        else:
            intro = f"With ${name} = ({', '.join(components)})$:"
        return [text_note(intro), *self.layout.entry_displays(entries, self.label())]

    def _atan2(self, step: Step) -> list[dict[str, str]]:
        y, x = (self.expression(value) for value in step.values)
        k = self.subscript(step.output)
        angle = self.symbol_text(step.output)
        y, y_display = self.named(f"y_{{{k}}}", y)
        x, x_display = self.named(f"x_{{{k}}}", x)
        return [text_note(f"${angle}$ turns one known direction into another:"),
                *y_display, *x_display, self.angle_line(angle, [self.atan2(y, x)])]

    def atan2(self, y: sp.Expr, x: sp.Expr) -> str:
        return rf"{ATAN2}\bigl({self.printer.doprint(y)}, {self.printer.doprint(x)}\bigr)"

    def _cosine(self, step: Step) -> list[dict[str, str]]:
        a, b, e = (self.expression(value) for value in step.values)
        angle, k = self.symbol_text(step.output), self.subscript(step.output)
        cos, sin = (self.printer.doprint(f(self.rename[step.output])) for f in (sp.cos, sp.sin))
        kept = ("the law of cosines: a distance" if step.distance else "a height along an axis")
        result = [text_note(f"${angle}$ solves $A {cos} + B {sin} = e$ ({kept} that the "
                            "later joints keep):")]
        e, e_display = self.named(f"e_{{{k}}}", e)
        result += e_display
        if a.is_number and b.is_number:
            phase = math.atan2(float(b), float(a))
            root = self.atan2(sp.sqrt(sp.Float(float(a * a + b * b), 17) - e**2), e)
            parts = ([self.printer.doprint(sp.Float(phase, 17)), rf" \pm {root}"]
                     if abs(phase) > ROUNDING else [rf"\pm {root}"])
            return [*result, self.angle_line(angle, parts)]
        a, a_display = self.named(f"A_{{{k}}}", a)
        b, b_display = self.named(f"B_{{{k}}}", b)
        root = self.atan2(sp.sqrt(a**2 + b**2 - e**2), e)
        return [*result, *a_display, *b_display,
                self.angle_line(angle, [self.atan2(b, a), rf" \pm {root}"])]

    def _quadratic(self, step: Step) -> list[dict[str, str]]:
        b, c = (self.expression(value) for value in step.values)
        value, k = self.symbol_text(step.output), self.subscript(step.output)
        result = [text_note(f"${value}$ from the distance it must make, "
                            f"${value}^{{2}} + 2 b {value} + c = 0$:")]
        b, b_display = self.named(f"b_{{{k}}}", b)
        c, c_display = self.named(f"c_{{{k}}}", c)
        root = self.printer.doprint(sp.sqrt(b**2 - c))
        return [*result, *b_display, *c_display,
                self.angle_line(value, [self.printer.doprint(-b), rf" \pm {root}"])]


def _folded(expr: sp.Expr, joint_order: Sequence[sp.Symbol]) -> sp.Expr:
    """``expr`` with products of sines and cosines folded into angle sums (c_23) where that
    shortens it."""
    if not expr.has(sp.sin, sp.cos):
        return expr
    folded = sp.trigsimp(expr)
    return folded if sp.count_ops(folded) < sp.count_ops(expr) else expr


def inverse_kinematics_context(kin: Kinematics, width: PageWidth, prefix: str
                               ) -> dict[str, Any]:
    """The section of derivation.tex: ``closed`` (whether there is a closed form), ``reason``
    (one sentence when not), ``family``, ``free_joint``, ``solutions``, ``controls``,
    ``branches`` and ``displays`` (the steps, labels ``<prefix>ik:<k>``)."""
    ik = closed_form_ik(kin)
    if isinstance(ik, NoClosedForm):
        return {"closed": False, "reason": latex_text(_sentence(ik.reason))}
    story = narrative(kin, ik)
    writer = _Writer(kin, story, width, prefix)
    robot = writer.robot
    free = None
    if ik.free_joint is not None:
        free = writer.printer.doprint(kin.q[story.free_index])
    prismatic = any(robot.moving_joints[k].type is JointType.PRISMATIC for k in story.joints.values())
    return {
        "closed": True,
        "family": _FAMILY_TEXT[ik.family],
        "family_name": ik.family.value,
        "reversed": ik.reversed,
        "free_joint": free,
        "solutions": ik.solutions,
        "controls": ik.controls,
        "branches": ", ".join(ik.branch_names),
        "prismatic": prismatic,
        "displays": writer.displays(),
    }


def _sentence(reason: str) -> str:
    """The one-line reason as a sentence of the write-up."""
    text = reason.removeprefix("no closed form: ")
    return text[0].upper() + text[1:] + "."
