"""Independent oracles: roboticstoolbox-python DH models and Pinocchio models of the URDF.

Only the numbers of the robot file are shared with derive; the kinematics and dynamics are
the tools' own (the toolbox's ``DHRobot.fkine``, ``fkine_all``, ``jacob0``, ``rne``,
``inertia``, ``coriolis``, ``gravload``, ``friction``, ``accel``; Pinocchio's
``framesForwardKinematics``, ``computeFrameJacobian``, ``rnea``, ``crba``,
``computeCoriolisMatrix``, ``computeGeneralizedGravity``, ``aba``). Neither tool is a
dependency of derive: each is imported when an oracle is first built (``ImportError`` when
it is missing). An oracle that cannot model a robot raises :class:`NotApplicable`: the
toolbox's ``DHRobot`` needs a DH table, so it has no model of a joint-form robot.

Pinocchio reads the URDF the robot came from when it was loaded from one (``.urdf``): the
original file, checked to be unchanged (its sha256), with every joint off derive's chain
locked at 0 (``buildReducedModel``), so its frames are the URDF's own links and its bodies
include the side branches derive merged into the chain. The origin angles of the chain's
joints are given to Pinocchio as derive snapped them (1.5707963 as π/2, see
:mod:`derive.model.urdf_input`), so that both read the same chain; everything else is as written.
Every other robot (DH or joint form) is read from its export
(:func:`derive.check.urdf_export.urdf_from_robot`).

Kinematics (:class:`ToolboxOracle`, :class:`PinocchioOracle`) answer in derive's terms:
transforms H_0^1 … H_0^N (tool applied to the last) and the 6×DOF Jacobian, rows [v; ω],
base frame, at the tool point, lengths in the file's unit.

Dynamics (:func:`toolbox_dynamics`, :func:`pinocchio_dynamics`) answer as derive's
generated dynamics functions do: every method takes q, q̇, q̈ in the file's units (radians;
the file's length unit for prismatic joints) and returns forces in SI (N·m, N); M, C and g
are those of the SI coordinates (metres for prismatic joints), so with s = :func:`si_scale`
(1 for revolute joints, metres per unit for prismatic ones)

    τ = M(q) (s∘q̈) + C(q, q̇) (s∘q̇) + g(q) + friction(q̇),

``friction`` being the torque the drive's friction takes (viscous G²·B·q̇ plus Coulomb
|G|·Tc⁺ or |G|·Tc⁻ by the sign of q̇, q̇ in SI; zero at rest), and ``forward_dynamics``
returns q̈ in the file's units. The drive data (Jm, G, B, Tc) are motor-side SI values as in
the toolbox's ``Link``: for a prismatic joint G is motor radians per metre of the joint.

Both models are built in SI: lengths, centres of mass and prismatic coordinates in metres,
inertias in kg·m², so a robot file whose length unit is not mm, cm or m has no dynamics
oracle (:class:`~derive.check.urdf_export.UrdfError`). What each tool cannot model, and how it is
handled here:

- the toolbox's ``DHRobot`` has no fixed rows: they are revolute links held at q = 0 (their
  θ as offset) that carry their row's body; their rows and columns are dropped, and since
  ``accel`` would let them move, forward dynamics of such a robot solves the reduced
  M q̈ = τ − τ(q, q̇, 0) with the toolbox's own ``inertia`` and ``rne``;
- the toolbox's ``payload`` is a point mass: the ``[tool]`` payload (mass, centre of mass,
  inertia) is instead merged into the last link's m, r, I here (tool transform and the
  parallel-axis theorem);
- the toolbox's ``rne`` rotates gravity from the world into frame 0 by ``base.R``, so
  ``[base]`` is passed as the model's base and ``robot.gravity`` as its gravity;
- the toolbox's C ``rne`` is wrong when the first joint is prismatic: such robots use the
  toolbox's ``rne_python`` (see :func:`_python_rne_robot`);
- URDF has no field for armature or drive friction (see :mod:`derive.check.urdf_export`): the Pinocchio
  model gets ``model.armature`` = G²·Jm, which ``rnea``, ``crba`` and ``aba`` include, and
  the friction is computed from the file's B and Tc and added to ``rnea`` (subtracted
  from τ before ``aba``);
- Pinocchio's URDF root ``base_link`` is derive's world (the frame ``[base]`` places the
  robot in), so ``model.gravity.linear`` is ``robot.gravity`` as the file gives it.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from derive.model.robot import MAX_FILE_BYTES, Body, Convention, Joint, JointType, Placement, Robot
from derive.check.urdf_export import TOOL_LINK, link_name, metres_per_unit, urdf_from_robot


class NotApplicable(Exception):
    """The oracle has no model of this robot; the message says why."""


def full_configuration(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Joint vector (N,) for the toolbox model: derive's q (DOF,) with zeros at fixed rows."""
    full = np.zeros(len(robot.joints))
    full[moving_columns(robot)] = q
    return full


