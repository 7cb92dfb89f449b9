"""URDF export: Pinocchio loads the URDF of every built-in and test robot, and its forward
kinematics and frame Jacobians agree with the NumPy modules; joint types, limits, units,
names and escaping; ``derive export-urdf``; the joint form exported with its origins and
axes, and a URDF-loaded robot's export loaded back (same forward, Jacobian, dynamics)."""

from __future__ import annotations

import importlib.metadata
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio
import pytest

from derive.cli import main
from derive.output.render import import_generated
from derive.model.robot import (
    JointType,
    Robot,
    builtin_robot_names,
    load_robot,
    parse_robot,
    parse_urdf,
    without_inertial_data,
)
from derive.check.urdf_export import UNLIMITED_STROKE, UrdfError, urdf_from_robot
from tests.conftest import committed_module
from tests.test_kinematics import TEST_ROBOTS
from tests.test_library import configurations

RTOL = 1e-9
EXAMPLES = Path(importlib.metadata.distribution("example-robot-data").locate_file(
    "cmeel.prefix/share/example-robot-data/robots"))
METRES = {"mm": 1e-3, "m": 1.0}


def pinocchio_model(robot: Robot) -> pinocchio.Model:
    return pinocchio.buildModelFromXML(urdf_from_robot(robot))


def pinocchio_configuration(model: pinocchio.Model, robot: Robot, q: np.ndarray) -> np.ndarray:
    """Pinocchio's q for derive's q: integrate the tangent vector (rad, metres) from neutral,
    which also fills the (cos θ, sin θ) pair of each continuous joint."""
    velocity = np.zeros(model.nv)
    for joint, value in zip(robot.moving_joints, q, strict=True):
        scale = METRES[robot.length_unit] if joint.type is JointType.PRISMATIC else 1.0
        velocity[model.joints[model.getJointId(joint.name)].idx_v] = value * scale
    return pinocchio.integrate(model, pinocchio.neutral(model), velocity)


def in_metres(robot: Robot, transforms: np.ndarray, jacobian: np.ndarray):
    """derive's (N, 4, 4) transforms and (6, DOF) Jacobian converted to metres (per rad/metre)."""
    metres = METRES[robot.length_unit]
    transforms = np.array(transforms)
    transforms[..., :3, 3] *= metres
    jacobian = np.array(jacobian)
    revolute = [joint.type is JointType.REVOLUTE for joint in robot.moving_joints]
    prismatic = [not value for value in revolute]
    jacobian[:3, revolute] *= metres
    jacobian[3:, prismatic] /= metres
    return transforms, jacobian


def numpy_module(robot: Robot):
    """The robot's NumPy module: as committed for a built-in, else rendered in memory from the
    kinematics alone (frames and Jacobian do not depend on the inertial data)."""
    if robot.source.builtin:
        return committed_module(robot.name)
    return import_generated(without_inertial_data(robot), "numpy")


ROBOTS = [*builtin_robot_names(), *(str(path) for path in TEST_ROBOTS)]


# Every built-in (their committed modules) and three test robots by default (standard and
# modified DH, mm, a prismatic joint, a tool); every test robot with -m exhaustive.
DEFAULT_ROBOTS = (*builtin_robot_names(), "craig_arm", "dyn_scara_mm", "dyn_modified_mm")


@pytest.mark.parametrize("name", [
    name if Path(name).stem in DEFAULT_ROBOTS else pytest.param(name, marks=pytest.mark.exhaustive)
    for name in ROBOTS], ids=lambda name: Path(name).stem)
def test_pinocchio_agrees_with_the_numpy_module(name):
    robot = load_robot(name)
    assert_pinocchio_agrees(robot, numpy_module(robot))


