"""The dynamics are linear in the inertial and drive parameters: τ = Y(q, q̇, q̈) π.

This module defines the parameter vector π of a robot with inertial data
(:func:`dynamic_parameters`) and derives its regressor Y in SymPy (:func:`derive_regressor`);
:mod:`derive.symbolic.base_parameters` reduces it to a full-rank base regressor.

π, SI units, P = 14·DOF entries, in this order:

- per moving joint k = 1 … DOF (table order), the 10 standard parameters of body k in
  Pinocchio's order ``[m, m·cx, m·cy, m·cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]``: mass (kg), first
  moment m·c (kg·m) and the inertia tensor's own entries (kg·m², products as URDF writes
  them: I_xy = −∫xy dm) about the origin of the frame joint k's row ends in (frame i, the
  frame :mod:`derive.symbolic.dynamics` gives the body), in frame i's axes. Body k is the
  body of joint k's row, plus the bodies of the fixed rows that follow it before the next
  moving row (rigidly attached: placed by their constant link transforms), plus the
  ``[tool]`` payload on the last moving body. Fixed rows before the first moving joint
  ride on the base and do not enter τ: they are not in π.
- then per moving joint k, its four drive parameters, joint side, as
  :mod:`derive.symbolic.dynamics` applies armature and friction: ``Ia`` =
  G²·Jm (kg·m², kg for a prismatic joint), ``fv`` = G²·B (N·m·s/rad or N·s/m), ``fcp`` =
  |G|·Tc⁺ and ``fcn`` = |G|·Tc⁻ (N·m or N; the Coulomb torque for q̇ > 0 and for q̇ < 0).

Names (identifiers, Khalil's naming with joint number k): ``m<k>, mx<k>, my<k>, mz<k>,
XX<k>, XY<k>, YY<k>, XZ<k>, YZ<k>, ZZ<k>``, then ``Ia<k>, fv<k>, fcp<k>, fcn<k>``. The
symbols carry these names without assumptions, so they are distinct from derive's joint and
``[parameters]`` symbols (all ``real=True``) even where a name is shared (``planar_2r`` has a
parameter ``m1``).

The regressor comes from its own Newton–Euler recursion over the chain's frames and joint
axes (the quantities :func:`derive.symbolic.dynamics.derive_dynamics` uses): a forward pass
gives each moving body's spatial velocity (ω, v) and acceleration (α, a) in frame i
(gravity as an upward base acceleration); a body's spatial force at frame i's origin is
linear in its 10 parameters,

    f = m ā + α × h + ω × (ω × h),   n = h × ā + I α + ω × (I ω),   ā = a + ω × v,

with h = m·c and I about the origin, which gives a 6×10 block per body; the backward pass
carries each block down the chain and projects it on every joint below it. The drive
columns are s·q̈_k, s·q̇_k and the Coulomb indicators (σ + σ²)/2 and (σ² − σ)/2 with
σ = sign(q̇_k), as derive's friction writes them (0 at rest). Every non-trivial component is
an intermediate symbol, so each definition is as large as one step of the recursion and the
definitions grow as DOF² (the regressor's entries themselves do); nothing is expanded.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

from derive.model.robot import Body, JointType, Robot
from derive.symbolic import budget
from derive.symbolic.dynamics import (
    DynamicsError,
    Quantity,
    metres_per_unit,
    rate_symbols,
)
from derive.symbolic.kinematics import Kinematics, joint_axes_in_child_frames, placement_matrix
from derive.symbolic.recorder import Recorder
from derive.symbolic.vectors import (
    Vector,
    add,
    cross,
    dot,
    matrix_times,
    scaled,
    unit,
    zero,
)


BODY_PARAMETERS = ("m", "mx", "my", "mz", "XX", "XY", "YY", "XZ", "YZ", "ZZ")
DRIVE_PARAMETERS = ("Ia", "fv", "fcp", "fcn")
# (row, column) of the tensor entry each of the six inertia parameters stands for
INERTIA_ENTRIES = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))


@dataclass(frozen=True)
class DynamicParameters:
    """The parameter vector π of a robot (order and units: see the module docstring).

    Attributes:
        names: P identifiers, ``m1 … ZZ1, m2 … ZZ<DOF>, Ia1, fv1, fcp1, fcn1, … fcn<DOF>``.
        symbols: P SymPy symbols of those names (no assumptions).
        values: P exact SI values from the robot file (0 where it gives none); they may
            contain ``[parameters]`` symbols.
        bodies: per moving body, the names of the rows whose bodies it lumps (its own
            row, following fixed rows, ``"[tool]"`` for the payload).
    """

    names: tuple[str, ...]
    symbols: tuple[sp.Symbol, ...]
    values: tuple[sp.Expr, ...]
    bodies: tuple[tuple[str, ...], ...]

    @property
    def vector(self) -> sp.Matrix:
        """π as a P×1 SymPy column of the symbols."""
        return sp.Matrix(self.symbols)

    @property
    def value_vector(self) -> sp.Matrix:
        """The file's π as a P×1 SymPy column of exact values."""
        return sp.Matrix(self.values)

    def numeric(self, parameter_values: dict[sp.Symbol, sp.Expr] | None = None) -> np.ndarray:
        """(P,) floats of the file's π, ``[parameters]`` at ``parameter_values``."""
        values = parameter_values or {}
        return np.array([float(sp.sympify(value).xreplace(values)) for value in self.values])


