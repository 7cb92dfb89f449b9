"""DH lengths as symbols: parameters for ``--parametric`` and the write-up's a_i, d_i."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import sympy as sp

from derive.model.expression import RESERVED_NAMES
from derive.model.names import GENERATED_NAMES, default_latex, same_symbol_key
from derive.model.records import Convention, Joint, JointType, Parameter, Robot, RobotFileError


def length_symbols(convention: Convention, joints: Sequence[Joint]) -> list[tuple[str, Joint]]:
    """LaTeX symbols of the non-zero constant DH lengths, for ``latex_lengths = "symbols"``:
    ``a_{i}`` (``a_{i-1}`` in the modified convention) and ``d_{i}`` of a row with a number
    there (a prismatic row's d is its variable), each with its row, e.g. ``("a_{2}", joint 2)``."""
    result = []
    for joint in joints:
        a_index = joint.index - 1 if convention is Convention.MODIFIED else joint.index
        if joint.a is not None and joint.a.is_Number and joint.a != 0:
            result.append((f"a_{{{a_index}}}", joint))
        if (joint.type is not JointType.PRISMATIC and joint.d is not None and joint.d.is_Number
                and joint.d != 0):
            result.append((f"d_{{{joint.index}}}", joint))
    return result


def with_length_parameters(robot: Robot) -> Robot:
    """``robot`` with every non-zero constant DH length (a_i, and d_i of a revolute or fixed
    row) turned into a parameter of that value, so it becomes an input of the
    ``_parametric`` functions (``derive generate ROBOT --parametric``).

    The parameters are named after the field and the row, ``a2``, ``d4`` (``a2_dh`` when a
    joint, a parameter or a generated name, or its LaTeX symbol, is taken), and follow the
    file's own parameters. Zero lengths stay zero (the closed forms keep their shape), as do
    lengths the file already writes with parameters, angles and the base and tool.

    A robot without such a length (its lengths all parameters already) is returned as it is.

    Raises:
        RobotFileError: the robot is not a DH table (a joint-form file or a URDF).
    """
    path = robot.source.path
    if not robot.convention.is_dh:
        raise RobotFileError(f"{path}: --parametric turns DH lengths (a, d) into parameters; "
                             "this chain is in the joint form (origins and axes), expected a DH table")
    taken = {joint.name for joint in robot.joints} | {p.name for p in robot.parameters}
    taken |= RESERVED_NAMES | GENERATED_NAMES
    symbols = {same_symbol_key(default_latex(p.name)) for p in robot.parameters}
    symbols |= {same_symbol_key(joint.latex) for joint in robot.moving_joints}
    parameters, joints = list(robot.parameters), []
    for joint in robot.joints:
        changes = {}
        for field_name in ("a", "d"):
            value = getattr(joint, field_name)
            if value is None or value.free_symbols or value == 0:
                continue  # the joint variable, a length written with parameters, or zero
            name = next((candidate for candidate in (f"{field_name}{joint.index}", f"{field_name}{joint.index}_dh")
                         if candidate not in taken
                         and same_symbol_key(default_latex(candidate)) not in symbols), None)
            if name is None:
                raise RobotFileError(f"{path}: joint {joint.index} ({joint.name}): field {field_name!r}: "
                                     f"--parametric needs the name {field_name}{joint.index} or "
                                     f"{field_name}{joint.index}_dh, both are taken")
            taken.add(name)
            symbols.add(same_symbol_key(default_latex(name)))
            parameter = Parameter(name, sp.Symbol(name, real=True), value)
            parameters.append(parameter)
            changes[field_name] = parameter.symbol
        joints.append(dataclasses.replace(joint, **changes) if changes else joint)
    if len(parameters) == len(robot.parameters):
        return robot
    source = dataclasses.replace(robot.source, parametric=True)
    return dataclasses.replace(robot, parameters=tuple(parameters), joints=tuple(joints), source=source)
