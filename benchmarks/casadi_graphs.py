"""CasADi graph sizes of derive's ``inverse_dynamics`` against a hand-written SX recursive
Newton–Euler (issue 26, item 2): instructions of τ, of its Jacobian in (q, q̇, q̈) and of the
Hessian of λᵀτ, for the Puma 560 (with and without Coulomb friction) and the Panda.

The peer is what a researcher writes in a hundred lines: the textbook RNEA about each
link's centre of mass (Luh–Walker–Paul for standard DH, Craig's for modified DH) on
``casadi.SX`` with the robot's numbers as derive loads them, plus armature G²Jm q̈ and the
drive friction |G|(B|G| q̇ + Tc(q̇)). derive's side is built twice: from the committed
``generated/<robot>/kinematics_casadi.py`` and from the current pipeline in this process
(derivation → ``prepare`` → the CasADi printer), so a change to the printer shows before
the lead regenerates. Both are checked against the hand RNEA numerically first.

Run: ``python -m benchmarks.casadi_graphs``.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import sys
from collections.abc import Callable

import casadi
import numpy as np

from derive.model.robot import Convention, Drive, JointType, Robot, load_robot

CHECK_TOLERANCE = 1e-9  # relative to the largest torque
GRAPH_ROBOTS = ("puma560", "panda")

SX = casadi.SX


def _value(expression: object) -> float:
    return float(expression)  # exact SymPy numbers → float


def _rotation(theta: SX, alpha: float, convention: Convention) -> SX:
    """Frame i−1 ← frame i: Rz(θ) Rx(α) (standard) or Rx(α) Rz(θ) (modified)."""
    c, s = casadi.cos(theta), casadi.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    if abs(ca) < 1e-15:
        ca = 0.0
    if abs(sa) < 1e-15:
        sa = 0.0
    if convention is Convention.STANDARD:
        return casadi.vertcat(casadi.horzcat(c, -s * ca, s * sa),
                              casadi.horzcat(s, c * ca, -c * sa),
                              casadi.horzcat(0, sa, ca))
    return casadi.vertcat(casadi.horzcat(c, -s, 0),
                          casadi.horzcat(s * ca, c * ca, -sa),
                          casadi.horzcat(s * sa, c * sa, ca))


def hand_rnea(robot: Robot, coulomb: bool = True) -> casadi.Function:
    """τ(q, q̇, q̈) by a plain SX recursive Newton–Euler of ``robot`` (revolute joints, DH rows,
    bodies about their centres of mass, no base, tool or payload), armature and friction."""
    rows = [joint for joint in robot.joints if joint.type is not JointType.FIXED]
    if (len(rows) != robot.dof or robot.base or robot.tool or robot.payload
            or any(joint.type is not JointType.REVOLUTE for joint in rows)):
        raise SystemExit(f"{robot.name}: the hand RNEA takes revolute DH chains only")
    standard = robot.convention is Convention.STANDARD
    n = robot.dof
    q, qd, qdd = SX.sym("q", n), SX.sym("qd", n), SX.sym("qdd", n)
    z = SX([0, 0, 1])
    w, wd = SX.zeros(3), SX.zeros(3)
    vd = -SX([_value(g) for g in robot.gravity])  # gravity as an upward base acceleration
    rotations, offsets, forces, moments = [], [], [], []
    for i, joint in enumerate(rows):
        alpha, a, d = _value(joint.alpha), _value(joint.a), _value(joint.d)
        R = _rotation(q[i] + _value(joint.offset), alpha, robot.convention)
        Rt = R.T
        if standard:  # frame i at the end of link i; p = origin of i seen from i−1, in i
            p = SX([a, d * math.sin(alpha), d * math.cos(alpha)])
            w_new = Rt @ (w + z * qd[i])
            wd = Rt @ (wd + z * qdd[i] + casadi.cross(w, z * qd[i]))
            w = w_new
            vd = casadi.cross(wd, p) + casadi.cross(w, casadi.cross(w, p)) + Rt @ vd
        else:  # Craig: frame i at the start of link i; p = origin of i in frame i−1
            p = SX([a, -d * math.sin(alpha), d * math.cos(alpha)])
            vd = Rt @ (casadi.cross(wd, p) + casadi.cross(w, casadi.cross(w, p)) + vd)
            w_rot = Rt @ w
            wd = Rt @ wd + casadi.cross(w_rot, z * qd[i]) + z * qdd[i]
            w = w_rot + z * qd[i]
        body = joint.body
        m = _value(body.mass)
        c = SX([_value(x) for x in body.com])
        inertia = SX(np.array(body.inertia_matrix(), dtype=float))
        vc = casadi.cross(wd, c) + casadi.cross(w, casadi.cross(w, c)) + vd
        forces.append(m * vc)
        moments.append(inertia @ wd + casadi.cross(w, inertia @ w))
        rotations.append(R)
        offsets.append(p)
    tau = []
    f, nn = SX.zeros(3), SX.zeros(3)
    for i in range(n - 1, -1, -1):
        c = SX([_value(x) for x in rows[i].body.com])
        if standard:  # Corke's rne_dh: forces in frame i, joint axis R_iᵀ z
            if i + 1 < n:
                R = rotations[i + 1]
                nn = R @ (nn + casadi.cross(R.T @ offsets[i], f))
                f = R @ f
            else:
                nn = nn + casadi.cross(offsets[i], f)
            nn = nn + casadi.cross(offsets[i] + c, forces[i]) + moments[i]
            f = f + forces[i]
            torque = casadi.dot(nn, rotations[i].T @ z)
        else:  # Craig: n_i = N_i + R n_{i+1} + c × F_i + p_{i+1} × R f_{i+1}
            if i + 1 < n:
                R = rotations[i + 1]
                rotated = R @ f
                nn = moments[i] + R @ nn + casadi.cross(c, forces[i]) + casadi.cross(offsets[i + 1], rotated)
                f = forces[i] + rotated
            else:
                nn, f = moments[i] + casadi.cross(c, forces[i]), forces[i]
            torque = nn[2]
        tau.append(torque + _drive(rows[i].drive, qd[i], qdd[i], coulomb))
    return casadi.Function("hand_rnea", [q, qd, qdd], [casadi.vertcat(*reversed(tau))],
                           ["q", "qd", "qdd"], ["tau"])


def _drive(drive: Drive, qd: SX, qdd: SX, coulomb: bool) -> SX:
    """Armature G²Jm q̈ plus friction |G|(B|G| q̇ + Tc(q̇)), Tc⁺ for q̇ > 0, Tc⁻ for q̇ < 0."""
    gear = abs(_value(drive.gear_ratio))
    armature, viscous = gear**2 * _value(drive.motor_inertia), gear**2 * _value(drive.viscous_friction)
    torque = SX(0)
    if armature:
        torque += armature * qdd
    if viscous:
        torque += viscous * qd
    positive, negative = (gear * _value(value) for value in drive.coulomb_friction)
    if coulomb and (positive or negative):
        torque += positive * (qd > 0) + negative * (qd < 0)
    return torque


def without_coulomb(robot: Robot) -> Robot:
    """``robot`` with every drive's Coulomb friction set to zero (viscous and armature kept)."""
    joints = tuple(dataclasses.replace(joint, drive=dataclasses.replace(
        joint.drive, coulomb_friction=(0, 0))) for joint in robot.joints)
    return dataclasses.replace(robot, joints=joints)