@dataclass(frozen=True)
class Regressor:
    """The regressor Y (DOF×P) with τ = Y π exactly (τ as derive's ``inverse_dynamics``).

    Attributes:
        kin: the kinematics the recursion ran on.
        parameters: π (names, symbols, values).
        q, qd, qdd: input symbols per moving joint, the file's units (rad or length unit,
            per s, per s²); ``qd``/``qdd`` are those of
            :func:`derive.symbolic.dynamics.derive_dynamics`.
        si_scale: per moving joint, file units → SI (1 for revolute joints).
        matrix: Y as a :class:`~derive.symbolic.dynamics.Quantity` of shape (DOF, P), entries
            row-major in the intermediate symbols of its ``definitions`` (``_Y_<k>``).
    """

    kin: Kinematics
    parameters: DynamicParameters
    q: tuple[sp.Symbol, ...]
    qd: tuple[sp.Symbol, ...]
    qdd: tuple[sp.Symbol, ...]
    si_scale: tuple[sp.Expr, ...]
    matrix: Quantity

    @property
    def entries(self) -> sp.Matrix:
        """Y as a DOF×P SymPy matrix in the intermediate symbols (see ``matrix.definitions``)."""
        rows, columns = self.matrix.shape
        return sp.Matrix(rows, columns, list(self.matrix.entries))


def dynamic_parameters(kin: Kinematics) -> DynamicParameters:
    """π of ``kin.robot`` in SI (see the module docstring for order, frames and units).

    Raises:
        DynamicsError: the robot has no inertial data or a length unit without SI scale.
    """
    robot = kin.robot
    _require_dynamics(robot)
    scale = metres_per_unit(robot)
    names: list[str] = []
    values: list[sp.Expr] = []
    bodies: list[tuple[str, ...]] = []
    for k, (rows, lumped) in enumerate(_moving_bodies(kin), start=1):
        mass, first_moment, inertia = _lumped_inertia(lumped, scale)
        body_values = [mass, *first_moment, *(inertia[r, c] for r, c in INERTIA_ENTRIES)]
        names.extend(f"{name}{k}" for name in BODY_PARAMETERS)
        values.extend(body_values)
        bodies.append(rows)
    for k, joint in enumerate(robot.moving_joints, start=1):
        drive = joint.drive
        gear = sp.Abs(drive.gear_ratio)
        positive, negative = drive.coulomb_friction
        names.extend(f"{name}{k}" for name in DRIVE_PARAMETERS)
        values.extend([drive.gear_ratio**2 * drive.motor_inertia,
                       drive.gear_ratio**2 * drive.viscous_friction,
                       gear * positive, gear * negative])
    return DynamicParameters(
        names=tuple(names),
        symbols=tuple(sp.Symbol(name) for name in names),
        values=tuple(sp.expand(value) for value in values),
        bodies=tuple(bodies),
    )


