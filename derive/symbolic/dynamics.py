"""SymPy rigid-body dynamics over the chain's frames and joint axes: τ, M, C, g, q̈, energies.

The recursions work on what :mod:`derive.symbolic.kinematics` gives of every row — its link transform
A_i (frame i−1 ← frame i) and, for a moving joint, its axis in frame i
(:func:`~derive.symbolic.kinematics.joint_axes_in_child_frames`) — never on DH parameters, so any
way of writing a serial chain feeds them. Each body's quantities live in its own frame i
(Featherstone's spatial algebra, written with 3-vectors):

- motion ``(ω, v)``: angular velocity and the velocity of frame i's origin, frame i axes;
- force ``(n, f)``: moment about frame i's origin and force;
- inertia ``(m, h, I_o)``: mass, first moment h = m·c and the rotational inertia about the
  origin, I_o = I_c + m(|c|²·1 − c cᵀ).

Everything is SI inside (metres, kg·m², m/s²): lengths of the file are scaled by
``metres_per_unit``. Inputs keep the file's units — q, q̇, q̈ in rad or length unit (per s,
per s²) — and each joint's rate is converted with ``SI_SCALE`` (1 for revolute joints, the
length unit in metres for prismatic ones), so τ = M (s∘q̈) + C (s∘q̇) + g + friction(q̇) with
M, C, g those of the SI coordinates. Gravity is the file's ``[dynamics] gravity`` (world
frame), rotated into frame 0 by ``[base]``; it enters the recursion as an upward base
acceleration.

Every non-trivial vector component is recorded as an intermediate symbol (as SymPyBotics
does), so the expressions stay as large as one step of the recursion and the code grows
linearly with the chain; nothing is simplified as a whole matrix. The algorithms are
recursive Newton–Euler for τ and g, the composite-rigid-body algorithm for M, forward-mode
differentiation of M's intermediates for the Christoffel symbols of C (from
``CORIOLIS_RECURSION_MIN_DOF`` joints on, the same C column by column from the recursion,
:mod:`derive.symbolic.coriolis`, quadratic instead of cubic in N), and an LDLᵀ solve of
M q̈ = τ − C q̇ − g − friction for the forward dynamics — left out (None, with the reason
in ``no_forward_dynamics``) when a joint moves no inertia and M is singular.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import sympy as sp

from derive.model.robot import Body, Joint, JointType, Robot, RobotFileError
from derive.symbolic import budget
from derive.symbolic.coriolis import recursive_coriolis
from derive.symbolic.inertia_check import singular_mass_message
from derive.symbolic.kinematics import Kinematics, joint_axes_in_child_frames, placement_matrix
from derive.symbolic.newton_euler import body_forces
from derive.symbolic.recorder import Definition, Recorder
from derive.symbolic.spatial import inertia_times, transform_force, transform_motion
from derive.symbolic.vectors import (
    Vector,
    add,
    cross,
    dot,
    matrix_times,
    matrix_transpose_times,
    scaled,
    zero,
)


# From this many joints on, C comes from the recursion (:mod:`derive.symbolic.coriolis`, O(N²)
# terms) instead of the Christoffel symbols of M's intermediates (O(N³)): the same matrix.
CORIOLIS_RECURSION_MIN_DOF = 8

METRES_PER_UNIT = {"m": sp.Integer(1), "cm": sp.Rational(1, 100), "mm": sp.Rational(1, 1000)}


class DynamicsError(RobotFileError):
    """The robot file's data give no dynamics (no inertial data, a length unit with no SI
    scale); the message says where and why."""


@dataclass(frozen=True)
class Quantity:
    """One derived quantity: entries (row-major) written in its ``definitions``, in order.

    ``definitions`` are (symbol, expression) pairs, each in the inputs and earlier symbols;
    substituting them in turn into ``entries`` gives the closed form.
    """

    shape: tuple[int, ...]
    entries: tuple[sp.Expr, ...]
    definitions: tuple[Definition, ...]

    def closed_form(self) -> tuple[sp.Expr, ...]:
        """The entries with every intermediate substituted (exponential for long chains)."""
        values: dict[sp.Symbol, sp.Expr] = {}
        for symbol, expression in self.definitions:
            values[symbol] = expression.xreplace(values)
        return tuple(entry.xreplace(values) for entry in self.entries)


@dataclass(frozen=True)
class Dynamics:
    """Closed-form dynamics of a robot, SI outputs; inputs in the file's units.

    Attributes:
        kin: the kinematics the recursions ran on.
        q, qd, qdd, tau: input symbols, one per moving joint (rad or length unit, per s,
            per s²; N·m or N).
        si_scale: per moving joint, the factor from file units to SI (1 for revolute).
        inverse_dynamics: τ(q, q̇, q̈), DOF, N·m / N (rigid body, armature and friction).
        mass_matrix: M(q), DOF×DOF, armature included, SI coordinates.
        coriolis: C(q, q̇), DOF×DOF, of the Christoffel symbols (Ṁ − 2C skew-symmetric).
        gravity: g(q), DOF, N·m / N.
        friction: the torque friction takes, DOF, N·m / N (toolbox Link.friction negated).
        forward_dynamics: q̈(q, q̇, τ), DOF, file units per s²; None when M is singular.
        no_forward_dynamics: why there is no forward dynamics (a joint that moves no
            inertia, :func:`~derive.symbolic.inertia_check.singular_mass_message`), or None.
        kinetic_energy: ½ (s∘q̇)ᵀ M (s∘q̇), J (shape ()).
        potential_energy: −Σ m gᵀ c over the bodies (world frame), J (shape ()).
    """

    kin: Kinematics
    q: tuple[sp.Symbol, ...]
    qd: tuple[sp.Symbol, ...]
    qdd: tuple[sp.Symbol, ...]
    tau: tuple[sp.Symbol, ...]
    si_scale: tuple[sp.Expr, ...]
    inverse_dynamics: Quantity
    mass_matrix: Quantity
    coriolis: Quantity
    gravity: Quantity
    friction: Quantity
    forward_dynamics: Quantity | None
    kinetic_energy: Quantity
    potential_energy: Quantity
    no_forward_dynamics: str | None = None


def metres_per_unit(robot: Robot) -> sp.Rational:
    """Metres in one length unit of ``robot``'s file (m, cm, mm), or :class:`DynamicsError`."""
    try:
        return METRES_PER_UNIT[robot.length_unit]
    except KeyError:
        raise DynamicsError(
            f"{robot.source.path}: field 'length_unit': dynamics needs a length in m, cm or mm "
            f"(to express forces in SI), got {robot.length_unit!r}"
        ) from None