def derive_pipeline(robot: Robot) -> casadi.Function:
    """derive's ``inverse_dynamics`` from the current code: the CasADi printer's text of the
    prepared routine, executed as the template lays it out (inputs, intermediates, outputs)."""
    from derive.codegen.casadi_target import CasadiPrinter, _routine_view
    from derive.codegen.routine import dynamics_routines, prepare_recorded
    from derive.symbolic.dynamics import derive_dynamics
    from derive.symbolic.kinematics import derive_kinematics

    kin = derive_kinematics(robot)
    routine = next(r for r in dynamics_routines(derive_dynamics(kin)) if r.name == "inverse_dynamics")
    view = _routine_view(prepare_recorded(routine, kin.parameter_values), CasadiPrinter())
    (output,) = view["outputs"]
    lines = [argument["declaration"] for argument in view["arguments"]]
    lines += view["unpack"] + view["intermediates"] + [output["declaration"]] + output["assignments"]
    scope: dict[str, object] = {"casadi": casadi}
    exec("\n".join(lines), scope)  # noqa: S102 - derive's own printed text
    return casadi.Function("inverse_dynamics", [scope["q"], scope["qd"], scope["qdd"]],
                           [scope[output["variable"]]], ["q", "qd", "qdd"], ["tau"])


def generated(name: str) -> casadi.Function:
    """The committed ``generated/<name>/kinematics_casadi.py``'s ``inverse_dynamics``."""
    return importlib.import_module(f"generated.{name}.kinematics_casadi").inverse_dynamics


