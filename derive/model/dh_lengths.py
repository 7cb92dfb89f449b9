"""DH lengths as symbols: parameters for ``--parametric`` and the write-up's a_i, d_i."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import sympy as sp

from derive.model.expression import RESERVED_NAMES
from derive.model.names import GENERATED_NAMES, default_latex, same_symbol_key
from derive.model.records import Convention, Joint, JointType, Parameter, Robot, RobotFileError


@dataclass(frozen=True)
class DhLength:
    """A constant, non-zero DH length of a row, named as the textbooks name it: ``a{i}`` and
    ``d{i}`` in the standard convention (Spong), ``a{i-1}`` and ``d{i}`` in the modified one
    (Craig: row i's a is the distance along x_{i-1}), e.g. ``a2`` (LaTeX ``a_{2}``)."""

    name: str
    field: str  # "a" or "d"
    joint: Joint

    @property
    def latex(self) -> str:
        return default_latex(self.name)


def dh_lengths(convention: Convention, joints: Sequence[Joint]) -> list[DhLength]:
    """The constant non-zero DH lengths of ``joints`` in table order: each row's a, and its d
    unless the row is prismatic (d is then its variable). Lengths written with parameters
    and zero lengths are not among them (the closed forms keep their shape)."""
    lengths = []
    for joint in joints:
        a_index = joint.index - 1 if convention is Convention.MODIFIED else joint.index
        for field_name, index in (("a", a_index), ("d", joint.index)):
            value = getattr(joint, field_name)
            if field_name == "d" and joint.type is JointType.PRISMATIC:
                continue
            if value is not None and not value.free_symbols and value != 0:
                lengths.append(DhLength(f"{field_name}{index}", field_name, joint))
    return lengths


def with_length_parameters(robot: Robot) -> Robot:
    """``robot`` with every non-zero constant DH length (a_i, and d_i of a revolute or fixed
    row) turned into a parameter of that value, so it becomes an input of the
    ``_parametric`` functions (``derive generate ROBOT --parametric``).

    The parameters are named as :class:`DhLength` names them, ``a2``, ``d4`` (``a2_dh`` when
    a joint, a parameter or a generated name, or its LaTeX symbol, is taken), and follow the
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
    parameters, changes = list(robot.parameters), {}
    for length in dh_lengths(robot.convention, robot.joints):
        joint, candidates = length.joint, (length.name, f"{length.name}_dh")
        name = next((candidate for candidate in candidates if candidate not in taken
                     and same_symbol_key(default_latex(candidate)) not in symbols), None)
        if name is None:
            raise RobotFileError(f"{path}: joint {joint.index} ({joint.name}): field "
                                 f"{length.field!r}: --parametric needs the name "
                                 f"{' or '.join(candidates)}, both are taken")
        taken.add(name)
        symbols.add(same_symbol_key(default_latex(name)))
        parameter = Parameter(name, sp.Symbol(name, real=True), getattr(joint, length.field))
        parameters.append(parameter)
        changes.setdefault(joint.index, {})[length.field] = parameter.symbol
    joints = [dataclasses.replace(joint, **changes[joint.index]) if joint.index in changes
              else joint for joint in robot.joints]
    if len(parameters) == len(robot.parameters):
        return robot
    source = dataclasses.replace(robot.source, parametric=True)
    return dataclasses.replace(robot, parameters=tuple(parameters), joints=tuple(joints), source=source)
