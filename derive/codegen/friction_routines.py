"""The dynamics split for optimal control: the rigid terms without friction, the bias
h(q, q̇) and a smooth Coulomb model, as generated routines (issue 26, item 3).

Each is the recorded recursion of ``inverse_dynamics`` with its friction changed, so the
graphs are those of the recursion, not of M, C and g multiplied out:

- ``rigid_body_dynamics(q, qd, qdd)`` = M(q) s∘q̈ + C(q, q̇) s∘q̇ + g(q): ``inverse_dynamics``
  without the drives' friction. The motor armature G²·Jm stays (it is an inertia, on M's
  diagonal): this is Pinocchio's ``rnea`` with ``model.armature`` set;
- ``nonlinear_effects(q, qd)`` = h = C(q, q̇) s∘q̇ + g(q), the same at q̈ = 0 (Pinocchio's
  ``nonLinearEffects``), so τ = M s∘q̈ + h + friction(q̇);
- ``friction_smooth(qd, epsilon)`` and ``inverse_dynamics_smooth(q, qd, qdd, epsilon)``:
  ``friction`` and ``inverse_dynamics`` with σ = sign(q̇) replaced by σ_ε = tanh(q̇/ε) per
  joint, in the Coulomb term σ (Tc⁺ − Tc⁻)/2 + σ² (Tc⁺ + Tc⁻)/2 (= Tc⁺ for q̇ > 0, Tc⁻ for
  q̇ < 0); the viscous term is unchanged. ε > 0 is a velocity, one per joint in the inputs'
  units (rad/s, or the file's length unit per s); |σ_ε − sign(q̇)| ≤ 2 exp(−2|q̇|/ε), so the
  smooth torques differ from the exact ones by at most 1e-9 of the joint-side Coulomb
  torque |G| Tc for |q̇| ≥ 11 ε (1e-17 at 20 ε), and converge to them for every q̇ ≠ 0 as
  ε → 0. At q̇ = 0 they are smooth, with slope (Tc⁺ − Tc⁻)|G|/(2ε).

Use the smooth pair in a gradient-based NLP (IPOPT stalls on sign(q̇)'s step) and the
exact ``inverse_dynamics``/``forward_dynamics`` to simulate or to check a solution.
"""

from __future__ import annotations

import sympy as sp

from derive.codegen.spec import Argument, Output, Routine
from derive.symbolic.dynamics import Dynamics, Quantity, rate_symbols

SMOOTH_SUMMARY = ("σ = tanh(q̇/ε) in place of sign(q̇) in the Coulomb term (exact as ε → 0; "
                  "within 1e-9 of |G| Tc for |q̇| ≥ 11 ε); for gradient-based solvers such as "
                  "IPOPT, the exact function for simulation.")


def friction_routines(dyn: Dynamics) -> tuple[Routine, ...]:
    """``rigid_body_dynamics``, ``nonlinear_effects``, ``friction_smooth`` and
    ``inverse_dynamics_smooth`` of ``dyn`` (see the module docstring)."""
    unit = dyn.kin.robot.length_unit
    q = Argument("q", dyn.q, f"joint positions, rad (revolute) or {unit} (prismatic)")
    qd = Argument("qd", dyn.qd, f"joint velocities, rad/s or {unit}/s")
    qdd = Argument("qdd", dyn.qdd, f"joint accelerations, rad/s² or {unit}/s²")
    epsilon = Argument("epsilon", rate_symbols(dyn.kin, "epsilon"),
                       f"velocity scale ε > 0 of each joint's smooth Coulomb friction, rad/s or "
                       f"{unit}/s like qd (e.g. 0.01 rad/s)")
    forces = "joint torques N·m (revolute) and forces N (prismatic)"
    smooth = _smooth_signs(dyn, epsilon.symbols)
    rigid = _without_friction(dyn)
    at_rest = {symbol: sp.Integer(0) for symbol in dyn.qdd}
    bias = Quantity(shape=rigid.shape,
                    entries=tuple(entry.xreplace(at_rest) for entry in rigid.entries),
                    definitions=tuple((symbol, expression.xreplace(at_rest))
                                      for symbol, expression in rigid.definitions))

    def routine(name: str, summary: str, arguments: tuple[Argument, ...], output: str,
                quantity: Quantity, description: str) -> Routine:
        return Routine(name=name, summary=summary, arguments=arguments,
                       outputs=(Output(output, quantity.shape, quantity.entries, description),),
                       definitions=quantity.definitions)

    return (
        routine("rigid_body_dynamics", "Rigid-body torques M(q) s∘q̈ + C(q, q̇) s∘q̇ + g(q): "
                "inverse_dynamics without the drives' friction, motor armature included "
                "(Pinocchio's rnea with model.armature).", (q, qd, qdd), "tau_rb", rigid, forces),
        routine("nonlinear_effects", "Bias torques h(q, q̇) = C(q, q̇) s∘q̇ + g(q), no friction "
                "(Pinocchio's nonLinearEffects): tau = M s∘q̈ + h + friction(q̇).", (q, qd), "h",
                bias, forces),
        routine("friction_smooth", "Smooth friction: friction(q̇) with " + SMOOTH_SUMMARY,
                (qd, epsilon), "tau_f", _replaced(dyn.friction, smooth), forces),
        routine("inverse_dynamics_smooth", "Inverse dynamics with smooth friction, "
                "rigid_body_dynamics + friction_smooth: inverse_dynamics with " + SMOOTH_SUMMARY,
                (q, qd, qdd, epsilon), "tau", _replaced(dyn.inverse_dynamics, smooth), forces),
    )


def _smooth_signs(dyn: Dynamics, epsilon: tuple[sp.Symbol, ...]) -> dict[sp.Expr, sp.Expr]:
    """sign(s q̇_k) → tanh(q̇_k / ε_k) for every sign the friction terms hold."""
    scale = dict(zip(dyn.qd, epsilon, strict=True))
    replacements: dict[sp.Expr, sp.Expr] = {}
    for entry in dyn.friction.entries:
        for sign in sp.sympify(entry).atoms(sp.sign):
            (rate,) = sign.free_symbols
            replacements[sign] = sp.tanh(rate / scale[rate])
    return replacements


def _replaced(quantity: Quantity, replacements: dict[sp.Expr, sp.Expr]) -> Quantity:
    return Quantity(shape=quantity.shape,
                    entries=tuple(sp.sympify(entry).xreplace(replacements)
                                  for entry in quantity.entries),
                    definitions=tuple((symbol, expression.xreplace(replacements))
                                      for symbol, expression in quantity.definitions))


def _without_friction(dyn: Dynamics) -> Quantity:
    """``inverse_dynamics`` with each joint's friction taken out of its last definition.

    The recursion records τ_k = (rigid terms) + armature q̈_k + friction_k last, so subtracting
    friction_k there cancels its terms exactly (SymPy collects like terms of a sum).
    """
    inverse = dyn.inverse_dynamics
    definitions = dict(inverse.definitions)
    entries = list(inverse.entries)
    for k, friction in enumerate(dyn.friction.entries):
        if friction == 0:
            continue
        if entries[k] in definitions:
            definitions[entries[k]] = definitions[entries[k]] - friction
        else:
            entries[k] = entries[k] - friction
    result = Quantity(shape=inverse.shape, entries=tuple(entries),
                      definitions=tuple(definitions.items()))
    leftover = [expression for expression in (*result.entries, *definitions.values())
                if sp.sympify(expression).has(sp.sign)]
    if leftover:
        raise AssertionError(f"friction left in the rigid-body torques: {leftover[0]}")
    return result