def moving_columns(robot: Robot) -> list[int]:
    """Table positions (0-based) of the moving rows: the toolbox's Jacobian columns to keep."""
    return [i for i, joint in enumerate(robot.joints) if joint.is_moving]


def si_scale(robot: Robot) -> np.ndarray:
    """(DOF,) factors from the file's units to SI per moving joint: 1 for revolute joints,
    metres per length unit for prismatic ones (raises ``UrdfError`` for an unknown unit)."""
    metres = float(metres_per_unit(robot))
    return np.array([metres if joint.type is JointType.PRISMATIC else 1.0
                     for joint in robot.moving_joints])


def toolbox_robot(robot: Robot, *, si: bool = False) -> Any:
    """The robot as a roboticstoolbox-python ``DHRobot`` (standard or modified links).

    Fixed rows become revolute links held at q = 0 with their θ as offset; use
    :func:`full_configuration` for the toolbox's joint vector and drop their Jacobian columns.

    With ``si=False`` (kinematics) lengths stay in the file's unit and the links carry no
    dynamics. With ``si=True`` every length is in metres (prismatic joint coordinates too:
    see :class:`ToolboxDynamics`) and each link carries its row's body (m, r in metres, I in
    kg·m² about the centre of mass), its drive (Jm, G, B, Tc as the file gives them) and, on
    the last link, the ``[tool]`` payload merged in; ``gravity`` is the file's (world frame).

    Raises:
        NotApplicable: the robot is in the joint form (a ``DHRobot`` needs DH rows).
    """
    if not robot.convention.is_dh:
        raise NotApplicable("a DHRobot needs a DH table; this robot is in the joint form "
                            "(convention = \"joints\")")
    import roboticstoolbox as rtb

    scale = float(metres_per_unit(robot)) if si else 1.0
    modified = robot.convention is Convention.MODIFIED
    revolute = rtb.RevoluteMDH if modified else rtb.RevoluteDH
    prismatic = rtb.PrismaticMDH if modified else rtb.PrismaticDH
    bodies = [_toolbox_body(joint.body, robot, scale) for joint in robot.joints]
    if si and robot.payload is not None:
        bodies[-1] = _merged(bodies[-1], _payload_in_last_frame(robot, scale))
    links = []
    for joint, body in zip(robot.joints, bodies, strict=True):
        a, alpha = _number(joint.a, robot) * scale, _number(joint.alpha, robot)
        offset = _number(joint.offset, robot)
        dynamics = _toolbox_dynamics_arguments(joint, body, robot) if si else {}
        if joint.type is JointType.REVOLUTE:
            links.append(revolute(d=_number(joint.d, robot) * scale, a=a, alpha=alpha,
                                  offset=offset, **dynamics))
        elif joint.type is JointType.PRISMATIC:
            links.append(prismatic(theta=_number(joint.theta, robot), a=a, alpha=alpha,
                                   offset=offset * scale, **dynamics))
        else:
            links.append(revolute(d=_number(joint.d, robot) * scale, a=a, alpha=alpha,
                                  offset=_number(joint.theta, robot), **dynamics))
    extra = {"gravity": [_number(value, robot) for value in robot.gravity]} if si else {}
    first_prismatic = robot.joints[0].type is JointType.PRISMATIC
    model = _python_rne_robot() if si and first_prismatic else rtb.DHRobot
    return model(links, name=robot.name, base=_placement(robot.base, robot, scale),
                 tool=_placement(robot.tool, robot, scale), **extra)


