"""The regressor, the base regressor and the base parameters as generated functions.

τ = Y(q, q̇, q̈) π = Y_b(q, q̇, q̈) β with β = K π (:mod:`derive.symbolic.regressor`,
:mod:`derive.symbolic.base_parameters`); K is solved with the robot's ``[parameters]`` at
their defaults, so ``base_regressor`` and ``base_parameters`` hold numbers only.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import sympy as sp

from derive.codegen.spec import Argument, Output, Routine
from derive.symbolic import budget
from derive.symbolic.base_parameters import BaseParameters, derive_base_parameters
from derive.symbolic.kinematics import Kinematics
from derive.symbolic.regressor import Regressor, derive_regressor


@dataclass(frozen=True)
class Identification:
    """The regressor and the base parameters of a robot with inertial data, as a generated
    module gives them (:func:`identification`).

    Attributes:
        regressor: Y with τ = Y π (π's names, symbols and the file's values).
        base: the base parameters β = K π and Y_b, K solved with the robot's
            ``[parameters]`` at their defaults (numbers only).
    """

    regressor: Regressor
    base: BaseParameters

    def dynamic_parameters(self, parameter_values: Mapping[sp.Symbol, sp.Expr]) -> tuple[float, ...]:
        """The file's π (P floats, SI), ``[parameters]`` at ``parameter_values``."""
        return _floats(self.regressor.parameters.values, parameter_values)

    def base_parameters(self, parameter_values: Mapping[sp.Symbol, sp.Expr]) -> tuple[float, ...]:
        """The file's β = K π (b floats, SI), ``[parameters]`` at ``parameter_values``."""
        return _floats(self.base.values, parameter_values)


def _floats(values: tuple[sp.Expr, ...], parameter_values: Mapping[sp.Symbol, sp.Expr]) -> tuple[float, ...]:
    substitutions = dict(parameter_values)
    return tuple(float(sp.sympify(value).xreplace(substitutions)) for value in values)


# Chains beyond this many joints get no regressor, base regressor or base parameters: their
# derivation and the base parameters' rank search take minutes there (16 joints: over a
# third of the time of numpy + casadi) for a use rare on such chains; a note says so.
IDENTIFICATION_MAX_DOF = 12


def identification_note(kin: Kinematics) -> str | None:
    """Why ``kin.robot`` (with inertial data) gets no identification routines, or None."""
    if kin.robot.dof <= IDENTIFICATION_MAX_DOF:
        return None
    return (f"{kin.robot.name}: regressor, base_regressor and base_parameters left out "
            f"({kin.robot.dof} joints, more than {IDENTIFICATION_MAX_DOF})")


def identification(kin: Kinematics) -> Identification:
    """The regressor and base parameters of ``kin.robot`` (which must have inertial data)."""
    reg = derive_regressor(kin)
    budget.check("the base parameters")
    return Identification(regressor=reg, base=derive_base_parameters(reg, fixed_parameters=True))


def identification_routines(ident: Identification) -> tuple[Routine, ...]:
    """``regressor`` (Y, DOF×P), ``base_regressor`` (Y_b, DOF×b) and ``base_parameters``
    (β = K π, b): τ = Y π = Y_b β for every π (SI; inputs in the file's units)."""
    reg, base = ident.regressor, ident.base
    robot = reg.kin.robot
    unit = robot.length_unit
    dof, size = reg.matrix.shape
    count = len(base.names)
    q = Argument("q", reg.q, f"joint positions, rad (revolute) or {unit} (prismatic)")
    qd = Argument("qd", reg.qd, f"joint velocities, rad/s or {unit}/s")
    qdd = Argument("qdd", reg.qdd, f"joint accelerations, rad/s² or {unit}/s²")
    # π's own symbols print as names a robot parameter may share (planar_2r's m1): the
    # routine takes fresh ones that no name of a robot file can take.
    pi_symbols = tuple(sp.Symbol(f"_pi_{name}", real=True) for name in reg.parameters.names)
    pi = Argument("pi", pi_symbols, "dynamic parameters π in DYNAMIC_PARAMETER_NAMES order, SI "
                  "(kg, kg·m, kg·m², drive parameters joint side)")
    mapping = base.map
    beta = tuple(sp.Add(*(mapping[row, column] * pi_symbols[column] for column in range(size)
                          if mapping[row, column] != 0))
                 for row in range(count))
    torque = "N·m (revolute) and N (prismatic)"
    return (
        Routine(
            name="regressor",
            summary="Regressor Y(q, q̇, q̈) of the dynamics: τ = Y π = inverse_dynamics(q, qd, qdd) "
            "for π = DYNAMIC_PARAMETERS, and linear in π for any other.",
            arguments=(q, qd, qdd),
            outputs=(Output("Y", (dof, size), reg.matrix.entries,
                            f"{torque} per unit of each entry of π (DYNAMIC_PARAMETER_NAMES order)"),),
            definitions=reg.matrix.definitions,
        ),
        Routine(
            name="base_regressor",
            summary="Base regressor Y_b(q, q̇, q̈), of full column rank: Y_b β = Y π for β = "
            "base_parameters(π), so Y_b @ BASE_PARAMETERS = inverse_dynamics(q, qd, qdd).",
            arguments=(q, qd, qdd),
            outputs=(Output("Y_b", (dof, count), base.regressor.entries,
                            f"{torque} per unit of each base parameter (BASE_PARAMETER_NAMES order)"),),
            definitions=base.regressor.definitions,
        ),
        Routine(
            name="base_parameters",
            summary="Base parameters β = K π: the b combinations of π that the dynamics "
            "determine (τ = base_regressor @ β = regressor @ π).",
            arguments=(pi,),
            outputs=(Output("beta", (count,), beta,
                            "base parameters in BASE_PARAMETER_NAMES order, SI"),),
        ),
    )