def derive_regressor(kin: Kinematics) -> Regressor:
    """Derive Y(q, q̇, q̈) of ``kin.robot`` (see the module docstring).

    Raises:
        DynamicsError: the robot has no inertial data or a length unit without SI scale.
        derive.symbolic.budget.BudgetError: the derivation exceeds the work budget.

    Example:
        >>> from derive.model.robot import load_robot
        >>> from derive.symbolic.kinematics import derive_kinematics
        >>> reg = derive_regressor(derive_kinematics(load_robot("planar_2r")))
        >>> reg.matrix.shape, reg.parameters.names[:3]
        ((2, 28), ('m1', 'mx1', 'my1'))
    """
    parameters = dynamic_parameters(kin)
    with budget.derivation(kin.robot):
        return _derived_regressor(kin, parameters)


def quantity_function(quantity: Quantity, inputs: Sequence[sp.Symbol],
                      values: dict[sp.Symbol, sp.Expr] | None = None) -> Callable[..., np.ndarray]:
    """A float function of ``inputs`` (each a float) returning the quantity's entries.

    ``values`` fixes the remaining symbols (``[parameters]`` at their defaults, e.g.
    ``kin.parameter_values``). The definitions are printed as Python statements in order
    and evaluated with :mod:`math`, so the cost is linear in their number. Returns an array
    of ``quantity.shape``. For tests and the base-parameter search; generated modules print
    the quantity themselves.
    """
    values = values or {}
    lines = [f"    {symbol.name} = {sp.sstr(sp.sympify(expression).xreplace(values))}"
             for symbol, expression in quantity.definitions]
    entries = ", ".join(sp.sstr(sp.sympify(entry).xreplace(values)) for entry in quantity.entries)
    source = "def quantity({}):\n{}\n    return [{}]\n".format(
        ", ".join(symbol.name for symbol in inputs), "\n".join(lines), entries)
    namespace: dict[str, object] = {"sin": math.sin, "cos": math.cos, "sqrt": math.sqrt,
                                    "pi": math.pi, "Abs": abs, "sign": _sign}
    exec(compile(source, "<quantity>", "exec"), namespace)  # noqa: S102 - our own printed code
    function = namespace["quantity"]
    shape = quantity.shape

    def evaluate(*arguments: float) -> np.ndarray:
        return np.array(function(*(float(x) for x in arguments)), dtype=float).reshape(shape)

    return evaluate


def _sign(value: float) -> int:
    return int(value > 0) - int(value < 0)


def regressor_function(reg: Regressor, quantity: Quantity | None = None) -> Callable[..., np.ndarray]:
    """``f(q, qd, qdd)`` → (DOF, P) floats of Y (or of ``quantity``, e.g. the base regressor),
    inputs (DOF,) in the file's units, ``[parameters]`` at their defaults."""
    function = quantity_function(quantity or reg.matrix, [*reg.q, *reg.qd, *reg.qdd],
                                 reg.kin.parameter_values)

    def evaluate(q: Sequence[float], qd: Sequence[float], qdd: Sequence[float]) -> np.ndarray:
        return function(*np.asarray(q, dtype=float), *np.asarray(qd, dtype=float),
                        *np.asarray(qdd, dtype=float))

    return evaluate


# -- the bodies ---------------------------------------------------------------------------


def _require_dynamics(robot: Robot) -> None:
    if not robot.has_dynamics:
        raise DynamicsError(
            f"{robot.source.path}: no inertial data (mass, com, inertia) in any row or in "
            "[tool]; the regressor needs them"
        )


def _moving_bodies(kin: Kinematics) -> list[tuple[tuple[str, ...], list[tuple[Body, sp.Matrix]]]]:
    """Per moving joint: the rows it lumps and their bodies with their 4×4 placements in its
    frame (file length unit). Rows before the first moving joint are left out."""
    robot = kin.robot
    result: list[tuple[tuple[str, ...], list[tuple[Body, sp.Matrix]]]] = []
    placement = sp.eye(4)
    for row, (joint, link) in enumerate(zip(robot.joints, kin.link_transforms, strict=True)):
        if joint.is_moving:
            placement = sp.eye(4)
            result.append(((joint.name,), []))
        elif not result:
            continue
        else:
            placement = (placement * link).applyfunc(sp.expand)
            result[-1] = ((*result[-1][0], joint.name), result[-1][1])
        if joint.body is not None:
            result[-1][1].append((joint.body, placement))
        if row == len(robot.joints) - 1 and robot.payload is not None:
            result[-1] = ((*result[-1][0], "[tool]"), result[-1][1])
            result[-1][1].append((robot.payload, placement * placement_matrix(robot.tool)))
    return result