@functools.cache
def _python_rne_robot() -> type:
    """``DHRobot`` whose ``rne`` (and so ``inertia``, ``coriolis``, ``gravload``, ``accel``)
    is the toolbox's own ``rne_python``, also in the copies ``coriolis`` makes.

    The toolbox's C ``rne`` (roboticstoolbox-python 1.5) is wrong when the first link is
    prismatic, in both conventions: it disagrees with ``rne_python`` and with Pinocchio by up
    to tens of percent, while on seeded random chains with a revolute first link (prismatic
    ones later, any base) the two agree to 1e-14. Such robots get this class; every other
    robot keeps the C path, some 50 times faster.
    """
    import roboticstoolbox as rtb

    class PythonRneDHRobot(rtb.DHRobot):  # type: ignore[misc]
        def rne(self, q: Any, qd: Any = None, qdd: Any = None, gravity: Any = None,
                fext: Any = None, base_wrench: bool = False) -> Any:
            return self.rne_python(q, qd, qdd, gravity=gravity, fext=fext,
                                   base_wrench=base_wrench)

        def __deepcopy__(self, memo: Any) -> Any:  # the toolbox's copy is a plain DHRobot
            result = super().__deepcopy__(memo)
            result.__class__ = type(self)
            return result

    return PythonRneDHRobot


class ToolboxOracle:
    """roboticstoolbox-python's kinematics of a robot, in derive's terms."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.model = toolbox_robot(robot)
        self.columns = moving_columns(robot)

    def transforms(self, q: np.ndarray) -> np.ndarray:
        """(N, 4, 4): ``fkine_all`` frames 1 … N-1, then ``fkine`` (which applies the tool)."""
        full = full_configuration(self.robot, q)
        frames = np.array(self.model.fkine_all(full).A[1:])
        frames[-1] = self.model.fkine(full).A
        return frames

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """(6, DOF): ``jacob0`` without the fixed rows' columns; rows [v; ω], base frame."""
        return self.model.jacob0(full_configuration(self.robot, q))[:, self.columns]


@dataclass(frozen=True)
class _PinocchioChain:
    """A Pinocchio model of a robot and where derive's chain is in it."""

    model: Any  # pinocchio.Model, q of the chain's joints only
    frames: list[int]  # BODY frame of H_0^1 ... H_0^N (the tool frame last)
    joints: list[str]  # Pinocchio joint of each moving row
    base: np.ndarray  # (4, 4) pose of derive's base frame in Pinocchio's world, metres
    source: str  # which URDF Pinocchio read


def _exported_chain(robot: Robot) -> _PinocchioChain:
    """The model of :func:`derive.check.urdf_export.urdf_from_robot`: frames ``link_i`` and ``tool_link``."""
    import pinocchio

    model = pinocchio.buildModelFromXML(urdf_from_robot(robot))
    body = pinocchio.FrameType.BODY  # a file's joint may share a link's name
    frames = [model.getFrameId(link_name(joint.index), body) for joint in robot.joints]
    frames[-1] = model.getFrameId(TOOL_LINK, body)
    return _PinocchioChain(model=model, frames=frames,
                           joints=[joint.name for joint in robot.moving_joints],
                           base=np.eye(4), source="the URDF export")