def graph_sizes(function: casadi.Function) -> tuple[int, int, int]:
    """Instructions of τ, of ∂τ/∂(q, q̇, q̈) and of the Hessian of λᵀτ in (q, q̇, q̈)."""
    n = function.size1_in(0)
    q, qd, qdd, lam = (SX.sym(name, n) for name in ("q", "qd", "qdd", "lam"))
    tau = function(q, qd, qdd)
    x = casadi.vertcat(q, qd, qdd)
    jacobian = casadi.Function("J", [q, qd, qdd], [casadi.jacobian(tau, x)])
    hessian, _ = casadi.hessian(casadi.dot(lam, tau), x)
    expanded = casadi.Function("tau", [q, qd, qdd], [tau])
    return (expanded.n_instructions(), jacobian.n_instructions(),
            casadi.Function("H", [q, qd, qdd, lam], [hessian]).n_instructions())


def check(function: casadi.Function, peer: casadi.Function, label: str,
          rng: np.random.Generator) -> None:
    """``function`` equals ``peer`` at 5 random states (q̇ away from 0); ``SystemExit`` if not."""
    n = peer.size1_in(0)
    for _ in range(5):
        q, qdd = rng.uniform(-2, 2, size=(2, n))
        qd = rng.uniform(0.1, 2, size=n) * rng.choice([-1, 1], size=n)
        expected = np.array(peer(q, qd, qdd)).ravel()
        got = np.array(function(q, qd, qdd)).ravel()
        error = np.max(np.abs(got - expected)) / np.max(np.abs(expected))
        if error > CHECK_TOLERANCE:
            raise SystemExit(f"{label}: inverse_dynamics differs from the hand RNEA by {error:.2e}")


def main(argv: list[str] | None = None) -> None:
    rng = np.random.default_rng(26)
    cases: list[tuple[str, Robot, bool, Callable[[], casadi.Function] | None]] = []
    for name in GRAPH_ROBOTS:
        robot = load_robot(name)
        has_coulomb = any(any(value != 0 for value in joint.drive.coulomb_friction)
                          for joint in robot.joints)
        cases.append((name, robot, True, lambda name=name: generated(name)))
        if has_coulomb:
            cases.append((f"{name}, no Coulomb", without_coulomb(robot), False, None))
    header = ("| robot | graph | generated/ | derive now | hand RNEA | now / hand |\n"
              "|---|---|---:|---:|---:|---:|")
    print(header)
    for label, robot, coulomb, committed in cases:
        peer = hand_rnea(robot, coulomb)
        current = derive_pipeline(robot)
        check(current, peer, f"{label} (derive now)", rng)
        before = None
        if committed is not None:
            before = committed()
            check(before, peer, f"{label} (generated/)", rng)
        sizes = {"now": graph_sizes(current), "hand": graph_sizes(peer),
                 "before": graph_sizes(before) if before is not None else (None,) * 3}
        for position, graph in enumerate(("τ", "∂τ/∂(q, q̇, q̈)", "∇²(λᵀτ)")):
            old = sizes["before"][position]
            now, hand = sizes["now"][position], sizes["hand"][position]
            print(f"| {label} | {graph} | {old if old is not None else '–'} | {now} | {hand} "
                  f"| {now / hand:.3f} |")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