def _lumped_inertia(bodies: Sequence[tuple[Body, sp.Matrix]], scale: sp.Expr) -> tuple[sp.Expr, Vector, sp.Matrix]:
    """(m, h, I_o) in SI of ``bodies`` placed in one frame: mass, first moment about its
    origin and inertia about its origin (parallel-axis theorem), its axes."""
    mass: sp.Expr = sp.Integer(0)
    first_moment = sp.zeros(3, 1)
    inertia = sp.zeros(3, 3)
    for body, placement in bodies:
        rotation = placement[:3, :3]
        com = (rotation * sp.Matrix(body.com) + placement[:3, 3]) * scale
        mass += body.mass
        first_moment += body.mass * com
        inertia += (rotation * body.inertia_matrix() * rotation.T * scale**2
                    + body.mass * ((com.T * com)[0, 0] * sp.eye(3) - com * com.T))
    h = first_moment.applyfunc(sp.expand)
    return sp.expand(mass), (h[0], h[1], h[2]), inertia.applyfunc(sp.expand)


# -- the recursion ------------------------------------------------------------------------


@dataclass(frozen=True)
class _Row:
    """One table row in SI: rotation (frame i−1 ← i), origin (m), and for a moving joint its
    position k among the moving joints, axis u and (revolute) a point r of it, frame i."""

    rotation: sp.Matrix
    origin: Vector
    index: int | None
    prismatic: bool
    axis: Vector
    point: Vector


def _rows(kin: Kinematics, scale: sp.Expr) -> list[_Row]:
    axes = iter(joint_axes_in_child_frames(kin))
    rows = []
    moving = 0
    for joint, link in zip(kin.robot.joints, kin.link_transforms, strict=True):
        origin = (link[0, 3] * scale, link[1, 3] * scale, link[2, 3] * scale)
        if joint.is_moving:
            u, r = next(axes)
            rows.append(_Row(link[:3, :3], origin, moving, joint.type is JointType.PRISMATIC,
                             (u[0], u[1], u[2]), (r[0] * scale, r[1] * scale, r[2] * scale)))
            moving += 1
        else:
            rows.append(_Row(link[:3, :3], origin, None, False, zero(), zero()))
    return rows