def _original_chain(robot: Robot) -> _PinocchioChain:
    """The model of the URDF ``robot`` was loaded from, the joints off its chain locked at 0.

    Raises:
        NotApplicable: the file changed since the robot was loaded, or Pinocchio cannot
            reduce the model.
    """
    import pinocchio

    from derive.model.urdf_input import snapped_text, urdf_chain

    path = robot.source.path
    with open(path, "rb") as file:
        data = file.read(MAX_FILE_BYTES + 1)
    if hashlib.sha256(data).hexdigest() != robot.source.sha256:
        raise NotApplicable(f"{path}: the file changed since the robot was loaded")
    base, tip = robot.source.base, robot.source.tip
    chain = urdf_chain(data, path, base=base, tip=tip)
    full = pinocchio.buildModelFromXML(snapped_text(data, path, chain))
    moving = [name for name, joint in zip(chain.joints, robot.joints, strict=True)
              if joint.is_moving]
    locked = [index for index in range(1, full.njoints) if full.names[index] not in moving]
    try:
        model = pinocchio.buildReducedModel(full, locked, pinocchio.neutral(full)) if locked else full
    except ValueError as error:  # e.g. a joint and a link of the same name
        raise NotApplicable(f"{path}: Pinocchio cannot lock the joints off the chain ({error})") from None
    body = pinocchio.FrameType.BODY
    neutral = model.createData()
    pinocchio.framesForwardKinematics(model, neutral, pinocchio.neutral(model))
    base_pose = neutral.oMf[model.getFrameId(chain.base, body)].homogeneous  # above the chain: fixed
    plural = "s" if chain.snapped > 1 else ""
    snaps = (f"; the chain's {chain.snapped} snapped angle{plural} as derive reads them"
             if chain.snapped else "")
    return _PinocchioChain(model=model, frames=[model.getFrameId(link, body) for link in chain.links],
                           joints=moving, base=np.array(base_pose),
                           source=f"the original URDF {path} (the joints off the chain locked "
                                  f"at 0{snaps})")


def _is_from_urdf(robot: Robot) -> bool:
    return not robot.source.builtin and robot.source.path.lower().endswith(".urdf")