def assert_pinocchio_agrees(robot: Robot, module) -> None:
    """Pinocchio's link_i and tool_link poses and tool_link Jacobian equal the module's."""
    model = pinocchio_model(robot)
    data = model.createData()
    assert model.nv == robot.dof
    body = pinocchio.FrameType.BODY  # links; a joint of the file may have a link's name
    frames = [model.getFrameId(f"link_{joint.index}", body) for joint in robot.joints]
    tool = model.getFrameId("tool_link", body)
    moving = [model.joints[model.getJointId(joint.name)].idx_v for joint in robot.moving_joints]
    for q in configurations(robot, 25, np.random.default_rng(3)):
        expected_transforms, expected_jacobian = in_metres(
            robot, module.transforms(q), module.jacobian(q))
        size = max(1.0 * METRES[robot.length_unit], np.abs(expected_transforms[:, :3, 3]).max())
        configuration = pinocchio_configuration(model, robot, q)
        pinocchio.framesForwardKinematics(model, data, configuration)
        poses = np.array([data.oMf[frame].homogeneous for frame in [*frames[:-1], tool]])
        for pose, expected in zip(poses, expected_transforms, strict=True):
            np.testing.assert_allclose(pose[:3, :3], expected[:3, :3], rtol=0, atol=RTOL)
            np.testing.assert_allclose(pose[:3, 3], expected[:3, 3], rtol=0, atol=RTOL * size)
        if robot.tool is None:  # then the last DH frame is the tool frame
            np.testing.assert_allclose(data.oMf[frames[-1]].homogeneous, poses[-1],
                                       rtol=0, atol=RTOL * size)
        jacobian = pinocchio.computeFrameJacobian(
            model, data, configuration, tool, pinocchio.ReferenceFrame.LOCAL_WORLD_ALIGNED,
        )[:, moving]
        np.testing.assert_allclose(jacobian[:3], expected_jacobian[:3], rtol=0, atol=RTOL * size)
        np.testing.assert_allclose(jacobian[3:], expected_jacobian[3:], rtol=0, atol=RTOL)


def test_joint_types_and_limits():
    stanford = pinocchio_model(load_robot("stanford_arm"))
    assert [joint.shortname() for joint in stanford.joints[1:]] == [
        "JointModelRZ", "JointModelRZ", "JointModelPZ", "JointModelRZ", "JointModelRZ",
        "JointModelRZ"]
    degrees = np.radians([170, 170, 0, 170, 90, 170])  # the file's limits; joint 3 in metres
    np.testing.assert_allclose(stanford.lowerPositionLimit, -degrees + [0, 0, 0.3048, 0, 0, 0],
                               rtol=1e-15)
    np.testing.assert_allclose(stanford.upperPositionLimit, degrees + [0, 0, 1.27, 0, 0, 0],
                               rtol=1e-15)
    hsr = pinocchio_model(load_robot("denso_hsr"))  # no limits: continuous joints, nq = 2 each
    assert [joint.shortname() for joint in hsr.joints[1:]] == [
        "JointModelRUBZ", "JointModelRUBZ", "JointModelPZ", "JointModelRUBZ"]
    assert (hsr.nq, hsr.nv) == (7, 4)
    stroke = hsr.lowerPositionLimit[4], hsr.upperPositionLimit[4]  # d1: q index 4
    assert stroke == (-UNLIMITED_STROKE, UNLIMITED_STROKE)


SMALL = """
name = "small"
title = {title}
length_unit = "{unit}"
[[joints]]
name = "{first}"
type = "revolute"
d = 100
a = 250
alpha = 90
limits = [-90, 90]
[[joints]]
name = "{second}"
type = "prismatic"
theta = 0
a = 0
alpha = 0
limits = [-20, 200]
[tool]
xyz = [0, 0, 50]
"""


def small_robot(unit: str = "mm", title: str = '"Small"', first: str = "shoulder",
                second: str = "slide") -> Robot:
    text = SMALL.format(unit=unit, title=title, first=first, second=second)
    return parse_robot(text.encode(), "small.toml")


