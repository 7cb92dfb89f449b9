"""The outward pass of derive's recursive Newton–Euler: each body's force from the joint motion.

The classical form (Luh, Walker and Paul; Craig), which carries no linear velocity: ω, ω̇
and the acceleration a of each frame's origin go outwards through a point P fixed in both
links (``_Link.pivot``: o_{i−1} for standard DH, o_i for modified DH and the joint form),
a_P = Rᵀ(a + ω̇ × p_P + ω × (ω × p_P)) and, for a revolute joint about its axis through r
(frame i), a_i = a_P + ω̇_i × (−r) + ω_i × (ω_i × (−r)); a prismatic joint adds
2 ω_i × u q̇ + u q̈. The spatial form (with v) gives the same forces in a larger graph: the
Puma 560's τ took 827 CasADi instructions that way and 603 this way
(``benchmarks/casadi_graphs.py``). Vectors are in frame i, SI units.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import sympy as sp

from derive.model.robot import Joint, JointType
from derive.symbolic import budget
from derive.symbolic.vectors import Vector, add, cross, matrix_times, matrix_transpose_times, scaled


class _Recorder(Protocol):
    def vector(self, values: Sequence[sp.Expr]) -> Vector: ...


class _Link(Protocol):
    """What the pass reads of :mod:`derive.symbolic.dynamics`' ``_Link`` (see there)."""

    rotation: sp.Matrix
    pivot: Vector
    joint: Joint
    axis: Vector | None
    point: Vector | None
    mass: sp.Expr
    first_moment: Vector
    inertia: sp.Matrix
    index: int | None


def body_forces(recorder: _Recorder, links: Sequence[_Link], rates: Sequence[sp.Expr],
                accelerations: Sequence[sp.Expr], base_acceleration: Vector) -> list[tuple[Vector, Vector]]:
    """Per link, the (moment about frame i's origin, force) its body needs, frame i, SI.

    ``rates`` and ``accelerations`` are the joints' SI q̇ and q̈; ``base_acceleration`` is
    frame 0's (−g for gravity as an upward acceleration, frame 0 axes).
    """
    omega: Vector = (sp.Integer(0),) * 3  # type: ignore[assignment]
    alpha = omega
    acceleration = base_acceleration
    forces = []
    for link in links:
        budget.check(f"Newton-Euler at {link.joint.name}")
        acceleration = recorder.vector(matrix_transpose_times(
            link.rotation, _transported(recorder, acceleration, omega, alpha, link.pivot)))
        omega = recorder.vector(matrix_transpose_times(link.rotation, omega))
        alpha = recorder.vector(matrix_transpose_times(link.rotation, alpha))
        if link.index is not None:
            assert link.axis is not None and link.point is not None
            u, rate, rate_rate = link.axis, rates[link.index], accelerations[link.index]
            if link.joint.type is JointType.PRISMATIC:
                acceleration = recorder.vector(add(
                    acceleration, scaled(cross(omega, u), 2 * rate), scaled(u, rate_rate)))
            else:
                joint_omega = scaled(u, rate)
                omega = recorder.vector(add(omega, joint_omega))
                alpha = recorder.vector(add(alpha, scaled(u, rate_rate), cross(omega, joint_omega)))
                acceleration = recorder.vector(_transported(
                    recorder, acceleration, omega, alpha, scaled(link.point, -1)))
        forces.append(_body_force(recorder, link, omega, alpha, acceleration))
    return forces


def _transported(recorder: _Recorder, acceleration: Vector, omega: Vector, alpha: Vector,
                 arm: Vector) -> Vector:
    """a + ω̇ × r + ω × (ω × r): the acceleration of the point at ``arm`` of the same body."""
    return add(acceleration, cross(alpha, arm), cross(omega, recorder.vector(cross(omega, arm))))


def _body_force(recorder: _Recorder, link: _Link, omega: Vector, alpha: Vector,
                acceleration: Vector) -> tuple[Vector, Vector]:
    """(n, f) the body needs for (ω, ω̇, a of frame i's origin), about that origin.

    With a numeric non-zero mass, about the centre of mass c = h/m (I_c has the zeros I_o
    lacks): f = m (a + ω̇ × c + ω × (ω × c)), n = I_c ω̇ + ω × (I_c ω) + c × f; otherwise
    about the origin: f = m a + ω̇ × h + ω × (ω × h), n = I_o ω̇ + ω × (I_o ω) + h × a.
    """
    mass, first_moment, inertia = link.mass, link.first_moment, link.inertia
    if mass.is_Number and mass != 0:
        c = sp.Matrix(first_moment) / mass
        about_com = (inertia - mass * ((c.T * c)[0, 0] * sp.eye(3) - c * c.T)).applyfunc(sp.expand)
        com: Vector = (c[0], c[1], c[2])
        force = recorder.vector(scaled(recorder.vector(
            _transported(recorder, acceleration, omega, alpha, com)), mass))
        spin = recorder.vector(matrix_times(about_com, omega))
        return add(matrix_times(about_com, alpha), cross(omega, spin), cross(com, force)), force
    spin = recorder.vector(matrix_times(inertia, omega))
    force = add(scaled(acceleration, mass), cross(alpha, first_moment),
                cross(omega, recorder.vector(cross(omega, first_moment))))
    moment = add(matrix_times(inertia, alpha), cross(omega, spin), cross(first_moment, acceleration))
    return moment, force
