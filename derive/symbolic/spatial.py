"""Spatial algebra in 3-vector pairs for the dynamics' recursions: motions (ω, v) at a frame's
origin, forces (n, f) about it, their transforms between neighbouring frames and products.

A link gives its rotation R (frame i−1 ← frame i) and origin p (frame i−1, m); every
transformed component is recorded by the caller's recorder, so each is written once.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import sympy as sp

from derive.symbolic.vectors import Vector, add, cross, matrix_times, matrix_transpose_times, scaled

Pair = tuple[Vector, Vector]
Inertia = tuple[sp.Expr, Vector, sp.Matrix]  # (m, h = m c, I_o about the frame's origin)


class _Recorder(Protocol):
    def vector(self, values: Sequence[sp.Expr]) -> Vector: ...


class _Link(Protocol):
    rotation: sp.Matrix
    origin: Vector


def transform_motion(recorder: _Recorder, link: _Link, omega: Vector, velocity: Vector) -> Pair:
    """A motion (ω, v) of frame i−1 expressed in frame i: (Rᵀω, Rᵀ(v + ω × p))."""
    rotated_omega = recorder.vector(matrix_transpose_times(link.rotation, omega))
    rotated_velocity = recorder.vector(
        matrix_transpose_times(link.rotation, add(velocity, cross(omega, link.origin))))
    return rotated_omega, rotated_velocity


def transform_force(recorder: _Recorder, link: _Link, moment: Vector, force: Vector) -> Pair:
    """A force (n, f) of frame i expressed in frame i−1: (R n + p × R f, R f)."""
    rotated_force = recorder.vector(matrix_times(link.rotation, force))
    rotated_moment = recorder.vector(
        add(matrix_times(link.rotation, moment), cross(link.origin, rotated_force)))
    return rotated_moment, rotated_force


def inertia_times(inertia: Inertia, omega: Vector, velocity: Vector) -> Pair:
    """Momentum of a motion: (I_o ω + h × v, m v − h × ω)."""
    mass, first_moment, rotational = inertia
    moment = add(matrix_times(rotational, omega), cross(first_moment, velocity))
    linear = add(scaled(velocity, mass), scaled(cross(first_moment, omega), -1))
    return moment, linear


def motion_cross(first: Pair, second: Pair) -> Pair:
    """Motions' cross product (ω₁, v₁) × (ω₂, v₂) = (ω₁ × ω₂, ω₁ × v₂ + v₁ × ω₂)."""
    return (cross(first[0], second[0]), add(cross(first[0], second[1]), cross(first[1], second[0])))


def force_cross(motion: Pair, force: Pair) -> Pair:
    """A motion (ω, v) crossed with a force (n, f): (ω × n + v × f, ω × f)."""
    return (add(cross(motion[0], force[0]), cross(motion[1], force[1])), cross(motion[0], force[1]))