def rate_symbols(kin: Kinematics, prefix: str) -> tuple[sp.Symbol, ...]:
    """One symbol per moving joint, named ``_<prefix>_<joint>`` (no joint name can take it)."""
    return tuple(sp.Symbol(f"_{prefix}_{symbol.name}", real=True) for symbol in kin.q)


def derive_dynamics(kin: Kinematics) -> Dynamics:
    """Derive τ, M, C, g, friction, q̈ and the energies of ``kin.robot`` (see module docstring).

    A joint that moves no inertia (a singular mass matrix, checked before anything is
    derived) leaves q̈ out: ``forward_dynamics`` is None and ``no_forward_dynamics`` says why.

    Raises:
        DynamicsError: no inertial data, or a length unit with no SI scale.

    Example:
        >>> from derive.symbolic.kinematics import derive_kinematics
        >>> from derive.model.robot import load_robot
        >>> dyn = derive_dynamics(derive_kinematics(load_robot("planar_2r")))  # doctest: +SKIP
        >>> dyn.mass_matrix.shape  # doctest: +SKIP
        (2, 2)
    """
    robot = kin.robot
    if not robot.has_dynamics:
        raise DynamicsError(f"{robot.source.path}: no inertial data (mass, com, inertia) in any "
                            "row or in [tool]; dynamics needs them")
    singular = singular_mass_message(kin)
    chain = _Chain(kin)
    q, qd, qdd, tau = kin.q, rate_symbols(kin, "qd"), rate_symbols(kin, "qdd"), rate_symbols(kin, "tau")
    si_rates = [scale * rate for scale, rate in zip(chain.si_scale, qd, strict=True)]
    si_accelerations = [scale * rate for scale, rate in zip(chain.si_scale, qdd, strict=True)]
    zeros = [sp.Integer(0)] * robot.dof

    recorder = Recorder("tau")
    torques = chain.newton_euler(recorder, si_rates, si_accelerations, with_gravity=True)
    friction_torques = chain.friction(si_rates)
    inverse = [recorder.record(t + chain.armature[k] * si_accelerations[k] + friction_torques[k])
               for k, t in enumerate(torques)]

    gravity_recorder = Recorder("g")
    gravity = chain.newton_euler(gravity_recorder, zeros, zeros, with_gravity=True)

    mass_recorder = Recorder("M")
    mass = chain.mass_matrix(mass_recorder)

    coriolis_recorder = Recorder("C")
    if robot.dof >= CORIOLIS_RECURSION_MIN_DOF:
        coriolis = recursive_coriolis(coriolis_recorder, chain.links, si_rates, chain._motion,
                                      chain._joint_force)
    else:
        coriolis = chain.coriolis(coriolis_recorder, mass_recorder.definitions, mass, q, si_rates)

    forward_recorder = Recorder("qdd")
    if singular is None:
        forward_mass = chain.mass_matrix(forward_recorder)
        bias = chain.newton_euler(forward_recorder, si_rates, zeros, with_gravity=True)
        right_side = [forward_recorder.record(tau[k] - bias[k] - friction_torques[k])
                      for k in range(robot.dof)]
        si_solution = _ldl_solve(forward_recorder, forward_mass, right_side)
        forward = [forward_recorder.record(value / scale)
                   for value, scale in zip(si_solution, chain.si_scale, strict=True)]

    kinetic_recorder = Recorder("T")
    kinetic = chain.kinetic_energy(kinetic_recorder, si_rates)
    potential_recorder = Recorder("V")
    potential = chain.potential_energy(potential_recorder)

    def quantity(recorder: Recorder, shape: tuple[int, ...], entries: Sequence[sp.Expr]) -> Quantity:
        return Quantity(shape=shape, entries=tuple(entries), definitions=tuple(recorder.definitions))

    dof = robot.dof
    return Dynamics(
        kin=kin,
        q=q,
        qd=qd,
        qdd=qdd,
        tau=tau,
        si_scale=tuple(chain.si_scale),
        inverse_dynamics=quantity(recorder, (dof,), inverse),
        mass_matrix=quantity(mass_recorder, (dof, dof), [entry for row in mass for entry in row]),
        coriolis=quantity(coriolis_recorder, (dof, dof), [entry for row in coriolis for entry in row]),
        gravity=quantity(gravity_recorder, (dof,), gravity),
        friction=Quantity(shape=(dof,), entries=tuple(friction_torques), definitions=()),
        forward_dynamics=None if singular else quantity(forward_recorder, (dof,), forward),
        kinetic_energy=quantity(kinetic_recorder, (), [kinetic]),
        potential_energy=quantity(potential_recorder, (), [potential]),
        no_forward_dynamics=singular,
    )


