"""The dynamics' derivatives as a generated routine: ``_inverse_dynamics_partials``
([∂τ/∂q, ∂τ/∂q̇], (2, DOF, DOF)), the building block of both modules' derivative functions.

The public functions are laid out by the templates around it
(``templates/<target>/_dynamics_derivatives.py.jinja``): ``inverse_dynamics_derivatives``
returns its two matrices, ``forward_dynamics_derivatives`` applies (M diag(s))⁻¹ to them at
q̈ = forward_dynamics(q, q̇, τ) (:mod:`derive.symbolic.dynamics_derivatives`; neither exists
for a singular mass matrix, ``Dynamics.no_forward_dynamics``). The recorded
recursion's forward-mode derivatives are smaller than ``casadi.jacobian`` of the CasADi
module's ``inverse_dynamics`` (Puma 560: 4,228 against 5,171 instructions), and the implicit
form of the forward dynamics' derivatives smaller than their Jacobian through the LDLᵀ solve
(6,427 against 8,383).
"""

from __future__ import annotations

from derive.codegen.spec import Argument, Output, Routine
from derive.symbolic.dynamics import Dynamics
from derive.symbolic.dynamics_derivatives import inverse_dynamics_partials

PARTIALS = "_inverse_dynamics_partials"


def derivative_routines(dyn: Dynamics) -> tuple[Routine, ...]:
    """``_inverse_dynamics_partials(q, qd, qdd)`` → (..., 2, DOF, DOF)."""
    unit = dyn.kin.robot.length_unit
    quantity = inverse_dynamics_partials(dyn)
    return (
        Routine(
            name=PARTIALS,
            summary="Partial derivatives [∂τ/∂q, ∂τ/∂q̇] of inverse_dynamics (the building block "
            "of inverse_dynamics_derivatives" + (" and forward_dynamics_derivatives)."
                                                 if dyn.forward_dynamics is not None else ")."),
            arguments=(
                Argument("q", dyn.q, f"joint positions, rad (revolute) or {unit} (prismatic)"),
                Argument("qd", dyn.qd, f"joint velocities, rad/s or {unit}/s"),
                Argument("qdd", dyn.qdd, f"joint accelerations, rad/s² or {unit}/s²"),
            ),
            outputs=(Output("dtau", quantity.shape, quantity.entries,
                            "[∂τ/∂q, ∂τ/∂q̇]: N·m or N per rad or "
                            f"{unit} (per rad/s or {unit}/s), the module's input units"),),
            definitions=quantity.definitions,
        ),
    )
