"""The classical Newton–Euler pass (derive.symbolic.newton_euler): graph size against a hand RNEA.

Issue 26, item 2: a researcher's hand-written SX recursive Newton–Euler took 646 CasADi
instructions for the Puma 560's τ (viscous friction and armature, no Coulomb), 3,763 for its
Jacobian in (q, q̇, q̈) and 9,604 for the Hessian of λᵀτ. derive's must be no bigger
(``benchmarks/casadi_graphs.py`` measures both side by side). Counts, not times.
"""

from __future__ import annotations

import casadi
import pytest

from benchmarks.casadi_graphs import derive_pipeline, graph_sizes, hand_rnea, without_coulomb
from derive.model.robot import load_robot

HAND_PUMA = (646, 3763, 9604)  # the issue's hand RNEA: τ, ∂τ/∂(q, q̇, q̈), ∇²(λᵀτ)


@pytest.fixture(scope="module")
def puma() -> casadi.Function:
    return derive_pipeline(without_coulomb(load_robot("puma560")))


def test_puma_graphs_no_bigger_than_the_issues_hand_rnea(puma):
    sizes = graph_sizes(puma)
    assert all(size <= hand for size, hand in zip(sizes, HAND_PUMA, strict=True)), sizes


def test_puma_torques_equal_the_hand_rnea(puma):
    peer = hand_rnea(without_coulomb(load_robot("puma560")), coulomb=False)
    q, qd, qdd = [0.3, -0.7, 1.1, 0.2, -0.4, 0.9], [0.5, -1.2, 0.8, 1.5, -0.3, 0.7], [1, 2, -1, 0.5, -2, 1]
    expected = peer(q, qd, qdd).full().ravel()
    got = puma(q, qd, qdd).full().ravel()
    assert abs(got - expected).max() <= 1e-12 * abs(expected).max()


def test_panda_graphs_no_bigger_than_a_hand_rnea():
    """The Panda has no number in the issue: the peer is benchmarks/casadi_graphs.py's own
    hand-written SX RNEA of the same file, built in the same CasADi."""
    robot = without_coulomb(load_robot("panda"))
    derived, peer = derive_pipeline(robot), hand_rnea(robot, coulomb=False)
    q, qd = [0.3, -0.7, 1.1, 0.2, -0.4, 0.9, 0.6], [0.5, -1.2, 0.8, 1.5, -0.3, 0.7, -1]
    qdd = [1, 2, -1, 0.5, -2, 1, 3]
    expected = peer(q, qd, qdd).full().ravel()
    assert abs(derived(q, qd, qdd).full().ravel() - expected).max() <= 1e-12 * abs(expected).max()
    sizes, hand = graph_sizes(derived), graph_sizes(peer)
    assert all(size <= other for size, other in zip(sizes, hand, strict=True)), (sizes, hand)