@dataclass(frozen=True)
class _Link:
    """One row of the chain in SI: rotation R (frame i−1 ← i), origin p (m), joint, inertia."""

    rotation: sp.Matrix
    origin: Vector
    joint: Joint
    axis: Vector | None  # u, frame i (moving joints)
    point: Vector | None  # r, frame i, m (revolute joints)
    mass: sp.Expr
    first_moment: Vector  # h = m c, kg·m, frame i
    inertia: sp.Matrix  # I_o about frame i's origin, kg·m², frame i axes
    index: int | None  # position among the moving joints
    # frame i−1 coordinates of a point fixed in frames i−1 and i: on a revolute joint's axis
    # (constant), else frame i's origin (the classical Newton–Euler pivots about it)
    pivot: Vector = (sp.Integer(0), sp.Integer(0), sp.Integer(0))


class _Chain:
    """The robot's links in SI units with their bodies, and the recursions over them."""

    def __init__(self, kin: Kinematics) -> None:
        robot = kin.robot
        scale = metres_per_unit(robot)
        axes = iter(joint_axes_in_child_frames(kin))
        self.links: list[_Link] = []
        moving = 0
        for row, (joint, link) in enumerate(zip(robot.joints, kin.link_transforms, strict=True)):
            bodies = [(joint.body, sp.eye(4))] if joint.body is not None else []
            if row == len(robot.joints) - 1 and robot.payload is not None:
                bodies.append((robot.payload, placement_matrix(robot.tool)))
            mass, first_moment, inertia = _combined_inertia(bodies, scale)
            axis = point = index = None
            origin = (link[0, 3] * scale, link[1, 3] * scale, link[2, 3] * scale)
            pivot = origin
            if joint.is_moving:
                u, r = next(axes)
                axis = (u[0], u[1], u[2])
                point = (r[0] * scale, r[1] * scale, r[2] * scale)
                if joint.type is JointType.REVOLUTE:  # R r + p, the same at every q_i
                    on_axis = link[:3, :3] * sp.Matrix(point) + sp.Matrix(origin)
                    x, y, z = (sp.expand(entry.xreplace({kin.q[moving]: 0})) for entry in on_axis)
                    pivot = (x, y, z)
                index = moving
                moving += 1
            self.links.append(_Link(
                rotation=link[:3, :3], origin=origin,
                joint=joint, axis=axis, point=point, mass=mass, first_moment=first_moment,
                inertia=inertia, index=index, pivot=pivot,
            ))
        self.si_scale = [scale if joint.type is JointType.PRISMATIC else sp.Integer(1)
                         for joint in robot.moving_joints]
        self.armature = [joint.drive.gear_ratio**2 * joint.drive.motor_inertia
                         for joint in robot.moving_joints]
        self.drives = [joint.drive for joint in robot.moving_joints]
        base = placement_matrix(robot.base)
        self.base_rotation = base[:3, :3]
        self.base_origin = tuple(entry * scale for entry in base[:3, 3])
        self.world_gravity = robot.gravity
        gravity = self.base_rotation.T * sp.Matrix(robot.gravity)
        self.gravity_in_base: Vector = (gravity[0], gravity[1], gravity[2])

    # -- joint motion ------------------------------------------------------------------

    def _motion(self, link: _Link, rate: sp.Expr) -> tuple[Vector, Vector]:
        """(ω, v) of the joint's own motion at ``rate`` (SI), in frame i at its origin."""
        assert link.axis is not None
        u = link.axis
        if link.joint.type is JointType.PRISMATIC:
            return (zero(), scaled(u, rate))
        assert link.point is not None
        return (scaled(u, rate), scaled(cross(link.point, u), rate))

    def _joint_force(self, link: _Link, moment: Vector, force: Vector) -> sp.Expr:
        """Sᵀ·(n, f): the generalised force of a spatial force on the joint (N·m or N)."""
        assert link.axis is not None
        if link.joint.type is JointType.PRISMATIC:
            return dot(link.axis, force)
        assert link.point is not None
        return dot(link.axis, moment) + dot(cross(link.point, link.axis), force)

    # -- algorithms --------------------------------------------------------------------

    def newton_euler(self, recorder: Recorder, rates: Sequence[sp.Expr],
                     accelerations: Sequence[sp.Expr], *, with_gravity: bool) -> list[sp.Expr]:
        """Recursive Newton–Euler: rigid-body τ for SI rates and accelerations (no drives).

        The outward pass is the classical one of :func:`~derive.symbolic.newton_euler.body_forces`
        (no linear velocities); the inward pass sums the forces about each frame's origin.
        """
        gravity = scaled(self.gravity_in_base, -1) if with_gravity else zero()
        forces = body_forces(recorder, self.links, rates, accelerations, gravity)
        torques: list[sp.Expr] = [sp.Integer(0)] * len(rates)
        carried = (zero(), zero())
        for position in range(len(self.links) - 1, -1, -1):
            link = self.links[position]
            moment, force = forces[position]
            moment = recorder.vector(add(moment, carried[0]))
            force = recorder.vector(add(force, carried[1]))
            if link.index is not None:
                torques[link.index] = recorder.record(self._joint_force(link, moment, force))
            carried = transform_force(recorder, link, moment, force)
        return torques

    def mass_matrix(self, recorder: Recorder) -> list[list[sp.Expr]]:
        """Composite-rigid-body algorithm: M (DOF×DOF, SI coordinates), armature on the diagonal."""
        count = len(self.links)
        composite = [(link.mass, link.first_moment, link.inertia) for link in self.links]
        for position in range(count - 1, 0, -1):
            moved = _transform_inertia(recorder, self.links[position], *composite[position])
            composite[position - 1] = _record_inertia(
                recorder, _sum_inertia(composite[position - 1], moved))
        dof = len(self.armature)
        matrix: list[list[sp.Expr]] = [[sp.Integer(0)] * dof for _ in range(dof)]
        for position, link in enumerate(self.links):
            if link.index is None:
                continue
            budget.check(f"the mass matrix at {link.joint.name}")
            omega, velocity = self._motion(link, sp.Integer(1))
            moment, force = inertia_times(composite[position], omega, velocity)
            moment, force = recorder.vector(moment), recorder.vector(force)
            matrix[link.index][link.index] = recorder.record(
                self._joint_force(link, moment, force) + self.armature[link.index])
            for parent in range(position - 1, -1, -1):
                moment, force = transform_force(recorder, self.links[parent + 1], moment, force)
                if self.links[parent].index is not None:
                    entry = recorder.record(self._joint_force(self.links[parent], moment, force))
                    matrix[link.index][self.links[parent].index] = entry
                    matrix[self.links[parent].index][link.index] = entry
        return matrix

    def coriolis(self, recorder: Recorder, mass_definitions: Sequence[Definition],
                 mass: list[list[sp.Expr]], q: Sequence[sp.Symbol],
                 rates: Sequence[sp.Expr]) -> list[list[sp.Expr]]:
        """C(q, q̇) from the Christoffel symbols of M: C_kj = Σ_i Γ_ijk q̇_i (SI coordinates).

        Γ_ijk = ½ (∂M_kj/∂q_i + ∂M_ki/∂q_j − ∂M_ij/∂q_k), derivatives with respect to the
        SI coordinates (file derivatives divided by ``si_scale``), each ∂M/∂q_i obtained by
        forward-mode differentiation through M's intermediate symbols.
        """
        dof = len(q)
        recorder.definitions.extend(mass_definitions)
        derivatives = []
        for i, variable in enumerate(q):
            budget.check(f"the Christoffel symbols of {variable}")
            partial = _differentiate(recorder, mass_definitions, mass, variable)
            derivatives.append([[recorder.record(entry / self.si_scale[i]) for entry in row]
                                for row in partial])
        matrix = []
        for k in range(dof):
            row = []
            for j in range(dof):
                terms = [(derivatives[i][k][j] + derivatives[j][k][i] - derivatives[k][i][j])
                         * rates[i] for i in range(dof)]
                row.append(recorder.record(sp.Add(*terms) / 2))
            matrix.append(row)
        return matrix

    def friction(self, rates: Sequence[sp.Expr]) -> list[sp.Expr]:
        """|G| (B |G| q̇ + Tc(q̇)) per joint: the torque friction takes (toolbox Link.friction negated).

        Coulomb friction is Tc⁺ for q̇ > 0, Tc⁻ for q̇ < 0 and 0 at rest, written with
        σ = sign(q̇) as σ (Tc⁺ − Tc⁻)/2 + σ² (Tc⁺ + Tc⁻)/2.
        """
        torques = []
        for drive, rate in zip(self.drives, rates, strict=True):
            gear = sp.Abs(drive.gear_ratio)
            positive, negative = drive.coulomb_friction
            sign = sp.sign(rate)
            coulomb = sign * (positive - negative) / 2 + sign**2 * (positive + negative) / 2
            torques.append(sp.expand(gear * (drive.viscous_friction * gear * rate + coulomb)))
        return torques

    def kinetic_energy(self, recorder: Recorder, rates: Sequence[sp.Expr]) -> sp.Expr:
        """Σ ½ (ω·L + v·p) over the bodies plus ½ G² Jm q̇² per drive, J."""
        omega, velocity = zero(), zero()
        terms = []
        for link in self.links:
            omega, velocity = transform_motion(recorder, link, omega, velocity)
            if link.index is not None:
                joint_omega, joint_velocity = self._motion(link, rates[link.index])
                omega = recorder.vector(add(omega, joint_omega))
                velocity = recorder.vector(add(velocity, joint_velocity))
            angular, linear = _inertia_times(link, omega, velocity)
            terms.append(recorder.record((dot(omega, angular) + dot(velocity, linear)) / 2))
        terms.extend(armature * rate**2 / 2 for armature, rate in zip(self.armature, rates, strict=True))
        return recorder.record(sp.Add(*terms))

    def potential_energy(self, recorder: Recorder) -> sp.Expr:
        """−Σ m gᵀ c over the bodies, c the centre of mass in the world frame, J.

        Gravity is carried down the chain (g_i = R_iᵀ g_{i−1}) together with the height of
        each frame's origin along it (e_i = e_{i−1} + g_{i−1}·p_i), so gᵀc = e_i + g_i·c_i.
        """
        gravity = self.gravity_in_base
        height = dot(self.world_gravity, self.base_origin)
        terms = []
        for link in self.links:
            height = recorder.record(height + dot(gravity, link.origin))
            gravity = recorder.vector(matrix_transpose_times(link.rotation, gravity))
            terms.append(-(link.mass * height + dot(gravity, link.first_moment)))
        return recorder.record(sp.Add(*terms))


