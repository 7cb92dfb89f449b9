"""J̇ = dJ/dt along a motion (q, q̇): the rate of the geometric Jacobian, column by column.

Built from the same axes and points as the Jacobian (``Kinematics.joint_axes``, the tool
point o_n and J's linear rows), not by differentiating J's entries, so its size grows as
DOF² products of the frames' closed forms rather than with the written-out entries.
Joint i's axis z_i (through the point o_i) is carried by the bodies before it, so it turns
with their angular velocity ω_<i = Σ_{k<i, revolute} z_k q̇_k:

    ż_i = ω_<i × z_i
    revolute:  J̇_i = [ż_i × r_i + z_i × (ω_<i × r_i + Σ_{k≥i} J_v,k q̇_k);  ż_i],  r_i = o_n − o_i
    prismatic: J̇_i = [ż_i; 0]

(ṗ − ȯ_i = ω_<i × r_i + Σ_{k≥i} J_v,k q̇_k: the part of the tool point's velocity the
joints before i give is the rigid motion of the point o_i's body). Rows [v; ω], base frame,
reference point o_n, like J; units: length unit/s per rad (or 1/s for prismatic columns).

For the recursive form of a long chain (``Kinematics.definitions``), the running sums ω_<i
and Σ_{k≥i} J_v,k q̇_k are intermediate symbols too (``_omega<i>_<row>``,
``_later<i>_<row>``), so J̇ stays linear in the number of joints as J does.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from derive.model.robot import JointType
from derive.symbolic.kinematics import Kinematics


@dataclass(frozen=True)
class JacobianRate:
    """J̇(q, q̇) column by column, written in ``definitions`` (in evaluation order, each in q,
    q̇, the kinematics' intermediates and earlier symbols; empty for the closed form)."""

    columns: tuple[sp.Matrix, ...]
    qd: tuple[sp.Symbol, ...]
    definitions: tuple[tuple[sp.Symbol, sp.Expr], ...]

    @property
    def matrix(self) -> sp.Matrix:
        """6×DOF J̇, rows [v; ω]."""
        return sp.Matrix.hstack(*self.columns)

    @property
    def bias(self) -> sp.Matrix:
        """6×1 J̇ q̇: the last frame's acceleration [a; α] at q̈ = 0 (base frame, at o_n),
        summed from the columns (the shared sums keep it linear in DOF)."""
        return sum((column * rate for column, rate in zip(self.columns, self.qd, strict=True)),
                   sp.zeros(6, 1))


def jacobian_rate(kin: Kinematics, qd: tuple[sp.Symbol, ...]) -> JacobianRate:
    """The columns of J̇, each 6×1; ω_<i and Σ_{k≥i} J_v,k q̇_k as running sums, named in the
    recursive form."""
    definitions: list[tuple[sp.Symbol, sp.Expr]] = []

    def named(vector: sp.Matrix, name: str) -> sp.Matrix:
        if not kin.definitions:
            return vector
        result = vector.copy()
        for row, entry in enumerate(vector):
            if not entry.is_Atom:
                result[row] = sp.Symbol(f"_{name}_{row}", real=True)
                definitions.append((result[row], entry))
        return result

    tool_point = kin.transforms[-1][:3, 3]
    linear = kin.jacobian[:3, :]
    joints = kin.robot.moving_joints
    later = [sp.zeros(3, 1)] * (len(joints) + 1)  # later[i] = Σ_{k≥i} J_v,k q̇_k
    for i in reversed(range(len(joints))):
        later[i] = named(later[i + 1] + linear[:, i] * qd[i], f"later{i + 1}")
    columns = []
    turning = sp.zeros(3, 1)  # ω_<i, the angular velocity of the body carrying axis i
    for i, (joint, (axis, point)) in enumerate(zip(joints, kin.joint_axes, strict=True)):
        axis_rate = turning.cross(axis)
        if joint.type is JointType.REVOLUTE:
            arm = tool_point - point
            relative = turning.cross(arm) + later[i]
            columns.append(sp.Matrix.vstack(axis_rate.cross(arm) + axis.cross(relative), axis_rate))
            turning = named(turning + axis * qd[i], f"omega{i + 1}")
        else:
            columns.append(sp.Matrix.vstack(axis_rate, sp.zeros(3, 1)))
    return JacobianRate(columns=tuple(columns), qd=tuple(qd), definitions=tuple(definitions))
