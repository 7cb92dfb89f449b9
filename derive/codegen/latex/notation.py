"""Which LaTeX each symbol gets: joints, lengths, dotted rates, the c_{23} shorthand, its legend."""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import sympy as sp

from derive.codegen.latex.measure import PageWidth, latex_width
from derive.codegen.latex.printer import LatexKinematicsPrinter, latex_text
from derive.codegen.latex.tables import table_value
from derive.model.names import same_symbol_key
from derive.model.robot import JointType, Robot, default_latex, dh_lengths
from derive.symbolic.kinematics import Kinematics, derive_kinematics


def shorthand_subscripts(robot: Robot, symbols: Sequence[sp.Symbol],
                         angles: Iterable[sp.Expr]) -> dict[sp.Expr, str]:
    """Subscript of each angle that is a sum or difference of revolute joint variables.

    ``θ_2 + θ_3`` → ``23`` when every revolute joint's symbol is one stem with a number
    (``\\theta_{1}`` … ``\\theta_{6}``), else the symbols themselves: ``φ + θ − ψ`` →
    ``\\phi+\\theta-\\psi``. Positive terms come first, each group in table order.
    """
    revolute = [(joint, symbol) for joint, symbol in zip(robot.moving_joints, symbols, strict=True)
                if joint.type is JointType.REVOLUTE]
    numbered = [re.fullmatch(r"(.+?)_\{?(\d+)\}?", joint.latex) for joint, _ in revolute]
    if numbered and all(numbered) and len({m.group(1) for m in numbered if m}) == 1:
        digits = [m.group(2) for m in numbered if m]
        separator = "," if any(len(d) > 1 for d in digits) else ""
        index = dict(zip((s for _, s in revolute), digits, strict=True))
    else:  # c_{\phi+\theta}: juxtaposed symbols would read as a product
        separator = "+"
        index = {symbol: joint.latex for joint, symbol in revolute}
    order = list(index)
    result = {}
    for angle in angles:
        terms = angle.as_coefficients_dict()
        if 1 not in terms.values() or not all(
            symbol in index and coefficient in (1, -1) for symbol, coefficient in terms.items()
        ):
            continue
        plus = separator.join(index[s] for s in order if terms.get(s) == 1)
        minus = "".join("-" + index[s] for s in order if terms.get(s) == -1)
        result[angle] = plus + minus
    return result


def trig_angles(matrices: Iterable[sp.Matrix], symbols: Sequence[sp.Symbol]) -> list[sp.Expr]:
    """Every argument of a sine or cosine, by number of terms, then joints in table order."""
    angles = {function.args[0] for matrix in matrices for entry in matrix
              for function in entry.atoms(sp.sin, sp.cos)}

    def key(angle: sp.Expr) -> tuple[int, list[int], Any]:
        used = [position for position, symbol in enumerate(symbols) if symbol in angle.free_symbols]
        return (len(sp.Add.make_args(angle)), used, sp.default_sort_key(angle))

    return sorted(angles, key=key)


def symbol_list(symbols: Sequence[str], width: PageWidth) -> str:
    """``symbols`` separated by commas, for inline math; a list wider than half a line may
    break after each comma (TeX breaks inline math only after relations and operators)."""
    if latex_width(", ".join(symbols)) <= width.line / 2:
        return ", ".join(symbols)
    return r",\allowbreak ".join(symbols)


def symbol_clashes(robot: Robot) -> list[str]:
    """Sentences for joint variables whose symbol reads as another row's DH parameter (the
    HSR's prismatic ``d_{1}`` of row 3, where row 1 has a d_i of its own)."""
    unit = latex_text(robot.length_unit)
    parameter = {"d": "d_{i}", "a": "a_{i}", r"\theta": r"\theta_{i}", r"\alpha": r"\alpha_{i}"}
    sentences = []
    for joint in robot.moving_joints:
        match = re.fullmatch(r"(d|a|\\theta|\\alpha)_\{?(\d+)\}?", joint.latex)
        if not robot.convention.is_dh or match is None or int(match.group(2)) == joint.index:
            continue
        letter, row = match.group(1), int(match.group(2))
        if not 1 <= row <= len(robot.joints):
            continue
        other = robot.joints[row - 1]
        value = {"d": other.d, "a": other.a}.get(letter)
        known = value is not None and value.is_Number
        row_value = f" (${table_value(value)}$ {unit})" if known else ""
        sentences.append(
            f"${joint.latex}$ is the variable of row~{joint.index} "
            f"(\\texttt{{{latex_text(joint.name)}}}), not the ${parameter[letter]}$ of "
            f"row~{row}{row_value}")
    return sentences