def _ldl_solve(recorder: Recorder, matrix: list[list[sp.Expr]], right_side: list[sp.Expr]) -> list[sp.Expr]:
    """Solve M x = b for a symmetric positive definite M by M = L D Lᵀ (no pivoting)."""
    size = len(right_side)
    lower: list[list[sp.Expr]] = [[sp.Integer(0)] * size for _ in range(size)]
    diagonal: list[sp.Expr] = []
    inverses: list[sp.Expr] = []
    for j in range(size):
        diagonal.append(recorder.record(
            matrix[j][j] - sp.Add(*(lower[j][k] ** 2 * diagonal[k] for k in range(j)))))
        inverses.append(recorder.record(1 / diagonal[j]))
        for i in range(j + 1, size):
            lower[i][j] = recorder.record(
                (matrix[i][j] - sp.Add(*(lower[i][k] * lower[j][k] * diagonal[k] for k in range(j))))
                * inverses[j])
    forward: list[sp.Expr] = []
    for i in range(size):
        forward.append(recorder.record(right_side[i] - sp.Add(*(lower[i][k] * forward[k] for k in range(i)))))
    scaled = [recorder.record(forward[i] * inverses[i]) for i in range(size)]
    solution: list[sp.Expr] = [sp.Integer(0)] * size
    for i in range(size - 1, -1, -1):
        solution[i] = recorder.record(
            scaled[i] - sp.Add(*(lower[k][i] * solution[k] for k in range(i + 1, size))))
    return solution


