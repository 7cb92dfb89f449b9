"""A trajectory problem as examples/trajectory_study.py writes it (minimum acceleration,
joint and velocity limits, an obstacle for the tool), solved once with the generated CasADi
Functions ``map``-ped over the knots and once with a hand-written DH product of the Puma's
table: the same optimum, with IPOPT's exact Hessian."""

from __future__ import annotations

import casadi
import numpy as np

from derive.studies.optimize import SOLVER_OPTIONS, joint_bounds
from tests.conftest import committed_module

KNOTS, DURATION, RATE_LIMIT, CLEARANCE = 20, 2.0, 1.0, 0.15
PUMA_DH = [  # (d, a, alpha) per row, metres and radians: Corke's Puma560, standard DH
    (0.67183, 0.0, np.pi / 2), (0.0, 0.4318, 0.0), (0.15005, 0.0203, -np.pi / 2),
    (0.4318, 0.0, np.pi / 2), (0.0, 0.0, -np.pi / 2), (0.0, 0.0, 0.0)]
START = np.array([0.0, np.pi / 4, -np.pi, 0.0, np.pi / 4, 0.0])  # the toolbox's qn, rad
GOAL = np.array([np.pi / 2, np.pi / 3, -2 * np.pi / 3, np.pi / 4, -np.pi / 4, np.pi / 2])


def hand_written_tool_point(q: casadi.MX) -> casadi.MX:
    """o_6 in the base frame: the product Rz(θ) Tz(d) Tx(a) Rx(α) of the six rows."""
    pose = casadi.MX.eye(4)
    for k, (d, a, alpha) in enumerate(PUMA_DH):
        c, s = casadi.cos(q[k]), casadi.sin(q[k])
        ca, sa = np.cos(alpha), np.sin(alpha)
        row = casadi.vertcat(casadi.horzcat(c, -s * ca, s * sa, a * c),
                             casadi.horzcat(s, c * ca, -c * sa, a * s),
                             casadi.horzcat(0, sa, ca, d), casadi.horzcat(0, 0, 0, 1))
        pose = casadi.mtimes(pose, row)
    return pose[:3, 3]


def obstacle_centre() -> np.ndarray:
    """Where the straight joint-space path would take the tool half-way, m."""
    return committed_module("puma560").forward((START + GOAL) / 2)[:3, 3]


def solve(tool_points) -> np.ndarray:
    """The optimal q (6 x KNOTS); ``tool_points(q)`` gives the 3 x KNOTS tool positions."""
    start, goal, obstacle = START, GOAL, obstacle_centre()
    opti = casadi.Opti()
    q, qd, qdd = (opti.variable(6, KNOTS) for _ in range(3))
    h = DURATION / (KNOTS - 1)
    a, b = qdd[:, :-1], qdd[:, 1:]
    opti.subject_to(qd[:, 1:] == qd[:, :-1] + h / 2 * (a + b))
    opti.subject_to(q[:, 1:] == q[:, :-1] + h * qd[:, :-1] + h**2 / 6 * (2 * a + b))
    opti.minimize(h / 3 * casadi.sum1(casadi.sum2(a * a + a * b + b * b)))
    opti.subject_to([q[:, 0] == start, q[:, -1] == goal, qd[:, 0] == 0, qd[:, -1] == 0])
    low, high = joint_bounds("puma560")
    opti.subject_to(opti.bounded(np.repeat(low[:, None], KNOTS, 1), q, np.repeat(high[:, None], KNOTS, 1)))
    opti.subject_to(opti.bounded(-RATE_LIMIT, qd, RATE_LIMIT))
    opti.subject_to(casadi.sum1((tool_points(q) - obstacle) ** 2) >= CLEARANCE**2)
    for k, fraction in enumerate(np.linspace(0, 1, KNOTS)):
        opti.set_initial(q[:, k], start + fraction * (goal - start))
    opti.solver("ipopt", {**SOLVER_OPTIONS, "ipopt.tol": 1e-12, "ipopt.hessian_approximation": "exact"})
    solution = opti.solve()
    assert solution.stats()["return_status"] == "Solve_Succeeded"
    return np.asarray(solution.value(q))


def test_trajectory_with_the_generated_functions_equals_the_hand_written_baseline():
    puma = committed_module("puma560", "casadi")  # as generated: --check keeps them equal
    generated = solve(lambda q: puma.forward.map(KNOTS)(q)[:3, 3::4])
    baseline = solve(lambda q: casadi.horzcat(*(hand_written_tool_point(q[:, k]) for k in range(KNOTS))))
    np.testing.assert_allclose(generated, baseline, atol=1e-7)
    # The obstacle is active: the optimum touches the ball (and the straight path does not).
    tool = committed_module("puma560").forward(generated.T)[:, :3, 3]
    assert abs(np.linalg.norm(tool - obstacle_centre(), axis=1).min() - CLEARANCE) < 1e-6  # IPOPT's tolerance