class PinocchioOracle:
    """Pinocchio's kinematics and dynamics of the robot's URDF, in derive's terms.

    The URDF (the original one or the export, see the module docstring) is in metres and
    radians: Pinocchio's q holds prismatic positions in metres and (cos θ, sin θ) for each
    continuous joint, and its Jacobian (``LOCAL_WORLD_ALIGNED`` at the last frame) is [v; ω]
    in metres, turned into derive's base frame. For the dynamics the model also gets
    ``armature`` = G²·Jm per joint and the file's gravity (derive's world: the export's
    ``base_link``, or the original URDF's ``--base`` link); the drive friction, which neither
    URDF nor ``rnea`` model, is :func:`drive_friction`, added to τ. Dynamics methods take q,
    q̇, q̈ (DOF,) in the file's units and answer as :class:`ToolboxDynamics` does.

    Attributes:
        reads_original: True when Pinocchio read the URDF the robot was loaded from.
        source: which URDF Pinocchio read, for reports.
    """

    def __init__(self, robot: Robot) -> None:
        import pinocchio

        self.pinocchio = pinocchio
        self.robot = robot
        self.metres = float(metres_per_unit(robot))
        self.reads_original = _is_from_urdf(robot)
        chain = _original_chain(robot) if self.reads_original else _exported_chain(robot)
        self.model, self.frames = chain.model, chain.frames
        self.source = chain.source
        self.base_inverse = np.linalg.inv(chain.base)
        self.joints = [self.model.joints[self.model.getJointId(name)] for name in chain.joints]
        self.prismatic = np.array(
            [joint.type is JointType.PRISMATIC for joint in robot.moving_joints], dtype=bool)
        self.scale = np.where(self.prismatic, self.metres, 1.0)
        self.velocity_columns = [joint.idx_v for joint in self.joints]
        reflected = np.zeros(self.model.nv)
        reflected[self.velocity_columns] = armature(robot)
        self.model.armature = reflected
        gravity = np.array([_number(value, robot) for value in robot.gravity])
        self.model.gravity.linear = chain.base[:3, :3] @ gravity  # in Pinocchio's world
        self.data = self.model.createData()

    def configuration(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's q (nq,) for derive's q (DOF,)."""
        result = self.pinocchio.neutral(self.model)
        for joint, value, prismatic in zip(self.joints, q, self.prismatic, strict=True):
            if prismatic:
                result[joint.idx_q] = value * self.metres
            elif joint.nq == 2:  # continuous: (cos θ, sin θ)
                result[joint.idx_q:joint.idx_q + 2] = np.cos(value), np.sin(value)
            else:
                result[joint.idx_q] = value
        return result

    def transforms(self, q: np.ndarray) -> np.ndarray:
        """(N, 4, 4): poses of frames 1 … N-1 and the tool frame in the base frame, file units."""
        self.pinocchio.framesForwardKinematics(self.model, self.data, self.configuration(q))
        frames = np.array([self.base_inverse @ self.data.oMf[frame].homogeneous
                           for frame in self.frames])
        frames[:, :3, 3] /= self.metres
        return frames

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """(6, DOF): the frame Jacobian of the tool frame, rows [v; ω], base frame, file units."""
        pinocchio = self.pinocchio
        full = pinocchio.computeFrameJacobian(
            self.model, self.data, self.configuration(q), self.frames[-1],
            pinocchio.ReferenceFrame.LOCAL_WORLD_ALIGNED,
        )
        columns = [joint.idx_v for joint in self.joints]
        rotation = self.base_inverse[:3, :3]
        jacobian = np.vstack([rotation @ full[:3, columns], rotation @ full[3:, columns]])
        revolute = ~self.prismatic
        jacobian[:3, revolute] /= self.metres  # m/rad → unit/rad; m/m stays
        jacobian[3:, self.prismatic] *= self.metres  # rad/m → rad/unit (zero anyway)
        return jacobian

    def tangent(self, x: np.ndarray) -> np.ndarray:
        """Pinocchio's (nv,) velocity or acceleration for derive's q̇ or q̈ (DOF,), file units."""
        result = np.zeros(self.model.nv)
        result[self.velocity_columns] = np.asarray(x, dtype=float) * self.scale
        return result

    def _joints_of(self, vector: np.ndarray) -> np.ndarray:
        return np.array(vector)[self.velocity_columns]

    def _matrix_of(self, matrix: np.ndarray) -> np.ndarray:
        return np.array(matrix)[np.ix_(self.velocity_columns, self.velocity_columns)]

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """τ (DOF,), N·m / N: ``rnea`` (rigid bodies and armature) plus the drive friction."""
        tau = self.pinocchio.rnea(self.model, self.data, self.configuration(q),
                                  self.tangent(qd), self.tangent(qdd))
        return self._joints_of(tau) + self.friction(qd)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M (DOF, DOF), SI coordinates, armature included: ``crba``'s upper triangle,
        mirrored."""
        upper = np.triu(self.pinocchio.crba(self.model, self.data, self.configuration(q)))
        return self._matrix_of(upper + np.triu(upper, 1).T)

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, q̇) (DOF, DOF), SI coordinates: ``computeCoriolisMatrix`` (Ṁ − 2C skew)."""
        return self._matrix_of(self.pinocchio.computeCoriolisMatrix(
            self.model, self.data, self.configuration(q), self.tangent(qd)))

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) (DOF,), N·m / N: ``computeGeneralizedGravity``."""
        return self._joints_of(self.pinocchio.computeGeneralizedGravity(
            self.model, self.data, self.configuration(q)))

    def friction(self, qd: np.ndarray) -> np.ndarray:
        """The torque the drive friction takes (DOF,): :func:`drive_friction`."""
        return drive_friction(self.robot, np.asarray(qd, dtype=float) * self.scale)

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ (DOF,) in the file's units: ``aba`` (armature included) with τ − friction."""
        torque = np.zeros(self.model.nv)
        torque[self.velocity_columns] = np.asarray(tau, dtype=float) - self.friction(qd)
        acceleration = self.pinocchio.aba(self.model, self.data, self.configuration(q),
                                          self.tangent(qd), torque)
        return self._joints_of(acceleration) / self.scale