def with_length_symbols(
    kin: Kinematics,
) -> tuple[Kinematics, dict[sp.Symbol, tuple[str, sp.Expr]]]:
    """The kinematics of ``kin.robot`` with its constant DH lengths as symbols (the robot
    option ``latex_lengths``, ``"symbols"`` by default), and each symbol's LaTeX and value;
    the robot record itself keeps the numbers (the DH table prints them). A length whose
    symbol is a joint variable's or a parameter's keeps its number."""
    robot = kin.robot
    lengths: dict[sp.Symbol, tuple[str, sp.Expr]] = {}
    joints = {joint.index: joint for joint in robot.joints}
    taken = {same_symbol_key(joint.latex) for joint in robot.moving_joints}
    taken |= {same_symbol_key(default_latex(p.name)) for p in robot.parameters}
    for length in dh_lengths(robot.convention, robot.joints):
        if same_symbol_key(length.latex) in taken:
            continue  # the HSR's d_1 of row 1 (its d_1 is joint 3): the number stays
        index, field = length.joint.index, length.field
        symbol = sp.Symbol(f"derive_length_{field}{index}", real=True)
        lengths[symbol] = (length.latex, getattr(length.joint, field))
        joints[index] = dataclasses.replace(joints[index], **{field: symbol})
    symbolic = derive_kinematics(dataclasses.replace(robot, joints=tuple(joints.values())))
    return dataclasses.replace(symbolic, robot=robot), lengths


def numbered_symbols(robot: Robot) -> Robot:
    """``robot`` with its joint variables written ``q_{1}`` … ``q_{n}`` when it is of the joint
    form and a moving joint's symbol is its name in ``\\mathrm`` (a URDF's
    ``shoulder_pan_joint``, too wide for a formula); otherwise ``robot`` itself."""
    moving = robot.moving_joints
    names = [f"q_{{{k}}}" for k in range(1, len(moving) + 1)]
    if (robot.convention.is_dh or not any(j.latex.startswith(r"\mathrm{") for j in moving)
            or {default_latex(p.name) for p in robot.parameters} & set(names)):
        return robot
    symbols = iter(names)
    return dataclasses.replace(robot, joints=tuple(
        dataclasses.replace(joint, latex=next(symbols)) if joint.is_moving else joint
        for joint in robot.joints))


def shorthand_legend(subscripts: Mapping[sp.Expr, str], plain: LatexKinematicsPrinter,
                     width: PageWidth) -> dict[str, Any] | None:
    """The shorthand's legend as ``alignat`` rows: ``c_{…} = \\cos …, s_{…} = \\sin …`` side by
    side when the widest pair fits ``width``, else one per row; one rule per kind of angle
    (``c_{ij} = \\cos(q_{i} + q_{j})``) when the subscripts are joint numbers; None without
    shorthand."""
    if not subscripts:
        return None
    rules = _generic_rules(subscripts, plain)
    items = rules if rules is not None else [
        (sub, _argument_text(plain, angle)) for angle, sub in subscripts.items()]
    pairs = [(rf"c_{{{sub}}} &= \cos{argument}", rf"s_{{{sub}}} &= \sin{argument}")
             for sub, argument in items]
    widest = max(latex_width(cosine) + latex_width(sine) for cosine, sine in pairs) + 2.45
    if widest <= width.line:
        return {"columns": 2, "rows": [f"{cosine}, &\\qquad {sine}" for cosine, sine in pairs]}
    return {"columns": 1, "rows": [row for cosine, sine in pairs for row in (f"{cosine},", sine)]}


def _generic_rules(subscripts: Mapping[sp.Expr, str], plain: LatexKinematicsPrinter
                   ) -> list[tuple[str, str]] | None:
    r"""The legend as the textbooks give it, one rule per kind of angle: ``c_{i} = \cos
    q_{i}``, ``c_{ij} = \cos(q_{i} + q_{j})``, … (letters for the joint numbers); None
    unless every subscript is made of joint numbers (``23``, ``2-3``, ``1,10``)."""
    if not all(re.fullmatch(r"[\d,\-]+", sub) for sub in subscripts.values()):
        return None
    rules: dict[tuple[int, int], tuple[str, str]] = {}
    for angle, sub in subscripts.items():
        terms = angle.as_coefficients_dict()
        symbols = sorted(terms, key=lambda symbol: plain.ordered_position(symbol))
        kind = (sum(1 for s in symbols if terms[s] == 1), sum(1 for s in symbols if terms[s] == -1))
        if kind in rules:
            continue
        letters = dict(zip(symbols, "ijklmnpr", strict=False))
        argument = _argument_text(plain, angle)
        for symbol, letter in letters.items():
            latex = plain.doprint(symbol)
            stem = re.fullmatch(r"(.+?)_\{?\d+\}?", latex)
            argument = argument.replace(latex, f"{stem.group(1) if stem else latex}_{{{letter}}}")
        separator = "," if "," in sub else ""
        generic = (separator.join(letters[s] for s in symbols if terms[s] == 1)
                   + "".join("-" + letters[s] for s in symbols if terms[s] == -1))
        rules[kind] = (generic, argument)
    return [rules[kind] for kind in sorted(rules, key=lambda kind: (sum(kind), kind[1]))]


def _argument_text(printer: LatexKinematicsPrinter, angle: sp.Expr) -> str:
    return f" {printer.doprint(angle)}" if angle.is_Symbol else f"({printer.angle_text(angle)})"


def dotted(latex: str, command: str) -> str:
    """A joint symbol with ``\\dot`` or ``\\ddot`` over its letter.

    Example:
        >>> dotted(r"\\theta_{1}", r"\\dot")
        '\\\\dot{\\\\theta}_{1}'
    """
    match = re.fullmatch(r"(\\[A-Za-z]+|[A-Za-z])('*)(_.*)?", latex)
    if match is None:
        return rf"{command}{{{latex}}}"
    letter, primes, subscript = match.groups()
    return rf"{command}{{{letter}}}{primes}{subscript or ''}"