def _differentiate(recorder: Recorder, definitions: Sequence[Definition],
                   entries: list[list[sp.Expr]], variable: sp.Symbol) -> list[list[sp.Expr]]:
    """∂entries/∂variable through ``definitions`` (forward mode), new terms recorded."""
    derivatives: dict[sp.Symbol, sp.Expr] = {variable: sp.Integer(1)}

    def derivative(expression: sp.Expr) -> sp.Expr:
        terms = [sp.diff(expression, symbol) * derivatives[symbol]
                 for symbol in sorted(expression.free_symbols, key=sp.default_sort_key)
                 if symbol in derivatives]
        return sp.Add(*terms)

    for symbol, expression in definitions:
        value = derivative(expression)
        if value != 0:
            derivatives[symbol] = recorder.record(value)
    return [[recorder.record(derivative(entry)) for entry in row] for row in entries]


def _inertia_times(link: _Link, omega: Vector, velocity: Vector) -> tuple[Vector, Vector]:
    return inertia_times((link.mass, link.first_moment, link.inertia), omega, velocity)


def _transform_inertia(recorder: Recorder, link: _Link, mass: sp.Expr, first_moment: Vector,
                       rotational: sp.Matrix) -> tuple[sp.Expr, Vector, sp.Matrix]:
    """An inertia of frame i expressed in frame i−1 (about frame i−1's origin).

    h' = R h + m p and I' = R I Rᵀ − [p][Rh] − [Rh][p] − m [p]², with [x] the cross-product
    matrix of x.
    """
    rotated_moment = recorder.vector(matrix_times(link.rotation, first_moment))
    rotated = link.rotation * rotational * link.rotation.T
    origin = sp.Matrix(link.origin)
    p, rh = _skew(origin), _skew(sp.Matrix(rotated_moment))
    inertia = rotated - p * rh - rh * p - mass * p * p
    moved_moment = add(rotated_moment, scaled(link.origin, mass))
    return mass, moved_moment, inertia


