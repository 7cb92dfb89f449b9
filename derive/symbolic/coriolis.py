"""C(q, q̇) of a long chain from the recursion: per column one outward and one inward pass.

C = Σ_i J_iᵀ (I_i J̇_i + B_i(v_i) J_i) with the body-level factor
B(v) w = ½ (v ×* I w − I (v × w) + w ×* I v) (Echeandia and Wensing, "Numerical methods to
compute the Coriolis matrix and Christoffel symbols for rigid-body systems", 2021) is the C of
the Christoffel symbols of M — the same matrix, so Ṁ − 2C is skew-symmetric and C q̇ is the
bias at q̈ = 0 without gravity. Column k (joint k at unit SI rate) carries w_i = J_i e_k and
a_i = J̇_i e_k outwards from joint k (a_k = v_k × S_k, then both transformed frame to frame),
each body's force I a + B(v) w inwards, and reads Sᵀ of the sum at every joint: O(N) recorded
terms per column and O(N²) for C, where the Christoffel symbols of a written-out M take
O(N³) (N derivatives of M's O(N²) intermediates) — 16 joints: 5,601 definitions against
about 27,000. Vectors in frame i, SI units, as in :mod:`derive.symbolic.dynamics`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

import sympy as sp

from derive.symbolic import budget
from derive.symbolic.recorder import Recorder
from derive.symbolic.spatial import (
    Inertia,
    Pair,
    force_cross,
    inertia_times,
    motion_cross,
    transform_force,
    transform_motion,
)
from derive.symbolic.vectors import Vector, add, scaled, zero


class _Link(Protocol):
    """What the recursion reads of :mod:`derive.symbolic.dynamics`' ``_Link``."""

    rotation: sp.Matrix
    origin: Vector
    mass: sp.Expr
    first_moment: Vector
    inertia: sp.Matrix
    index: int | None


def recursive_coriolis(recorder: Recorder, links: Sequence[_Link], rates: Sequence[sp.Expr],
                       motion: Callable[[_Link, sp.Expr], Pair],
                       joint_force: Callable[[_Link, Vector, Vector], sp.Expr]) -> list[list[sp.Expr]]:
    """C(q, q̇), DOF×DOF in SI coordinates, for SI ``rates``; ``motion(link, rate)`` is the
    joint's own motion S·rate in frame i and ``joint_force(link, n, f)`` is Sᵀ·(n, f)."""
    velocities: list[Pair] = []
    momenta: list[Pair] = []
    omega, velocity = zero(), zero()
    for link in links:
        omega, velocity = transform_motion(recorder, link, omega, velocity)
        if link.index is not None:
            joint_omega, joint_velocity = motion(link, rates[link.index])
            omega = recorder.vector(add(omega, joint_omega))
            velocity = recorder.vector(add(velocity, joint_velocity))
        velocities.append((omega, velocity))
        moment, linear = inertia_times(_inertia(link), omega, velocity)
        momenta.append((recorder.vector(moment), recorder.vector(linear)))
    dof = len(rates)
    matrix: list[list[sp.Expr]] = [[sp.Integer(0)] * dof for _ in range(dof)]
    for start, link in enumerate(links):
        if link.index is None:
            continue
        budget.check(f"the Coriolis matrix at column {link.index + 1}")
        forces = _column_forces(recorder, links, start, velocities, momenta, motion(link, sp.Integer(1)))
        carried = (zero(), zero())
        for position in range(len(links) - 1, -1, -1):
            current = links[position]
            if position >= start:
                own = forces[position - start]
                carried = (recorder.vector(add(own[0], carried[0])),
                           recorder.vector(add(own[1], carried[1])))
            if current.index is not None:
                matrix[current.index][link.index] = recorder.record(joint_force(current, *carried))
            if position > 0:
                carried = transform_force(recorder, current, *carried)
    return matrix


def _column_forces(recorder: Recorder, links: Sequence[_Link], start: int,
                   velocities: Sequence[Pair], momenta: Sequence[Pair], axis: Pair) -> list[Pair]:
    """I a + B(v) w of the bodies from ``start`` on, for w = J_i e_k and a = J̇_i e_k."""
    unit: Pair = (recorder.vector(axis[0]), recorder.vector(axis[1]))
    rate = motion_cross(velocities[start], unit)
    rate = (recorder.vector(rate[0]), recorder.vector(rate[1]))
    forces = []
    for position in range(start, len(links)):
        link = links[position]
        if position > start:
            unit = transform_motion(recorder, link, *unit)
            rate = transform_motion(recorder, link, *rate)
        inertia = _inertia(link)
        moment, force = inertia_times(inertia, *rate)
        spun = inertia_times(inertia, *motion_cross(velocities[position], unit))
        of_unit = inertia_times(inertia, *unit)
        of_unit = (recorder.vector(of_unit[0]), recorder.vector(of_unit[1]))
        first = force_cross(velocities[position], of_unit)
        second = force_cross(unit, momenta[position])
        half = sp.Rational(1, 2)
        forces.append((
            recorder.vector(add(moment, scaled(add(first[0], scaled(spun[0], -1), second[0]), half))),
            recorder.vector(add(force, scaled(add(first[1], scaled(spun[1], -1), second[1]), half))),
        ))
    return forces


def _inertia(link: _Link) -> Inertia:
    return (link.mass, link.first_moment, link.inertia)