@pytest.mark.parametrize(("unit", "metres"), [("mm", 0.001), ("cm", 0.01), ("m", 1.0)])
def test_lengths_are_converted_to_metres(unit, metres):
    root = ET.fromstring(urdf_from_robot(small_robot(unit)))
    joints = {joint.get("name"): joint for joint in root.iter("joint")}
    xyz = [float(value) for value in joints["shoulder_dh"].find("origin").get("xyz").split()]
    np.testing.assert_allclose(xyz, [250 * metres, 0, 100 * metres], rtol=1e-15)
    rpy = [float(value) for value in joints["shoulder_dh"].find("origin").get("rpy").split()]
    np.testing.assert_allclose(rpy, [math.pi / 2, 0, 0], rtol=1e-15)
    limit = joints["slide"].find("limit")
    assert float(limit.get("lower")) == pytest.approx(-20 * metres, rel=1e-15)
    assert float(limit.get("upper")) == pytest.approx(200 * metres, rel=1e-15)
    upper = float(joints["shoulder"].find("limit").get("upper"))
    assert upper == pytest.approx(math.pi / 2, rel=1e-15)
    tool = [float(value) for value in joints["tool_joint"].find("origin").get("xyz").split()]
    np.testing.assert_allclose(tool, [0, 0, 50 * metres], rtol=1e-15)


def test_unknown_length_units_are_refused(capsys, tmp_path):
    robot = small_robot("in")
    with pytest.raises(UrdfError, match=r"small\.toml: field 'length_unit'.*mm, cm, m; got 'in'"):
        urdf_from_robot(robot)
    path = tmp_path / "small.toml"
    path.write_text(SMALL.format(unit="in", title='"Small"', first="shoulder", second="slide"))
    assert main(["export-urdf", str(path)]) == 2
    assert "length_unit" in capsys.readouterr().err


@pytest.mark.parametrize(("first", "second", "joints", "links"), [
    ("tool_joint", "tool_joint_dh", {"tool_joint_dh_", "tool_joint_"}, {"tool_joint_link"}),
    ("tool", "base", {"tool_dh", "base_dh", "tool_joint"}, {"tool_link_", "base_link_"}),
    ("link_2", "link_1", {"link_2_dh", "link_1_dh"}, {"link_2_link", "link_1_link"}),
])
def test_names_that_clash_with_derives_own_are_made_unique(first, second, joints, links):
    robot = small_robot(first=first, second=second)
    root = ET.fromstring(urdf_from_robot(robot))
    joint_names = [joint.get("name") for joint in root.iter("joint")]
    link_names = [link.get("name") for link in root.iter("link")]
    assert len(joint_names) == len(set(joint_names)) and len(link_names) == len(set(link_names))
    assert {first, second, "base_joint"} | joints <= set(joint_names)
    assert {"base_link", "link_0", "link_1", "link_2", "tool_link"} | links <= set(link_names)
    assert_pinocchio_agrees(robot, import_generated(robot, "numpy"))


TITLES = ['"a -- b --> <c> & \\"d\\" -"', '"<!-- ]]> &amp;"', '"Ω \\uFFFF"']


@pytest.mark.parametrize("title", TITLES)
def test_the_title_is_escaped(title):
    text = urdf_from_robot(small_robot(title=title))
    root = ET.fromstring(text)  # well-formed XML
    assert [child.tag for child in root][:2] == ["link", "link"]  # the comment hid nothing
    comment = text.split("<!--", 1)[1].split("-->", 1)[0]
    assert "--" not in comment and not comment.endswith("-")
    assert pinocchio.buildModelFromXML(text).nv == 2


def test_export_urdf_command(tmp_path, capsys):
    expected = urdf_from_robot(load_robot("panda"))
    assert main(["export-urdf", "panda"]) == 0
    assert capsys.readouterr().out == expected
    target = tmp_path / "panda.urdf"
    target.write_text("old")
    assert main(["export-urdf", "panda", "-o", str(target)]) == 0
    assert target.read_text() == expected
    assert sorted(path.name for path in tmp_path.iterdir()) == ["panda.urdf"]  # no temporary left
    assert main(["export-urdf", "panda", "-o", str(tmp_path)]) == 2
    assert main(["export-urdf", "panda", "-o", str(tmp_path / "missing" / "x.urdf")]) == 1
    assert main(["export-urdf", "no_such_robot"]) == 2


