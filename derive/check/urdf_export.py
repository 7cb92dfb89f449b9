"""URDF export: a robot's chain as URDF links and joints at its frames (metres, radians).

The kinematic tree, from the root:

- ``base_link``: derive's base frame, the frame H_0^i and J are expressed in;
- fixed joint ``base_joint`` (origin: the file's ``[base]``, identity without one) to
  ``link_0``, frame 0;
- per row i, ``link_{i-1}`` → ``link_i`` (frame i), named after the row:
  the joint form (``convention = "joints"``, URDF's own semantics): one joint ``<name>``
  with the row's origin and axis, a non-zero ``offset`` folded into the origin (a rotation
  about, or a translation along, the axis by the offset, which commutes with the motion);
  a DH row: the row's constant part A_i(q = 0) carried by a joint origin and the motion by a
  joint about/along z: modified DH (the motion comes last): one joint ``<name>`` with origin
  A_i(0); standard DH (the motion comes first, about z_{i-1}): joint ``<name>`` (identity
  origin) to the link ``<name>_link``, then a fixed joint ``<name>_dh`` with origin A_i(0);
  a fixed row: one fixed joint ``<name>`` with origin A_i (DH) or its origin (joint form);
- fixed joint ``tool_joint`` (origin: the file's ``[tool]``, identity without one) to
  ``tool_link``, the frame ``forward`` returns and the Jacobian's reference point.

So the pose of ``link_i`` is H_0^i and that of ``tool_link`` is H_0^N with the tool. A robot
read from a URDF (a joint-form robot) is written back with its rows' origins and axes as
derive read them (snapped angles exactly, e.g. π/2 as 1.5707963267948966). Joint
and link names are separate namespaces (as in URDF): a joint name of derive's own that would
clash with one of the file's, or a ``<name>_link`` that would clash with ``base_link`` or
``tool_link``, gets a trailing ``_``.

Units: URDF lengths are metres, so lengths in mm or cm are converted (prismatic joint
positions too: q_urdf = q_file × metres per unit); other length units are refused with
:class:`UrdfError`. Revolute joints with limits are ``revolute``, without limits
``continuous``; prismatic joints without limits get ±``UNLIMITED_STROKE`` metres. Each
``<limit>`` carries the file's ``effort_limit`` (N·m or N) and ``velocity_limit`` (rad/s, or
m/s converted from the file's unit per second), 0 where the file gives none (URDF's
"unknown"); a continuous joint gets a ``<limit>`` (effort and velocity only) when the file
gives either.

Inertial data: the body a row's frame carries (``Joint.body``) becomes the ``<inertial>`` of
``link_i`` (derive's frame i, also for a fixed row, whose body moves with its own frame) and
the payload of ``[tool]`` that of ``tool_link``: origin xyz = the centre of mass in metres,
rpy = 0 (the tensor is given in the frame's own axes), the mass in kg and the tensor about
the centre of mass in kg·m² (the file's kg·unit² × metres per unit squared). Parameters take
their default values. Links without a body carry no ``<inertial>`` (massless). URDF readers
such as Pinocchio lump the bodies of links behind fixed joints into the moving link before
them, which is the file's rigid attachment.

Not exported, because URDF has no field for them: the drive's reflected motor inertia
(armature G²·Jm; Pinocchio's ``model.armature`` must be set by hand) and its friction.
URDF's ``<dynamics damping friction>`` is a symmetric joint-side model that Pinocchio's
``rnea``/``aba`` ignore, so the file's viscous B and asymmetric Coulomb (Tc⁺, Tc⁻), both
motor-side as in roboticstoolbox-python's ``Link``, are not written as it either;
:mod:`derive.check.oracles` adds both to the Pinocchio model separately. The title and source
path go into a comment, sanitised for XML.

Visuals, so that RViz or meshcat show the arm: grey cylinders along every joint origin's
offset, from the parent link's origin to the child's, on the parent link (which the offset is
fixed in; a standard-DH row's offset rides on ``<name>_link``). A DH row's offset is drawn as
the study draws the arm, along d and then along a (two cylinders meeting at the elbow), a
joint-form row's straight. A short, wider blue cylinder marks every moving joint's axis at its
origin (on the child link); a prismatic joint's travel is the motion of that link, not a
cylinder. The radius is ``VISUAL_RADIUS`` of the arm's extent (the sum of the offsets'
lengths). No collision geometry.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET

import sympy as sp

from derive.symbolic.kinematics import placement_matrix
from derive.model.robot import Body, Convention, Joint, JointType, Placement, Robot

BASE_LINK, TOOL_LINK = "base_link", "tool_link"
UNLIMITED_STROKE = 1000.0  # metres: the range of a prismatic joint the file gives no limits
METRES_PER_UNIT = {"mm": sp.Rational(1, 1000), "cm": sp.Rational(1, 100), "m": sp.Integer(1)}
GIMBAL_LOCK = 1e-12  # |cos(pitch)| below which roll and yaw are not separable
VISUAL_RADIUS = 0.02  # link cylinders' radius as a fraction of the arm's extent
VISUAL_MIN_LENGTH = 1e-9  # metres: shorter offsets get no cylinder
_NOT_XML = re.compile("[^\t\n\r\x20-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")


class UrdfError(ValueError):
    """The robot cannot be written as URDF (e.g. its length unit has no known metre factor)."""


def link_name(index: int) -> str:
    """URDF link of frame ``index`` (0: the frame before row 1)."""
    return f"link_{index}"


def metres_per_unit(robot: Robot) -> sp.Rational:
    """Exact metres per length unit of the robot file (1/1000 for mm).

    Raises:
        UrdfError: the unit is not one of mm, cm, m.
    """
    try:
        return METRES_PER_UNIT[robot.length_unit]
    except KeyError:
        raise UrdfError(
            f"{robot.source.path}: field 'length_unit': URDF is in metres and derive converts "
            f"only " + ", ".join(METRES_PER_UNIT) + f"; got {robot.length_unit!r}"
        ) from None


def urdf_from_robot(robot: Robot) -> str:
    """The URDF document of ``robot`` (see the module docstring for its links and joints).

    Example:
        >>> from derive.model.robot import load_robot
        >>> text = urdf_from_robot(load_robot("planar_2r"))
        >>> '<joint name="theta1" type="continuous">' in text
        True
    """
    scale = metres_per_unit(robot)
    names = _Names(joint.name for joint in robot.joints)  # joints
    links = _Names([BASE_LINK, TOOL_LINK, *(link_name(i) for i in range(len(robot.joints) + 1))])
    root = ET.Element("robot", name=robot.name)
    elbows: dict[str, str] = {}  # joint name → "d then a" order of a DH row's offset
    root.append(ET.Comment(_comment(
        f" {robot.title}: generated by derive export-urdf from {robot.source.path} "
        f"(sha256 {robot.source.sha256}). Lengths in metres (the file's unit is "
        f"{robot.length_unit}), angles in radians; link_i is frame i ({_convention_text(robot)}), "
        "tool_link the tool frame. " + _dynamics_note(robot)
    )))
    ET.SubElement(root, "link", name=BASE_LINK)
    ET.SubElement(root, "link", name=link_name(0))
    base = _placement_origin(robot.base, robot, scale)
    _fixed(root, names.new("base_joint"), BASE_LINK, link_name(0), base)
    for joint in robot.joints:
        parent, child = link_name(joint.index - 1), link_name(joint.index)
        if robot.convention is Convention.JOINTS:
            origin, axis = _joint_form_origin(joint, robot, scale), _axis(joint, robot)
        else:
            origin, axis = _row_origin(joint, robot, scale), (0.0, 0.0, 1.0)
        if joint.type is JointType.FIXED:
            _link(root, child, joint.body, robot, scale)
            _fixed(root, joint.name, parent, child, origin)
        elif robot.convention is not Convention.STANDARD:
            _link(root, child, joint.body, robot, scale)
            _moving(root, joint, parent, child, origin, axis, scale)
        else:
            moved = links.new(f"{joint.name}_link")
            ET.SubElement(root, "link", name=moved)
            _moving(root, joint, parent, moved, ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), axis, scale)
            _link(root, child, joint.body, robot, scale)
            _fixed(root, names.new(f"{joint.name}_dh"), moved, child, origin)
        if robot.convention.is_dh:  # the joint just written carries the row's offset A_i(0)
            elbows[root[-1].get("name")] = robot.convention.value
    last = link_name(len(robot.joints))
    _link(root, TOOL_LINK, robot.payload, robot, scale)
    tool = _placement_origin(robot.tool, robot, scale)
    _fixed(root, names.new("tool_joint"), last, TOOL_LINK, tool)
    _add_visuals(root, elbows)
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


VISUAL_MATERIALS = {"derive_link": "0.6 0.6 0.6 1", "derive_joint": "0.15 0.35 0.7 1"}


def _add_visuals(root: ET.Element, elbows: dict[str, str]) -> None:
    """Cylinders along the links and at the moving joints (see the module docstring).

    ``elbows`` names the joints whose offset is a DH row's (``"standard"``: the elbow is
    after d along z, ``"modified"``: after a along x); the others are drawn straight.
    """
    links = {link.get("name"): link for link in root.iter("link")}
    joints = list(root.iter("joint"))

    def vector(element: ET.Element, attribute: str) -> tuple[float, float, float]:
        x, y, z = (float(value) for value in element.get(attribute, "0 0 0").split())
        return x, y, z

    offsets = [(joint, vector(joint.find("origin"), "xyz")) for joint in joints]
    radius = VISUAL_RADIUS * max(sum(math.hypot(*xyz) for _, xyz in offsets), 1e-3)
    for name, rgba in VISUAL_MATERIALS.items():
        ET.SubElement(ET.SubElement(root, "material", name=name), "color", rgba=rgba)
    for joint, xyz in offsets:
        x, _, z = xyz
        elbow = {"standard": (0.0, 0.0, z), "modified": (x, 0.0, 0.0)}.get(
            elbows.get(joint.get("name"), ""), (0.0, 0.0, 0.0))
        for start, end in (((0.0, 0.0, 0.0), elbow), (elbow, xyz)):
            _cylinder(links[joint.find("parent").get("link")], start, end, radius, "derive_link")
        if joint.get("type") != "fixed":
            axis = vector(joint.find("axis"), "xyz")
            half = tuple(2 * radius * value for value in axis)
            _cylinder(links[joint.find("child").get("link")], tuple(-value for value in half),
                      half, 1.6 * radius, "derive_joint")


def _cylinder(link: ET.Element, start: tuple[float, ...], end: tuple[float, ...],
              radius: float, material: str) -> None:
    """A ``<visual>`` cylinder of ``link`` from ``start`` to ``end`` (link frame, metres);
    none when they are closer than ``VISUAL_MIN_LENGTH``."""
    direction = [b - a for a, b in zip(start, end, strict=True)]
    length = math.hypot(*direction)
    if length <= VISUAL_MIN_LENGTH:
        return
    x, y, z = (value / length for value in direction)
    pitch, yaw = math.acos(max(-1.0, min(1.0, z))), math.atan2(y, x)  # Rz(yaw) Ry(pitch) ẑ = direction
    visual = ET.SubElement(link, "visual")
    centre = [(a + b) / 2 for a, b in zip(start, end, strict=True)]
    ET.SubElement(visual, "origin", xyz=" ".join(map(_number, centre)),
                  rpy=" ".join(map(_number, (0.0, pitch, yaw))))
    ET.SubElement(ET.SubElement(visual, "geometry"), "cylinder", radius=_number(radius),
                  length=_number(length))
    ET.SubElement(visual, "material", name=material)


Origin = tuple[tuple[float, float, float], tuple[float, float, float]]  # (xyz [m], rpy [rad])
Axis = tuple[float, float, float]  # unit vector in the joint frame


def _convention_text(robot: Robot) -> str:
    return "joint form" if robot.convention is Convention.JOINTS else f"{robot.convention.value} DH"


class _Names:
    """Names in one namespace: the reserved ones, then new ones made unique with trailing ``_``."""

    def __init__(self, reserved: object) -> None:
        self.taken = set(reserved)  # type: ignore[call-overload]

    def new(self, name: str) -> str:
        while name in self.taken:
            name += "_"
        self.taken.add(name)
        return name


def _dynamics_note(robot: Robot) -> str:
    """The comment's sentence on what the URDF holds beyond the kinematics."""
    if not robot.has_dynamics:
        return ("Kinematics only: no inertial data; effort and velocity limits as the file "
                "gives them, 0 where unknown. ")
    note = ("Inertial data in kg, metres and kg*m^2 about each centre of mass in its link's axes; "
            "effort and velocity limits as the file gives them, 0 where unknown. ")
    if any(not joint.drive.is_trivial for joint in robot.joints):
        note += ("Not in this URDF (no field for them): the motor inertia reflected to the joints "
                 "(armature G^2 Jm) and the drive friction (viscous B, Coulomb Tc+ / Tc-) of the "
                 "robot file. ")
    return note


