"""Minimum-acceleration trajectory of the Puma 560 with joint, velocity and path constraints,
written as a researcher writes it: the generated CasADi Functions, ``map``-ped over the knots,
inside one ``Opti`` problem, and the answer rechecked with the generated NumPy module.

50 knots over 2 s from the toolbox's nominal pose qn to a goal; q̈ is linear between knots,
so q̇ and q integrate it exactly. Constraints at every knot: the file's joint limits
(``JOINT_LIMITS``), |q̇| ≤ 1 rad/s (illustrative: the Puma's file has no velocity limits),
the tool point outside a ball of radius 0.15 m around the point the straight joint-space
path would take it through half-way, and its speed ‖v‖ = ‖J_v q̇‖ ≤ 0.8 m/s. Cost: ∫ ‖q̈‖² dt (exact for the linear q̈). It prints the solve time
with the Functions expanded to SX (derive's default, ``SOLVER_OPTIONS``) and without.

Run from anywhere after ``pip install -e .``:  python examples/trajectory_study.py
"""

from __future__ import annotations

import time

import casadi
import numpy as np

from derive.studies.optimize import IPOPT_QUIET, SOLVER_OPTIONS, joint_bounds, modules_for

KNOTS, DURATION = 50, 2.0                      # knots, s
VELOCITY_LIMIT = 1.0                           # rad/s, every joint (illustrative)
TOOL_SPEED_LIMIT, CLEARANCE = 0.8, 0.15        # m/s, m

puma = modules_for("puma560")  # .numpy and .casadi: the generated modules, in memory
start = np.array([0.0, np.pi / 4, -np.pi, 0.0, np.pi / 4, 0.0])  # the toolbox's qn, rad
goal = np.array([np.pi / 2, np.pi / 3, -2 * np.pi / 3, np.pi / 4, -np.pi / 4, np.pi / 2])
obstacle = puma.numpy.forward((start + goal) / 2)[:3, 3]  # m, base frame


def trajectory_problem(options: dict) -> tuple[casadi.Opti, tuple[casadi.MX, casadi.MX, casadi.MX]]:
    """The Opti problem and its variables q, q̇, q̈ (each 6 x KNOTS, one column per knot)."""
    opti = casadi.Opti()
    q, qd, qdd = (opti.variable(puma.robot.dof, KNOTS) for _ in range(3))
    h = DURATION / (KNOTS - 1)
    a, b = qdd[:, :-1], qdd[:, 1:]
    opti.subject_to(qd[:, 1:] == qd[:, :-1] + h / 2 * (a + b))
    opti.subject_to(q[:, 1:] == q[:, :-1] + h * qd[:, :-1] + h**2 / 6 * (2 * a + b))
    opti.minimize(h / 3 * casadi.sum1(casadi.sum2(a * a + a * b + b * b)))
    opti.subject_to([q[:, 0] == start, q[:, -1] == goal, qd[:, 0] == 0, qd[:, -1] == 0])
    low, high = joint_bounds("puma560")
    opti.subject_to(opti.bounded(np.repeat(low[:, None], KNOTS, 1), q, np.repeat(high[:, None], KNOTS, 1)))
    opti.subject_to(opti.bounded(-VELOCITY_LIMIT, qd, VELOCITY_LIMIT))
    poses = puma.casadi.forward.map(KNOTS)(q)            # 4 x (4 KNOTS): the knots' 4x4 side by side
    tool = poses[:3, 3::4]                                # 3 x KNOTS: the translation columns
    opti.subject_to(casadi.sum1((tool - obstacle) ** 2) >= CLEARANCE**2)
    tool_velocity = puma.casadi.twist.map(KNOTS)(q, qd)[:3, :]
    opti.subject_to(casadi.sum1(tool_velocity**2) <= TOOL_SPEED_LIMIT**2)
    for k, fraction in enumerate(np.linspace(0, 1, KNOTS)):  # initial guess: the straight line
        opti.set_initial(q[:, k], start + fraction * (goal - start))
    opti.solver("ipopt", options)
    return opti, (q, qd, qdd)


for label, options in (("expanded to SX (derive's default)", SOLVER_OPTIONS),
                       ("MX, not expanded", IPOPT_QUIET)):
    opti, variables = trajectory_problem(options)
    started = time.perf_counter()
    solution = opti.solve()
    elapsed = time.perf_counter() - started
    q, qd, qdd = (np.asarray(solution.value(v)).T for v in variables)   # (KNOTS, 6) each
    stats = solution.stats()
    evaluations = sum(value for key, value in stats.items() if key.startswith("t_wall_nlp_"))
    print(f"{label}: {stats['return_status']} in {stats['iter_count']} iterations, "
          f"{elapsed:.2f} s with the set-up, {evaluations:.3f} s of it evaluating the functions "
          f"and their derivatives (Hessian {stats['t_wall_nlp_hess_l']:.3f} s)")

# The answer, rechecked with the NumPy module at the knots (rows = knots).
tool = puma.numpy.forward(q)[:, :3, 3]
speed = np.linalg.norm(puma.numpy.twist(q, qd)[:, :3], axis=1)
low, high = joint_bounds("puma560")
print(f"cost ∫‖q̈‖² dt = {solution.value(opti.f):.4f} rad²/s³")
print(f"closest approach to the obstacle {np.linalg.norm(tool - obstacle, axis=1).min():.4f} m "
      f"(≥ {CLEARANCE}), peak tool speed {speed.max():.4f} m/s (≤ {TOOL_SPEED_LIMIT})")
print(f"peak |q̇| {np.abs(qd).max():.4f} rad/s (≤ {VELOCITY_LIMIT}), joint limits held: "
      f"{bool(np.all((q >= low - 1e-9) & (q <= high + 1e-9)))}")