def test_output_is_deterministic():
    robot = load_robot("ur5")
    assert urdf_from_robot(robot) == urdf_from_robot(load_robot("ur5"))
    head = '<?xml version="1.0" encoding="utf-8"?>\n<robot name="ur5">'
    assert urdf_from_robot(robot).startswith(head)


# -- dynamics: <inertial> and effort/velocity limits ------------------------------------------

DYNAMICS_ROBOTS = Path(__file__).resolve().parent / "data" / "robots"


def inertials(root: ET.Element) -> dict[str, tuple[float, list[float], list[float]]]:
    """link name → (mass, com xyz, [ixx, iyy, izz, ixy, ixz, iyz]) of every <inertial>."""
    result = {}
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        origin = inertial.find("origin")
        assert origin.get("rpy") == "0 0 0"
        tensor = inertial.find("inertia")
        result[link.get("name")] = (
            float(inertial.find("mass").get("value")),
            [float(value) for value in origin.get("xyz").split()],
            [float(tensor.get(key)) for key in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")],
        )
    return result


def test_inertial_data_is_exported_in_si():
    """dyn_fixed_rows (mm): each body on link_i (a fixed row's too) and the payload on
    tool_link, com in metres, inertia in kg·m²; parameters at their defaults."""
    robot = load_robot(DYNAMICS_ROBOTS / "dyn_fixed_rows.toml")
    text = urdf_from_robot(robot)
    root = ET.fromstring(text)
    found = inertials(root)
    assert set(found) == {"link_1", "link_2", "link_3", "link_4", "link_5", "tool_link"}
    mass, com, tensor = found["link_1"]
    assert mass == 2.5
    np.testing.assert_allclose(com, [-0.02, -0.08, 0.01], rtol=1e-15)
    np.testing.assert_allclose(tensor, np.array([9875.33, 10268.7, 4856.0, -283.05, -1734.99,
                                                 -907.177]) * 1e-6, rtol=1e-15)
    mass, com, tensor = found["link_2"]  # mass = "m2", com x = "-l2 / 2"
    assert mass == 1.5
    np.testing.assert_allclose(com, [-0.15, 0.01, 0.0], rtol=1e-15)
    mass, com, tensor = found["link_3"]  # the fixed row "bracket"
    assert mass == 0.7
    np.testing.assert_allclose(com, [-0.03, 0.01, 0.02], rtol=1e-15)
    mass, com, tensor = found["tool_link"]
    assert mass == 0.9
    np.testing.assert_allclose(com, [0.01, 0, 0.03], rtol=1e-15)
    np.testing.assert_allclose(tensor, np.array([960, 810, 730, 50, 0, 0]) * 1e-6, rtol=1e-15)
    joints = {joint.get("name"): joint for joint in root.iter("joint")}
    limit = joints["slide"].find("limit")
    assert (limit.get("effort"), limit.get("velocity")) == ("120.0", "0.5")  # 500 mm/s
    assert joints["shoulder"].find("limit") is None  # continuous, no effort or velocity limit
    comment = text.split("<!--", 1)[1].split("-->", 1)[0]
    assert "armature G^2 Jm" in comment and "Coulomb" in comment  # what URDF cannot hold


def test_pinocchio_reads_the_inertias_and_limits():
    """Pinocchio lumps each fixed link's body into the moving one before it: the total mass
    is the file's, and each joint's effort and velocity limits are the file's (SI)."""
    robot = load_robot(DYNAMICS_ROBOTS / "dyn_scara_mm.toml")
    model = pinocchio_model(robot)
    total = sum(inertia.mass for inertia in model.inertias)
    assert total == pytest.approx(4.2 + 3.1 + 0.9 + 0.4 + 0.6, rel=1e-15)
    np.testing.assert_allclose(model.effortLimit, [40, 20, 250, 0], rtol=1e-15)
    np.testing.assert_allclose(model.velocityLimit, [6.5, 7.0, 1.1, 0], rtol=1e-15)
    data = model.createData()
    configuration = pinocchio.neutral(model)
    com = pinocchio.centerOfMass(model, data, configuration)  # metres, base frame
    assert np.abs(com).max() < 1.0  # millimetres converted (a 480 mm arm)
    # link_1's body alone: its spatial inertia about the joint, as Pinocchio holds it
    first = model.inertias[model.getJointId("phi")]
    assert first.mass == pytest.approx(4.2, rel=1e-15)
    np.testing.assert_allclose(first.lever, [0.205 - 0.110, 0.004, 0.146 - 0.020], rtol=1e-12)


def test_a_continuous_joint_with_limits_of_effort_and_velocity():
    text = """
name = "spinner"
length_unit = "mm"
[[joints]]
name = "spin"
type = "revolute"
d = 0
a = 100
alpha = 0
mass = 1.0
com = [-50, 0, 0]
effort_limit = 12.5
velocity_limit = 3
"""
    robot = parse_robot(text.encode(), "spinner.toml")
    root = ET.fromstring(urdf_from_robot(robot))
    (joint,) = [joint for joint in root.iter("joint") if joint.get("name") == "spin"]
    assert joint.get("type") == "continuous"
    limit = joint.find("limit")
    assert limit.attrib == {"effort": "12.5", "velocity": "3.0"}
    model = pinocchio.buildModelFromXML(urdf_from_robot(robot))
    assert (model.effortLimit.tolist(), model.velocityLimit.tolist()) == ([12.5], [3.0])


def test_a_kinematic_robot_has_no_inertial_and_unknown_limits():
    root = ET.fromstring(urdf_from_robot(small_robot()))
    assert not inertials(root)
    limits = [joint.find("limit") for joint in root.iter("joint") if joint.get("type") != "fixed"]
    assert [(limit.get("effort"), limit.get("velocity")) for limit in limits] == [("0", "0")] * 2


# -- the joint form: origins and axes written directly; a URDF-loaded robot round-trips -----

JOINT_FORM = """
name = "oblique"
title = "Joint form: a flipped axis, an oblique one, offsets, a fixed row, mm"
convention = "joints"
angle_unit = "deg"
length_unit = "mm"
[base]
xyz = [10, -20, 30]
rpy = [0, 0, 30]
[[joints]]
name = "yaw"
type = "revolute"
origin = { xyz = [0, 0, 120] }
axis = [0, 0, -1]
offset = 15
limits = [-170, 170]
mass = 3.0
com = [0, 10, 40]
inertia = { xx = 9000, yy = 8000, zz = 5000, xy = 100 }
[[joints]]
name = "pitch"
type = "revolute"
origin = { xyz = [30, 0, 40], rpy = [90, 0, 0] }
axis = [1, 2, 2]
offset = -20
mass = 2.0
com = [125, 0, 0]
inertia = { xx = 2000, yy = 30000, zz = 30000 }
[[joints]]
name = "bracket"
type = "fixed"
origin = { xyz = [250, 0, 0], rpy = [0, -45, 0] }
mass = 0.4
com = [5, 5, 0]
inertia = { xx = 100, yy = 100, zz = 150 }
[[joints]]
name = "slide"
type = "prismatic"
origin = { xyz = [0, 15, 0], rpy = [12.5, 0, 0] }
axis = [0, 1, 0]
offset = 20
limits = [-50, 150]
mass = 1.0
com = [0, -30, 0]
inertia = { xx = 800, yy = 300, zz = 800 }
[tool]
xyz = [0, 0, 80]
mass = 0.3
com = [0, 0, 10]
inertia = { xx = 50, yy = 50, zz = 40 }
"""


def joint_form_robot() -> Robot:
    return parse_robot(JOINT_FORM.encode(), "oblique.toml")


@pytest.fixture(scope="module")
def joint_form_module():
    return import_generated(joint_form_robot(), "numpy")


def test_a_joint_form_robot_is_exported_with_its_origins_and_axes():
    text = urdf_from_robot(joint_form_robot())
    root = ET.fromstring(text)
    joints = {joint.get("name"): joint for joint in root.iter("joint")}
    assert [name for name in joints] == ["base_joint", "yaw", "pitch", "bracket", "slide",
                                         "tool_joint"]  # one joint per row: link_{i-1} -> link_i
    assert [(joints[name].find("parent").get("link"), joints[name].find("child").get("link"))
            for name in ("yaw", "bracket")] == [("link_0", "link_1"), ("link_2", "link_3")]
    axis = [float(value) for value in joints["pitch"].find("axis").get("xyz").split()]
    np.testing.assert_allclose(axis, [1 / 3, 2 / 3, 2 / 3], rtol=1e-15)
    assert joints["yaw"].find("axis").get("xyz") == "0.0 0.0 -1.0"
    # offsets folded into the origin: yaw turns -15 deg about z (its axis is -z), the slide
    # moves 20 mm along y
    yaw = [float(value) for value in joints["yaw"].find("origin").get("rpy").split()]
    np.testing.assert_allclose(yaw, [0, 0, -math.radians(15)], atol=1e-15)
    slide = [float(value) for value in joints["slide"].find("origin").get("xyz").split()]
    np.testing.assert_allclose(slide, [0, 0.015 + 0.020 * math.cos(math.radians(12.5)),
                                       0.020 * math.sin(math.radians(12.5))], atol=1e-15)
    bracket = joints["bracket"].find("origin")
    assert (bracket.get("xyz"), bracket.get("rpy")) == ("0.25 0.0 0.0",
                                                        f"0.0 {-math.pi / 4!r} 0.0")
    assert "link_i is frame i (joint form)" in text.split("-->", 1)[0]


@pytest.mark.exhaustive  # test_dynamics_oracles checks a joint-form robot against Pinocchio
def test_pinocchio_agrees_with_a_joint_form_robot(joint_form_module):
    assert_pinocchio_agrees(joint_form_robot(), joint_form_module)


UR5 = EXAMPLES / "ur_description" / "urdf" / "ur5_robot.urdf"


@pytest.mark.exhaustive
def test_export_urdf_of_a_urdf_robot_round_trips(tmp_path, capsys):
    """export-urdf of a URDF-loaded UR5, loaded back: the same forward, Jacobian and inverse
    dynamics (two more fixed rows, base_joint and tool_joint, frame for frame the same)."""
    target = tmp_path / "ur5_export.urdf"
    assert main(["export-urdf", str(UR5), "--tip", "tool0", "-o", str(target)]) == 0
    capsys.readouterr()
    robot, back = load_robot(UR5, tip="tool0"), load_robot(target)
    assert [joint.name for joint in back.joints] == [
        "base_joint", *(joint.name for joint in robot.joints), "tool_joint"]
    assert not back.notes  # every name and angle reads back as written
    first, second = import_generated(robot, "numpy"), import_generated(back, "numpy")
    rng = np.random.default_rng(5)
    for q in configurations(robot, 10, rng):
        qd, qdd = rng.uniform(-1, 1, (2, robot.dof))
        np.testing.assert_allclose(second.transforms(q)[1:-1], first.transforms(q), atol=1e-15)
        np.testing.assert_allclose(second.forward(q), first.forward(q), atol=1e-15)
        np.testing.assert_allclose(second.jacobian(q), first.jacobian(q), atol=1e-15)
        np.testing.assert_allclose(second.inverse_dynamics(q, qd, qdd),
                                   first.inverse_dynamics(q, qd, qdd), rtol=1e-12, atol=1e-12)


@pytest.mark.exhaustive
def test_a_joint_form_robot_round_trips_through_its_export(tmp_path, joint_form_module):
    """Offsets folded into origins, mm turned into metres: the same poses and Jacobian (the
    export's rows: base_joint, the robot's, tool_joint; derive applies the tool to its last)."""
    robot = joint_form_robot()
    back = parse_urdf(urdf_from_robot(robot).encode(), str(tmp_path / "oblique.urdf"))
    first, second = joint_form_module, import_generated(back, "numpy")
    metres = np.where([joint.type is JointType.PRISMATIC for joint in robot.moving_joints],
                      1e-3, 1.0)
    for q in configurations(robot, 10, np.random.default_rng(6)):
        expected, jacobian = in_metres(robot, first.transforms(q), first.jacobian(q))
        transforms = second.transforms(q * metres)
        np.testing.assert_allclose(transforms[1:-2], expected[:-1], atol=1e-12)
        np.testing.assert_allclose(transforms[-1], expected[-1], atol=1e-12)
        np.testing.assert_allclose(second.forward(q * metres), expected[-1], atol=1e-12)
        # the reloaded prismatic column is per metre, derive's per mm (in_metres: per metre)
        np.testing.assert_allclose(second.jacobian(q * metres), jacobian, atol=1e-12)


# -- visuals -------------------------------------------------------------------------------


def visual_segments(robot: Robot, q: np.ndarray) -> list[np.ndarray]:
    """Every link cylinder of the export as its two end points in the world (metres), placed
    by Pinocchio's forward kinematics of the same URDF at derive's ``q``."""
    from urdf_parser_py.urdf import URDF

    text = urdf_from_robot(robot)
    document, model = URDF.from_xml_string(text), pinocchio.buildModelFromXML(text)
    data = model.createData()
    pinocchio.framesForwardKinematics(model, data, pinocchio_configuration(model, robot, q))
    segments = []
    for link in document.links:
        for visual in link.visuals:
            if visual.material.name != "derive_link":
                continue
            pose = data.oMf[model.getFrameId(link.name)]
            local = pinocchio.SE3(pinocchio.rpy.rpyToMatrix(*visual.origin.rpy),
                                  np.array(visual.origin.xyz))
            world = pose * local
            half = world.rotation[:, 2] * visual.geometry.length / 2
            segments.append(np.stack([world.translation - half, world.translation + half]))
    return segments


@pytest.mark.parametrize("name", ["denso_hsr", "panda", pytest.param("joint_form", marks=pytest.mark.exhaustive)])
def test_visual_cylinders_run_along_the_arm_as_the_study_draws_it(name):
    """The cylinders join, in order, the points the study's animation draws: base, then per
    row the elbow (after d, then a) and the frame origin, then the tool point. Prismatic
    joints stay at 0: their travel is the joint's motion, not a link's length."""
    from derive.studies.study import chain_frames, link_points

    robot = joint_form_robot() if name == "joint_form" else load_robot(name)
    module = numpy_module(robot)
    metres = METRES[robot.length_unit]
    prismatic = [joint.type is JointType.PRISMATIC for joint in robot.moving_joints]
    for q in configurations(robot, 3, np.random.default_rng(9)):
        q = np.where(prismatic, 0.0, q)
        frames, tool = chain_frames(robot, module, q)
        points = np.concatenate([[np.zeros(3)], link_points(robot, frames), [tool]]) * metres
        expected = [pair for pair in zip(points[:-1], points[1:], strict=True)
                    if np.linalg.norm(pair[1] - pair[0]) > 1e-9]
        actual = visual_segments(robot, q)
        assert len(actual) == len(expected)
        for segment, (start, end) in zip(actual, expected, strict=True):
            np.testing.assert_allclose(segment, [start, end], rtol=0, atol=1e-9)


def test_every_moving_joint_has_a_marker_along_its_axis():
    root = ET.fromstring(urdf_from_robot(load_robot("puma560")))
    markers = [visual for visual in root.iter("visual")
               if visual.find("material").get("name") == "derive_joint"]
    assert len(markers) == 6
    assert {material.get("name") for material in root.findall("material")} == {
        "derive_link", "derive_joint"}