def _link(root: ET.Element, name: str, body: Body | None, robot: Robot, scale: sp.Expr) -> None:
    """A ``<link>``, with the ``<inertial>`` of ``body`` (in the link's own frame) if any."""
    link = ET.SubElement(root, "link", name=name)
    if body is None:
        return
    values = {parameter.symbol: parameter.value for parameter in robot.parameters}

    def number(value: sp.Expr, factor: sp.Expr = sp.Integer(1)) -> str:
        return _number(_float(sp.sympify(value).xreplace(values) * factor))

    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz=" ".join(number(value, scale) for value in body.com),
                  rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=number(body.mass))
    xx, yy, zz, xy, xz, yz = (number(value, scale**2) for value in body.inertia)
    ET.SubElement(inertial, "inertia", ixx=xx, ixy=xy, ixz=xz, iyy=yy, iyz=yz, izz=zz)


def _fixed(root: ET.Element, name: str, parent: str, child: str, origin: Origin) -> None:
    joint = ET.SubElement(root, "joint", name=name, type="fixed")
    _connect(joint, parent, child, origin)


def _moving(
    root: ET.Element, joint: Joint, parent: str, child: str, origin: Origin, axis: Axis,
    scale: sp.Expr,
) -> None:
    if joint.type is JointType.REVOLUTE:
        kind = "revolute" if joint.limits else "continuous"
        limits = joint.limits
    else:
        kind = "prismatic"
        stroke = (-UNLIMITED_STROKE, UNLIMITED_STROKE)
        limits = tuple(float(value * scale) for value in joint.limits) if joint.limits else stroke
    element = ET.SubElement(root, "joint", name=joint.name, type=kind)
    _connect(element, parent, child, origin)
    ET.SubElement(element, "axis", xyz=" ".join(map(_number, axis)))
    # "0" is URDF's unknown; the effort is N·m or N in the file already, a prismatic joint's
    # velocity is converted from the file's length unit per second to m/s.
    effort = "0" if joint.effort_limit is None else _number(joint.effort_limit)
    velocity = "0"
    if joint.velocity_limit is not None:
        factor = scale if joint.type is JointType.PRISMATIC else 1
        velocity = _number(_float(sp.Float(joint.velocity_limit, 20) * factor))
    if kind != "continuous":
        assert limits is not None
        ET.SubElement(element, "limit", lower=_number(limits[0]), upper=_number(limits[1]),
                      effort=effort, velocity=velocity)
    elif joint.effort_limit is not None or joint.velocity_limit is not None:
        ET.SubElement(element, "limit", effort=effort, velocity=velocity)