def _sum_inertia(first: tuple[sp.Expr, Vector, sp.Matrix],
                 second: tuple[sp.Expr, Vector, sp.Matrix]) -> tuple[sp.Expr, Vector, sp.Matrix]:
    return (first[0] + second[0], add(first[1], second[1]), first[2] + second[2])


def _record_inertia(recorder: Recorder, inertia: tuple[sp.Expr, Vector, sp.Matrix]) -> tuple[sp.Expr, Vector, sp.Matrix]:
    """The inertia with its entries recorded (the tensor's six distinct entries once each)."""
    mass, first_moment, rotational = inertia
    entries = {}
    for row in range(3):
        for column in range(row, 3):
            entries[(row, column)] = recorder.record(sp.expand(rotational[row, column]))
    tensor = sp.Matrix(3, 3, lambda row, column: entries[(min(row, column), max(row, column))])
    return recorder.record(mass), recorder.vector(first_moment), tensor


def _skew(vector: sp.Matrix) -> sp.Matrix:
    x, y, z = vector
    return sp.Matrix([[0, -z, y], [z, 0, -x], [-y, x, 0]])


def _combined_inertia(bodies: Sequence[tuple[Body, sp.Matrix]], scale: sp.Expr) -> tuple[sp.Expr, Vector, sp.Matrix]:
    """(m, h, I_o) in SI of bodies given in frames placed by 4×4 transforms in frame i."""
    mass: sp.Expr = sp.Integer(0)
    first_moment: Vector = zero()
    inertia = sp.zeros(3, 3)
    for body, placement in bodies:
        rotation = placement[:3, :3]
        com = rotation * sp.Matrix(body.com) + placement[:3, 3]
        com = com * scale
        about_com = rotation * body.inertia_matrix() * rotation.T * scale**2
        mass += body.mass
        first_moment = add(first_moment, scaled(com, body.mass))
        inertia += about_com + body.mass * ((com.T * com)[0, 0] * sp.eye(3) - com * com.T)
    return mass, first_moment, inertia.applyfunc(sp.expand)