class ToolboxDynamics:
    """roboticstoolbox-python's dynamics of a robot (an SI ``DHRobot``), in derive's terms.

    Methods take q, q̇, q̈ (DOF,) in the file's units, return SI forces and the SI
    coordinates' M, C, g (see the module docstring); ``model`` is the toolbox robot, whose
    joint vector is :meth:`toolbox_vector` of derive's.
    """

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.scale = si_scale(robot)
        self.model = toolbox_robot(robot, si=True)
        self.columns = moving_columns(robot)
        self.has_fixed_rows = len(self.columns) < len(robot.joints)

    def toolbox_vector(self, x: np.ndarray) -> np.ndarray:
        """The toolbox's (N,) joint vector for derive's q, q̇ or q̈ (DOF,) in file units:
        prismatic entries × metres per unit, zeros at the fixed rows."""
        return full_configuration(self.robot, np.asarray(x, dtype=float) * self.scale)

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """τ (DOF,), N·m / N: ``rne`` (rigid bodies, armature G²Jm q̈ and friction)."""
        tau = self.model.rne(self.toolbox_vector(q), self.toolbox_vector(qd),
                             self.toolbox_vector(qdd))
        return np.asarray(tau, dtype=float)[self.columns]

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M (DOF, DOF), SI coordinates, armature included: ``inertia``."""
        inertia = np.asarray(self.model.inertia(self.toolbox_vector(q)), dtype=float)
        return inertia[np.ix_(self.columns, self.columns)]

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, q̇) (DOF, DOF), SI coordinates: ``coriolis`` (friction removed by the toolbox;
        built from the quadratic velocity terms, it is the Christoffel-symbol matrix)."""
        matrix = self.model.coriolis(self.toolbox_vector(q), self.toolbox_vector(qd))
        return np.asarray(matrix, dtype=float)[np.ix_(self.columns, self.columns)]

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) (DOF,), N·m / N: ``gravload`` with the file's gravity (world frame)."""
        return np.asarray(self.model.gravload(self.toolbox_vector(q)), dtype=float)[self.columns]

    def friction(self, qd: np.ndarray) -> np.ndarray:
        """The torque the friction takes (DOF,): minus the toolbox's ``friction``."""
        return -np.asarray(self.model.friction(self.toolbox_vector(qd)),
                           dtype=float)[self.columns]

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ (DOF,) in the file's units for SI forces ``tau``: ``accel`` (friction included).

        With fixed rows (links the toolbox would let move) the reduced system
        M q̈ = τ − τ(q, q̇, 0) is solved instead, with the toolbox's ``inertia`` and ``rne``.
        """
        if self.has_fixed_rows:
            bias = self.inverse_dynamics(q, qd, np.zeros(self.robot.dof))
            acceleration = np.linalg.solve(self.mass_matrix(q), np.asarray(tau) - bias)
        else:
            acceleration = np.asarray(self.model.accel(
                self.toolbox_vector(q), self.toolbox_vector(qd), np.asarray(tau, dtype=float)),
                dtype=float)
        return acceleration / self.scale


def toolbox_dynamics(robot: Robot) -> ToolboxDynamics:
    """roboticstoolbox-python's dynamics of ``robot`` (see :class:`ToolboxDynamics`)."""
    return ToolboxDynamics(robot)


def pinocchio_dynamics(robot: Robot) -> PinocchioOracle:
    """Pinocchio's dynamics of ``robot``'s URDF export (see :class:`PinocchioOracle`)."""
    return PinocchioOracle(robot)