def _connect(joint: ET.Element, parent: str, child: str, origin: Origin) -> None:
    xyz, rpy = origin
    ET.SubElement(joint, "origin", xyz=" ".join(map(_number, xyz)), rpy=" ".join(map(_number, rpy)))
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)


def _row_origin(joint: Joint, robot: Robot, scale: sp.Expr) -> Origin:
    """A_i at q = 0 as (xyz, rpy): standard Rz(θ)Tz(d)Tx(a)Rx(α), modified Rx(α)Tx(a)Rz(θ)Tz(d)."""
    values = {parameter.symbol: parameter.value for parameter in robot.parameters}
    theta = joint.offset if joint.type is JointType.REVOLUTE else joint.theta
    d = joint.offset if joint.type is JointType.PRISMATIC else joint.d
    theta, d, a, alpha = (
        sp.sympify(value).xreplace(values) for value in (theta, d, joint.a, joint.alpha)
    )
    ct, st, ca, sa = sp.cos(theta), sp.sin(theta), sp.cos(alpha), sp.sin(alpha)
    if robot.convention is Convention.STANDARD:
        rotation = [[ct, -st * ca, st * sa], [st, ct * ca, -ct * sa], [0, sa, ca]]
        position = (a * ct, a * st, d)
    else:
        rotation = [[ct, -st, 0], [ca * st, ca * ct, -sa], [sa * st, sa * ct, ca]]
        position = (a, -sa * d, ca * d)
    xyz = tuple(_float(value * scale) for value in position)
    return (xyz[0], xyz[1], xyz[2]), _rpy([[_float(value) for value in row] for row in rotation])


