"""Closed-form inverse kinematics: which arms have one, every solution as a straight-line program.

:func:`closed_form_ik` reads a derived chain's joint axes at q = 0 (any convention, URDF
included; :mod:`derive.symbolic.ik_geometry`) and recognises (:mod:`derive.symbolic.ik_families`)

- 6 joints whose last three axes meet (Pieper: Puma 560, the Stanford arm with its
  prismatic joint, IRB 140, KR 210), or whose first three do (the chain read backwards);
- 6 revolute joints with axes 2, 3, 4 parallel and axes 5, 6 meeting (the UR family), or the
  mirror image;
- SCARA and planar arms of up to 4 joints, all axes parallel (position and yaw);
- 7 joints where one joint, given (``free_joint``), leaves one of the 6-joint kinds: the joints
  are tried from the middle of the chain outwards, the earlier first (the S-R-S iiwa: q3).

Every other arm gets a :class:`NoClosedForm` with a one-line reason.

The solution (:class:`ClosedFormIk`) is a straight-line program in the entries of the target
pose — the 4×4 the generated ``forward`` returns, base and tool included, its top three rows
as the symbols ``pose`` (``_pose_00`` … ``_pose_23``, row-major) — and the free joint's value
``free``: ``definitions`` in evaluation order, then ``rows`` (IK_SOLUTIONS, DOF) of
expressions. Row r is a real solution where every ``conditions[r]`` is ≥ 0 and is NaN
otherwise (its square roots are taken of max(·, 0), so a printer must apply the conditions).

Angles: each revolute joint's value lies in its ``windows`` entry (lowest, lowest + 2π]:
(−π, π] unless the joint's limits span less than 2π and leave (−π, π], then the window
centred on the limits (the Puma's q2 in [−45°, 225°] gets (−90°, 270°]), so that a solution
within the limits is returned as that value. Solutions are not filtered by the limits.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike
from sympy.printing.numpy import NumPyPrinter

from derive.model.robot import JointType, Robot
from derive.symbolic.ik_families import (
    Family,
    Solver,
    parallel_axes,
    spherical_wrist,
    three_parallel,
)
from derive.symbolic.ik_geometry import (
    Chain,
    chain_of,
    numeric,
    reversed_chain,
    reversed_target,
    with_joint_fixed,
)
from derive.symbolic.ik_program import Program
from derive.symbolic.kinematics import Kinematics

SUGGESTION = "use derive.optimize.inverse_kinematics"
FREE_SAMPLES = (
    0.4,
    -1.3,
)  # rad: the fixed joint's values a 7-joint arm's reduced chain is tested at
POSE = tuple(
    sp.Symbol(f"_pose_{row}{column}", real=True) for row in range(3) for column in range(4)
)
FREE = sp.Symbol("_free", real=True)


@dataclass(frozen=True)
class ClosedFormIk:
    """The closed-form inverse kinematics of one robot (see the module docstring).

    Attributes:
        robot: the robot's name.
        family: the kind of arm; ``reversed`` when the chain is solved from its tip.
        joints: the moving joints' names, the columns of ``rows``.
        free_joint: the joint whose value the caller gives (7-joint arms), else None.
        controls: what of the pose the solution reaches: "position and orientation", or for
            a SCARA or planar arm "position and yaw" (3 revolute joints) or "position".
        pose: the 12 symbols of the target's top three rows, row-major: R (3×3) and p
            (length unit) of the last frame in the world frame, as ``forward`` returns it.
        free: the symbol of the free joint's value (rad or length unit), None without one.
        definitions: (symbol, expression) in evaluation order.
        rows: (IK_SOLUTIONS, DOF) expressions; rad for revolute joints, length unit for
            prismatic ones; a free joint's column is ``free`` in its window.
        conditions: per row, the expressions that are all ≥ 0 where that row is real.
        branches: per row, the signs (±1) of its choices, named by ``branch_names`` (for the
            chain as solved, from the tip when ``reversed``).
        windows: per joint, the lower end of its angle's window (lowest, lowest + 2π]; None
            for a prismatic joint.
        seconds: wall time of the derivation.
    """

    robot: str
    family: Family
    reversed: bool
    joints: tuple[str, ...]
    free_joint: str | None
    controls: str
    pose: tuple[sp.Symbol, ...]
    free: sp.Symbol | None
    definitions: tuple[tuple[sp.Symbol, sp.Expr], ...]
    rows: tuple[tuple[sp.Expr, ...], ...]
    conditions: tuple[tuple[sp.Expr, ...], ...]
    branches: tuple[tuple[int, ...], ...]
    branch_names: tuple[str, ...]
    windows: tuple[float | None, ...]
    seconds: float

    @property
    def solutions(self) -> int:
        """IK_SOLUTIONS: the number of rows (8 for a 6-joint arm, 2 for a SCARA)."""
        return len(self.rows)

    @property
    def summary(self) -> str:
        """One line for ``derive show``: family, solutions and free joint."""
        free = f", {self.free_joint} given" if self.free_joint else ""
        tip = ", solved from the tip" if self.reversed else ""
        return (
            f"closed form: {self.family.value}{tip}{free}; {self.solutions} solutions "
            f"({self.controls})"
        )


@dataclass(frozen=True)
class NoClosedForm:
    """An arm without a closed-form inverse kinematics; ``reason`` is one line."""

    robot: str
    reason: str


def closed_form_ik(kin: Kinematics) -> ClosedFormIk | NoClosedForm:
    """The closed-form inverse kinematics of ``kin``'s arm, or why it has none.

    Example:
        >>> from derive.model.robot import load_robot
        >>> from derive.symbolic.kinematics import derive_kinematics
        >>> closed_form_ik(derive_kinematics(load_robot("puma560"))).solutions
        8
    """
    start = time.perf_counter()
    robot = kin.robot
    chain = chain_of(kin)
    plan = solver_plan(chain)
    if isinstance(plan, str):
        return NoClosedForm(robot.name, plan)
    solver, solved, backwards, free_index = plan
    program = Program()
    target = sp.Matrix(3, 4, POSE).col_join(sp.Matrix([[0, 0, 0, 1]]))
    if backwards:
        target = program.vector(reversed_target(solved, target))
        solved = reversed_chain(solved)
    branches = solver.solve(program, solved, target)
    windows = _windows(robot)
    rows = []
    for branch in branches:
        values = list(reversed(branch.values) if backwards else branch.values)
        if free_index is not None:
            values.insert(free_index, FREE)
        rows.append(
            tuple(
                value if window is None else program.wrapped(value, window)
                for value, window in zip(values, windows, strict=True)
            )
        )
    names = tuple(joint.name for joint in robot.moving_joints)
    return ClosedFormIk(
        robot=robot.name,
        family=solver.family,
        reversed=backwards,
        joints=names,
        free_joint=None if free_index is None else names[free_index],
        controls=solver.controls,
        pose=POSE,
        free=None if free_index is None else FREE,
        definitions=tuple(program.definitions),
        rows=tuple(rows),
        conditions=tuple(branch.conditions for branch in branches),
        branches=tuple(branch.signs for branch in branches),
        branch_names=solver.branch_names,
        windows=windows,
        seconds=time.perf_counter() - start,
    )


def solver_plan(chain: Chain) -> tuple[Solver, Chain, bool, int | None] | str:
    """(solver, the chain it solves, whether read from the tip, the free joint's index) or the
    reason there is none."""
    dof = len(chain.lines)
    if dof <= 4:
        solver = parallel_axes(chain, [numeric(chain, {})])
        return (
            (solver, chain, False, None)
            if solver
            else (
                f"no closed form: a {dof}-joint arm is solved only when all its axes are parallel "
                f"(SCARA, planar: 2 or 3 revolute joints, at most one prismatic); {SUGGESTION}"
            )
        )
    if dof == 6:
        found = _six(chain, None)
        return (
            (*found, None)
            if found
            else (
                "no closed form: neither the first nor the last three axes meet and no three "
                f"consecutive axes are parallel (with the next two meeting); {SUGGESTION}"
            )
        )
    if dof == 7:
        for index in sorted(range(7), key=lambda k: (abs(k - 3), k)):
            found = _six(with_joint_fixed(chain, index, FREE), FREE)
            if found:
                return (*found, index)
        return (
            "no closed form: no joint, given, leaves a 6-joint arm whose first or last three "
            f"axes meet or with three consecutive parallel axes; {SUGGESTION}"
        )
    return (
        f"no closed form: {dof} joints (closed forms are derived for 6 and 7 joints and for "
        f"SCARA and planar arms of up to 4); {SUGGESTION}"
    )


def _six(chain: Chain, free: sp.Symbol | None) -> tuple[Solver, Chain, bool] | None:
    """The first family that solves the 6-joint ``chain`` as it is or read from its tip."""
    for backwards in (False, True):
        candidate = reversed_chain(chain) if backwards else chain
        samples = [
            numeric(candidate, {} if free is None else {free: value}) for value in FREE_SAMPLES
        ]
        for family in (spherical_wrist, three_parallel):
            solver = family(candidate, samples)
            if solver is not None:
                return solver, chain, backwards
    return None


def _windows(robot: Robot) -> tuple[float | None, ...]:
    """Per moving joint the lower end of its angle window (see the module docstring)."""
    windows: list[float | None] = []
    for joint in robot.moving_joints:
        if joint.type is JointType.PRISMATIC:
            windows.append(None)
            continue
        low, high = joint.limits if joint.limits is not None else (-math.pi, math.pi)
        inside = -math.pi < low and high <= math.pi
        windows.append(
            -math.pi if inside or high - low >= 2 * math.pi else (low + high) / 2 - math.pi
        )
    return tuple(windows)


class _Printer(NumPyPrinter):
    """NumPy printer with every number at full precision."""

    def _print_Float(self, expr: sp.Float) -> str:
        return repr(float(expr))


def numpy_inverse_kinematics(ik: ClosedFormIk) -> Callable[..., np.ndarray]:
    """A NumPy function ``inverse_kinematics(pose, free=None)`` evaluating ``ik``'s program.

    ``pose`` (4, 4) or (K, 4, 4), as ``forward`` returns it; ``free`` the free joint's value
    (a scalar or (K,)), required exactly when ``ik.free_joint`` is set. Returns
    (IK_SOLUTIONS, DOF) or (K, IK_SOLUTIONS, DOF), NaN rows where a branch is not real.
    """
    printer = _Printer({"fully_qualified_modules": True, "inline": True})
    lines = ["def program(pose, free):"]
    lines += [
        f"    {symbol} = pose[..., {index // 4}, {index % 4}]"
        for index, symbol in enumerate(ik.pose)
    ]
    if ik.free is not None:
        lines.append(f"    {ik.free} = free")
    lines += [
        f"    {symbol} = {printer.doprint(expression)}" for symbol, expression in ik.definitions
    ]
    rows = ", ".join(
        "[" + ", ".join(printer.doprint(entry) for entry in row) + "]" for row in ik.rows
    )
    conditions = ", ".join(
        "[" + ", ".join(printer.doprint(entry) for entry in row) + "]" for row in ik.conditions
    )
    lines.append(f"    return [{rows}], [{conditions}]")
    namespace: dict[str, object] = {"numpy": np, "functools": functools}
    source = "\n".join(lines)
    exec(compile(source, f"<inverse kinematics of {ik.robot}>", "exec"), namespace)  # noqa: S102 - printed here
    program = namespace["program"]

    def inverse_kinematics(pose: ArrayLike, free: ArrayLike | None = None) -> np.ndarray:
        pose = np.asarray(pose, dtype=float)
        if (free is None) != (ik.free is None):
            raise TypeError(
                f"{ik.robot}: inverse_kinematics takes the value of {ik.free_joint}"
                if ik.free is not None
                else f"{ik.robot}: no joint is given"
            )
        shape = pose.shape[:-2]
        with np.errstate(invalid="ignore"):
            values, conditions = program(
                pose, None if free is None else np.asarray(free, dtype=float)
            )
        solutions = np.stack(
            [
                np.stack(
                    [np.broadcast_to(np.asarray(entry, dtype=float), shape) for entry in row],
                    axis=-1,
                )
                for row in values
            ],
            axis=-2,
        )
        real = np.stack(
            [
                np.all(
                    [np.broadcast_to(np.asarray(entry, dtype=float), shape) >= 0 for entry in row],
                    axis=0,
                )
                for row in conditions
            ],
            axis=-1,
        )
        return np.where(real[..., None], solutions, np.nan)

    return inverse_kinematics