def drive_friction(robot: Robot, qd_si: np.ndarray) -> np.ndarray:
    """The torque the drives' friction takes at SI joint velocities (DOF,): G²·B·q̇ plus
    |G|·Tc⁺ for q̇ > 0, |G|·Tc⁻ for q̇ < 0 (motor-side B and Tc as the toolbox's ``Link``)."""
    result = np.zeros(robot.dof)
    for i, (joint, velocity) in enumerate(zip(robot.moving_joints, qd_si, strict=True)):
        drive = joint.drive
        gear = _number(drive.gear_ratio, robot)
        positive, negative = (_number(value, robot) for value in drive.coulomb_friction)
        coulomb = positive if velocity > 0 else negative if velocity < 0 else 0.0
        viscous = _number(drive.viscous_friction, robot)
        result[i] = gear**2 * viscous * velocity + abs(gear) * coulomb
    return result


def armature(robot: Robot) -> np.ndarray:
    """(DOF,) motor inertia reflected to each joint, G²·Jm (kg·m² or kg)."""
    return np.array([_number(joint.drive.gear_ratio, robot) ** 2
                     * _number(joint.drive.motor_inertia, robot) for joint in robot.moving_joints])


_ToolboxBody = tuple[float, np.ndarray, np.ndarray]  # m [kg], r [m], I about r [kg·m²]


def _toolbox_body(body: Body | None, robot: Robot, scale: float) -> _ToolboxBody:
    if body is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    com = np.array([_number(value, robot) for value in body.com]) * scale
    inertia = np.array([[_number(value, robot) for value in row]
                        for row in body.inertia_matrix().tolist()]) * scale**2
    return _number(body.mass, robot), com, inertia


def _payload_in_last_frame(robot: Robot, scale: float) -> _ToolboxBody:
    """The ``[tool]`` payload expressed in the last DH frame (the tool transform applied)."""
    mass, com, inertia = _toolbox_body(robot.payload, robot, scale)
    tool = _placement(robot.tool, robot, scale).A
    rotation, origin = tool[:3, :3], tool[:3, 3]
    return mass, origin + rotation @ com, rotation @ inertia @ rotation.T


def _merged(first: _ToolboxBody, second: _ToolboxBody) -> _ToolboxBody:
    """One rigid body of two (parallel-axis theorem about the common centre of mass)."""
    (m1, r1, i1), (m2, r2, i2) = first, second
    mass = m1 + m2
    if mass == 0:
        return first
    com = (m1 * r1 + m2 * r2) / mass

    def shifted(m: float, r: np.ndarray) -> np.ndarray:
        d = r - com
        return m * (np.dot(d, d) * np.eye(3) - np.outer(d, d))

    return mass, com, i1 + i2 + shifted(m1, r1) + shifted(m2, r2)


def _toolbox_dynamics_arguments(joint: Joint, body: _ToolboxBody, robot: Robot) -> dict[str, Any]:
    mass, com, inertia = body
    drive = joint.drive
    return {
        "m": mass, "r": com, "I": inertia,
        "Jm": _number(drive.motor_inertia, robot), "G": _number(drive.gear_ratio, robot),
        "B": _number(drive.viscous_friction, robot),
        "Tc": [_number(value, robot) for value in drive.coulomb_friction],
    }


def _number(value: sp.Expr, robot: Robot) -> float:
    values = {parameter.symbol: parameter.value for parameter in robot.parameters}
    return float(sp.sympify(value).xreplace(values))


def _placement(placement: Placement | None, robot: Robot, scale: float = 1.0) -> Any:
    from spatialmath import SE3

    if placement is None:
        return SE3()
    x, y, z = (_number(v, robot) * scale for v in placement.xyz)
    roll, pitch, yaw = (_number(v, robot) for v in placement.rpy)
    return SE3(x, y, z) * SE3.RPY([roll, pitch, yaw], order="zyx")