def _joint_form_origin(joint: Joint, robot: Robot, scale: sp.Expr) -> Origin:
    """A joint-form row's origin as (xyz, rpy), its offset folded in (see the module
    docstring); without an offset the row's own rpy, so written angles stay as they are."""
    assert joint.origin is not None
    if joint.offset == 0:
        return _placement_origin(joint.origin, robot, scale)
    values = {parameter.symbol: parameter.value for parameter in robot.parameters}
    assert joint.axis is not None
    axis = sp.Matrix(joint.axis)
    offset = joint.offset
    motion = sp.eye(4)
    if joint.type is JointType.PRISMATIC:
        motion[:3, 3] = axis * offset
    else:
        cross = sp.Matrix([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        motion[:3, :3] = (sp.cos(offset) * sp.eye(3) + (1 - sp.cos(offset)) * axis * axis.T
                          + sp.sin(offset) * cross)
    matrix = (placement_matrix(joint.origin) * motion).xreplace(values)
    x, y, z = (_float(matrix[i, 3] * scale) for i in range(3))
    return (x, y, z), _rpy([[_float(matrix[i, j]) for j in range(3)] for i in range(3)])


def _axis(joint: Joint, robot: Robot) -> Axis:
    """A joint-form row's unit axis as floats (z for a fixed row, which has none)."""
    if joint.axis is None:
        return (0.0, 0.0, 1.0)
    values = {parameter.symbol: parameter.value for parameter in robot.parameters}
    x, y, z = (_float(sp.sympify(value).xreplace(values)) for value in joint.axis)
    return (x, y, z)


def _placement_origin(placement: Placement | None, robot: Robot, scale: sp.Expr) -> Origin:
    if placement is None:
        return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    values = {parameter.symbol: parameter.value for parameter in robot.parameters}
    x, y, z = (_float(sp.sympify(value).xreplace(values) * scale) for value in placement.xyz)
    roll, pitch, yaw = (_float(sp.sympify(value).xreplace(values)) for value in placement.rpy)
    return (x, y, z), (roll, pitch, yaw)


def _rpy(rotation: list[list[float]]) -> tuple[float, float, float]:
    """(roll, pitch, yaw) with rotation = Rz(yaw) Ry(pitch) Rx(roll), URDF's convention."""
    (r00, _, _), (r10, r11, r12), (r20, r21, r22) = rotation
    cos_pitch = math.hypot(r00, r10)
    pitch = math.atan2(-r20, cos_pitch)
    if cos_pitch < GIMBAL_LOCK:  # only roll ∓ yaw is defined: take yaw = 0
        return math.atan2(-r12, r11), pitch, 0.0
    return math.atan2(r21, r22), pitch, math.atan2(r10, r00)


def _float(value: sp.Expr) -> float:
    return float(sp.N(value, 20))


def _number(value: float) -> str:
    """Shortest text that reads back as the same double; no negative zero."""
    return repr(float(value) + 0.0)


def _comment(text: str) -> str:
    """Text safe inside ``<!-- -->``: no characters XML forbids, no ``--``, no trailing ``-``."""
    text = _NOT_XML.sub("?", text)
    while "--" in text:
        text = text.replace("--", "- -")
    return text + " " if text.endswith("-") else text
