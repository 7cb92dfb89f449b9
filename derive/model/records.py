"""The frozen records of a validated robot: conventions, joints, bodies, placements, the robot."""

from __future__ import annotations

import dataclasses
import shlex
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

import sympy as sp


class Convention(Enum):
    """How the rows of a table place each frame in the previous one."""

    STANDARD = "standard"  # distal DH (Spong): A_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)
    MODIFIED = "modified"  # proximal DH (Craig): A_i = Rx(α_{i-1}) Tx(a_{i-1}) Rz(θ_i) Tz(d_i)
    JOINTS = "joints"  # joint form (URDF): A_i = origin_i · motion of q_i about/along axis_i

    @property
    def is_dh(self) -> bool:
        return self is not Convention.JOINTS


class JointType(Enum):
    """Kind of a DH row: which field, if any, is the joint variable."""

    REVOLUTE = "revolute"  # θ = q + offset
    PRISMATIC = "prismatic"  # d = q + offset
    FIXED = "fixed"  # no variable


class AngleUnit(Enum):
    """Unit of every constant angle written in a robot file."""

    DEG = "deg"
    RAD = "rad"


class RobotFileError(ValueError):
    """A robot file is missing, unreadable or invalid; the message says where and why."""


@dataclass(frozen=True)
class Parameter:
    """A named constant: a symbol in LaTeX, its value baked into numeric code."""

    name: str
    symbol: sp.Symbol
    value: sp.Expr  # exact number, in the unit of the fields that use it