def _derived_regressor(kin: Kinematics, parameters: DynamicParameters) -> Regressor:
    robot = kin.robot
    scale = metres_per_unit(robot)
    rows = _rows(kin, scale)
    dof = robot.dof
    qd, qdd = rate_symbols(kin, "qd"), rate_symbols(kin, "qdd")
    si_scale = [scale if joint.type is JointType.PRISMATIC else sp.Integer(1)
                for joint in robot.moving_joints]
    rates = [s * rate for s, rate in zip(si_scale, qd, strict=True)]
    accelerations = [s * rate for s, rate in zip(si_scale, qdd, strict=True)]
    recorder = Recorder("Y")

    base = placement_matrix(robot.base)
    gravity = base[:3, :3].T * sp.Matrix(robot.gravity)
    omega, velocity, alpha = zero(), zero(), zero()
    acceleration: Vector = (-gravity[0], -gravity[1], -gravity[2])
    blocks: dict[int, list[tuple[Vector, Vector]]] = {}  # row → 10 columns of (n, f)
    for position, row in enumerate(rows):
        budget.check(f"the regressor's forward pass at row {position + 1}")
        omega, velocity = _transform_motion(recorder, row, omega, velocity)
        alpha, acceleration = _transform_motion(recorder, row, alpha, acceleration)
        if row.index is None:
            continue
        joint_omega, joint_velocity = _joint_motion(row, rates[row.index])
        joint_alpha, joint_acceleration = _joint_motion(row, accelerations[row.index])
        omega = recorder.vector(add(omega, joint_omega))
        velocity = recorder.vector(add(velocity, joint_velocity))
        alpha = recorder.vector(add(alpha, joint_alpha, cross(omega, joint_omega)))
        acceleration = recorder.vector(add(acceleration, joint_acceleration,
                                            cross(omega, joint_velocity),
                                            cross(velocity, joint_omega)))
        blocks[position] = _body_block(recorder, omega, velocity, alpha, acceleration)

    body_columns = 10 * dof
    matrix: list[list[sp.Expr]] = [[sp.Integer(0)] * (14 * dof) for _ in range(dof)]
    for position, block in blocks.items():
        budget.check(f"the regressor's backward pass from row {position + 1}")
        first = 10 * rows[position].index
        carried = list(block)
        for below in range(position, -1, -1):
            row = rows[below]
            if row.index is not None:
                for column, (moment, force) in enumerate(carried):
                    matrix[row.index][first + column] = recorder.record(
                        _joint_force(row, moment, force))
            if below > 0:
                carried = [_transform_force(recorder, row, moment, force) for moment, force in carried]
    for k in range(dof):
        sign = sp.sign(rates[k])
        drive = body_columns + 4 * k
        matrix[k][drive] = accelerations[k]
        matrix[k][drive + 1] = rates[k]
        matrix[k][drive + 2] = recorder.record((sign + sign**2) / 2)
        matrix[k][drive + 3] = recorder.record((sign**2 - sign) / 2)
    return Regressor(
        kin=kin, parameters=parameters, q=kin.q, qd=qd, qdd=qdd, si_scale=tuple(si_scale),
        matrix=Quantity(shape=(dof, 14 * dof), entries=tuple(e for line in matrix for e in line),
                        definitions=tuple(recorder.definitions)),
    )


def _body_block(recorder: Recorder, omega: Vector, velocity: Vector, alpha: Vector,
                acceleration: Vector) -> list[tuple[Vector, Vector]]:
    """The spatial force (n, f) at frame i's origin per unit of each of the 10 parameters."""
    classical = recorder.vector(add(acceleration, cross(omega, velocity)))  # ā
    columns: list[tuple[Vector, Vector]] = [(zero(), classical)]  # m
    for axis in range(3):  # h = m c
        h = unit(axis)
        force = add(cross(alpha, h), cross(omega, cross(omega, h)))
        columns.append((recorder.vector(cross(h, classical)), recorder.vector(force)))
    for row, column in INERTIA_ENTRIES:
        inertia = sp.zeros(3, 3)
        inertia[row, column] = inertia[column, row] = 1
        moment = add(matrix_times(inertia, alpha), cross(omega, matrix_times(inertia, omega)))
        columns.append((recorder.vector(moment), zero()))
    return columns


def _joint_motion(row: _Row, rate: sp.Expr) -> tuple[Vector, Vector]:
    """(ω, v) of the joint's own motion at ``rate`` (SI), frame i at its origin."""
    if row.prismatic:
        return zero(), scaled(row.axis, rate)
    return scaled(row.axis, rate), scaled(cross(row.point, row.axis), rate)


def _joint_force(row: _Row, moment: Vector, force: Vector) -> sp.Expr:
    """Sᵀ·(n, f): the generalised force of a spatial force at frame i's origin."""
    if row.prismatic:
        return dot(row.axis, force)
    return dot(row.axis, moment) + dot(cross(row.point, row.axis), force)


def _transform_motion(recorder: Recorder, row: _Row, omega: Vector, velocity: Vector) -> tuple[Vector, Vector]:
    """A motion (ω, v) of frame i−1 in frame i: (Rᵀω, Rᵀ(v + ω × p))."""
    rotation = row.rotation.T
    return (recorder.vector(matrix_times(rotation, omega)),
            recorder.vector(matrix_times(rotation, add(velocity, cross(omega, row.origin)))))


def _transform_force(recorder: Recorder, row: _Row, moment: Vector, force: Vector) -> tuple[Vector, Vector]:
    """A force (n, f) at frame i's origin in frame i−1: (R n + p × R f, R f)."""
    rotated = recorder.vector(matrix_times(row.rotation, force))
    return recorder.vector(add(matrix_times(row.rotation, moment), cross(row.origin, rotated))), rotated