@dataclass(frozen=True)
class Body:
    """Inertial data of a rigid body, in the frame it moves with (exact SymPy values).

    ``mass`` in kg; ``com`` the centre of mass in the file's length unit; ``inertia`` the
    tensor about the centre of mass in the frame's axes, kg·(length unit)², as its entries
    ``(xx, yy, zz, xy, xz, yz)`` (the tensor's own products, as URDF writes them).
    Values may contain parameter symbols.
    """

    mass: sp.Expr
    com: tuple[sp.Expr, sp.Expr, sp.Expr]
    inertia: tuple[sp.Expr, sp.Expr, sp.Expr, sp.Expr, sp.Expr, sp.Expr]

    def inertia_matrix(self) -> sp.Matrix:
        """3×3 inertia tensor about the centre of mass, kg·(length unit)²."""
        xx, yy, zz, xy, xz, yz = self.inertia
        return sp.Matrix([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


@dataclass(frozen=True)
class Drive:
    """Motor and gearbox of a joint, as roboticstoolbox-python's ``Link`` (Jm, G, B, Tc).

    ``motor_inertia`` kg·m² at the motor (reflected to the joint as G²·Jm),
    ``gear_ratio`` G, ``viscous_friction`` B and ``coulomb_friction`` (Tc⁺, Tc⁻), motor side,
    SI units. The defaults describe no motor: Jm = B = Tc = 0, G = 1.
    """

    motor_inertia: sp.Expr = sp.Integer(0)
    gear_ratio: sp.Expr = sp.Integer(1)
    viscous_friction: sp.Expr = sp.Integer(0)
    coulomb_friction: tuple[sp.Expr, sp.Expr] = (sp.Integer(0), sp.Integer(0))

    @property
    def is_trivial(self) -> bool:
        """True when the drive adds neither armature nor friction."""
        return (self.motor_inertia == 0 and self.viscous_friction == 0
                and all(value == 0 for value in self.coulomb_friction))


@dataclass(frozen=True)
class Joint:
    """One row of the table. Angles in radians, lengths in the file's unit, exact SymPy values.

    A DH row has ``theta``, ``d``, ``a`` and ``alpha``: ``theta`` is None for a revolute row and
    ``d`` is None for a prismatic row (that field is the joint variable plus ``offset``). A row
    of the joint form has instead ``origin`` (frame i−1 ← joint frame) and ``axis`` (a unit
    vector in the joint frame, which the motion leaves in place, so it is also frame i's):
    frame i is the joint frame turned about, or slid along, the axis by q + offset (URDF
    semantics). Expressions may contain parameter symbols.
    """

    index: int  # 1-based row number in the table
    name: str
    latex: str
    type: JointType
    theta: sp.Expr | None
    d: sp.Expr | None
    a: sp.Expr | None  # None in the joint form
    alpha: sp.Expr | None  # None in the joint form
    offset: sp.Expr
    limits: tuple[float, float] | None  # radians (revolute) or length unit (prismatic)
    body: Body | None = None  # the rigid body moving with frame i; None: massless
    drive: Drive = field(default_factory=Drive)
    velocity_limit: float | None = None  # rad/s (revolute) or length unit/s (prismatic)
    effort_limit: float | None = None  # N·m (revolute) or N (prismatic)
    origin: Placement | None = None  # joint form only
    axis: tuple[sp.Expr, sp.Expr, sp.Expr] | None = None  # joint form only (z for a fixed row)
    link: str | None = None  # a URDF's name of the link carrying frame i (the joint's child)

    @property
    def is_moving(self) -> bool:
        return self.type is not JointType.FIXED


@dataclass(frozen=True)
class Placement:
    """A constant rigid transform ``Trans(xyz) · Rz(yaw) · Ry(pitch) · Rx(roll)`` (URDF order)."""

    xyz: tuple[sp.Expr, sp.Expr, sp.Expr]  # length unit
    rpy: tuple[sp.Expr, sp.Expr, sp.Expr]  # radians


@dataclass(frozen=True)
class Source:
    """Where a robot came from: a display path (never absolute for built-ins) and its hash."""

    path: str
    sha256: str
    builtin: bool
    base: str | None = None  # a URDF's chain as chosen by --base and --tip (None: the default)
    tip: str | None = None
    parametric: bool = False  # DH lengths made parameters (--parametric)

    @property
    def command_words(self) -> tuple[str, ...]:
        """How to name this robot on the command line: the name or path, then its options
        (``--base``, ``--tip``, ``--parametric``), one word each, unquoted."""
        words = [Path(self.path).stem if self.builtin else self.path]
        for option, value in (("--base", self.base), ("--tip", self.tip)):
            if value is not None:
                words += [option, value]
        return (*words, *(["--parametric"] if self.parametric else []))

    @property
    def command_argument(self) -> str:
        """:attr:`command_words` as a shell would need them (``shlex.join``), every
        non-printable character written ``?`` so that the text stays on one line."""
        return shlex.join("".join(char if char.isprintable() else "?" for char in word)
                          for word in self.command_words)


@dataclass(frozen=True)
class Robot:
    """A validated serial arm: DH rows in table order plus optional base and tool."""

    name: str
    title: str
    convention: Convention
    angle_unit: AngleUnit
    length_unit: str
    parameters: tuple[Parameter, ...]
    joints: tuple[Joint, ...]
    base: Placement | None
    tool: Placement | None
    source: Source
    payload: Body | None = None  # a body rigidly attached to the tool frame ([tool] mass, com, inertia)
    gravity: tuple[sp.Expr, sp.Expr, sp.Expr] = (sp.Integer(0), sp.Integer(0), sp.Rational(-981, 100))
    # m/s², in the world frame that [base] places the robot in
    notes: tuple[str, ...] = ()  # what the loader changed (a normalised axis, a snapped angle)
    symbolic_lengths: bool = False  # latex_lengths = "symbols": the write-up prints a_i, d_i
    illustrative: bool = False  # [dynamics] illustrative = true: masses, inertias, limits made up

    @property
    def has_dynamics(self) -> bool:
        """True when the file gives inertial data (a body of some row or a payload)."""
        return self.payload is not None or any(joint.body is not None for joint in self.joints)

    @property
    def moving_joints(self) -> tuple[Joint, ...]:
        return tuple(joint for joint in self.joints if joint.is_moving)

    @property
    def dof(self) -> int:
        return len(self.moving_joints)


def without_inertial_data(robot: Robot) -> Robot:
    """``robot`` without its bodies and payload, for what needs only the kinematics (``derive
    workspace``): its modules have the same frames and Jacobian, and no dynamics is derived."""
    return dataclasses.replace(
        robot, payload=None,
        joints=tuple(dataclasses.replace(joint, body=None) for joint in robot.joints))
