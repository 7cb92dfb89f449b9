"""URDF input against descriptions nobody here wrote, and the joint form against the toolbox.

- Every serial arm of ``example-robot-data`` (and a hand-written URDF with odd axes, fixed
  joints in the middle, a side branch and names derive must rename) is loaded by derive and by
  Pinocchio from the same file, the chain's angles within 1e-6 rad of k·π/12 written as
  k·π/12 for Pinocchio (derive's documented snapping, redone here: ur5_gripper writes
  1.570796325, 1.8e-9 from π/2). Pinocchio's model keeps the chain's joints and locks every
  other one at 0 (``buildReducedModel``), which is how derive merges the side branches. At
  random configurations within the limits every frame (row i: the child link of the chain's
  joint i), the tip's Jacobian and ``rnea``/``crba``/``computeGeneralizedGravity`` agree with
  the generated NumPy module to 1e-9 (lengths in metres, torques relative to the largest).
- Snapping: angles within 1e-6 rad of k·π/12 are read as k·π/12 (the UR files write
  1.57079632679, 5e-12 from π/2, well inside 1e-9 of Pinocchio reading them as written).
- The toolbox's Jaco and Mico (``flip=True``: joint 1 turns about −z) written in the joint
  form match ``DHRobot.fkine_all`` at every DH frame and ``jacob0``.
- Hostile and malformed URDFs (``tests/data/bad_urdf/``, plus the large ones made here) are
  refused by ``derive show`` and ``derive generate`` with one line naming the file, exit 2,
  nothing written.
"""

from __future__ import annotations

import concurrent.futures
import importlib.metadata
import math
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from types import ModuleType

import numpy as np
import pinocchio as pin
import pytest

from derive.cli import main
from derive.output.render import render_robot
from derive.model.robot import JointType, Robot, load_robot, parse_robot
from tests.conftest import DATA

TOLERANCE = 1e-9
EXAMPLES = Path(importlib.metadata.distribution("example-robot-data").locate_file(
    "cmeel.prefix/share/example-robot-data/robots"))

# (id, file under EXAMPLES, base link, tip link); None: derive's default (root, only leaf).
SERIAL_ARMS = [
    ("ur3", "ur_description/urdf/ur3_robot.urdf", None, "tool0"),
    ("ur5", "ur_description/urdf/ur5_robot.urdf", None, "tool0"),
    ("ur10", "ur_description/urdf/ur10_robot.urdf", None, "tool0"),
    ("ur5_gripper", "ur_description/urdf/ur5_gripper.urdf", None, "tool0"),
    ("panda", "panda_description/urdf/panda.urdf", None, "panda_hand_tcp"),
    ("kinova", "kinova_description/robots/kinova.urdf", None, "j2s6s200_end_effector"),
    ("xarm7", "xarm_description/urdf/xarm7.urdf", None, None),
    ("z1", "z1_description/urdf/z1.urdf", None, None),
    ("so100", "so_arm_description/urdf/so100.urdf", None, None),
    ("talos_left_arm", "talos_data/robots/talos_left_arm.urdf", None, "arm_left_7_link"),
    ("talos_torso_to_right_arm", "talos_data/robots/talos_full_v2.urdf", "torso_2_link",
     "arm_right_7_link"),
    ("finger_edu", "finger_edu_description/robots/finger_edu.urdf", None, None),
    ("double_pendulum", "double_pendulum_description/urdf/double_pendulum.urdf", None, None),
    ("double_pendulum_continuous",
     "double_pendulum_description/urdf/double_pendulum_continuous.urdf", None, None),
    ("twodofs", "asr_twodof_description/urdf/TwoDofs.urdf", None, None),
]

# Odd axes (non-unit, negative, oblique), rpy that no multiple of π/12 is near, a prismatic
# joint, fixed joints inside the chain, a continuous joint, a massive side branch (merged
# into "fore"), and joint names derive renames: a keyword, a builtin, one of its own names.
HAND_WRITTEN = """<?xml version="1.0"?>
<robot name="odd arm">
  <link name="base"/>
  <link name="upper">
    <inertial><origin xyz="0.02 0.01 0.15" rpy="0.3 -0.2 0.1"/><mass value="2.5"/>
      <inertia ixx="0.03" ixy="0.001" ixz="-0.002" iyy="0.025" iyz="0.0005" izz="0.01"/></inertial>
  </link>
  <link name="bracket">
    <inertial><origin xyz="0 0.03 0"/><mass value="0.4"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.0012" iyz="0" izz="0.0009"/></inertial>
  </link>
  <link name="fore">
    <inertial><origin xyz="0.12 0 0" rpy="0 0.4 0"/><mass value="1.2"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.011" iyz="0" izz="0.011"/></inertial>
  </link>
  <link name="camera">
    <inertial><origin xyz="0.01 0 0.02"/><mass value="0.3"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0003"/></inertial>
  </link>
  <link name="slider">
    <inertial><origin xyz="0 0 -0.05"/><mass value="0.6"/>
      <inertia ixx="0.0015" ixy="0" ixz="0" iyy="0.0015" iyz="0" izz="0.0004"/></inertial>
  </link>
  <link name="hand">
    <inertial><origin xyz="0 0 0.04"/><mass value="0.5"/>
      <inertia ixx="0.0006" ixy="0.0001" ixz="0" iyy="0.0007" iyz="0" izz="0.0005"/></inertial>
  </link>
  <link name="tcp"/>
  <joint name="lambda" type="revolute">
    <parent link="base"/><child link="upper"/>
    <origin xyz="0.01 -0.02 0.3" rpy="0 0 0.3"/><axis xyz="0 0 -2"/>
    <limit lower="-2.5" upper="2.5" effort="80" velocity="2"/>
  </joint>
  <joint name="print" type="fixed">
    <parent link="upper"/><child link="bracket"/><origin xyz="0 0.05 0.35" rpy="-0.7 0 0"/>
  </joint>
  <joint name="elbow-pitch" type="revolute">
    <parent link="bracket"/><child link="fore"/>
    <origin xyz="0.04 0 0.02" rpy="0 0.25 0"/><axis xyz="1 2 2"/>
    <limit lower="-2" upper="2" effort="40" velocity="3"/>
  </joint>
  <joint name="camera_mount" type="fixed">
    <parent link="fore"/><child link="camera"/><origin xyz="0.1 0.03 0" rpy="0 0.9 0"/>
  </joint>
  <joint name="q" type="prismatic">
    <parent link="fore"/><child link="slider"/>
    <origin xyz="0.25 0 0" rpy="0.6 0 0"/><axis xyz="0.3 -0.4 0"/>
    <limit lower="-0.05" upper="0.12" effort="200" velocity="0.5"/>
  </joint>
  <joint name="wrist" type="continuous">
    <parent link="slider"/><child link="hand"/>
    <origin xyz="0 0.02 -0.1" rpy="0 0 1.1"/><axis xyz="0.6 0 -0.8"/>
  </joint>
  <joint name="tcp_joint" type="fixed">
    <parent link="hand"/><child link="tcp"/><origin xyz="0 0 0.08" rpy="0.2 0 0"/>
  </joint>
</robot>
"""


def hand_written(folder: Path) -> Path:
    path = folder / "odd_arm.urdf"
    path.write_text(HAND_WRITTEN)
    return path


def numpy_module(robot: Robot) -> ModuleType:
    """The robot's generated NumPy module, rendered in memory once."""
    files = render_robot(robot, targets=["numpy"]).files
    module = ModuleType("kinematics_numpy")
    exec(compile(files[f"{robot.name}/kinematics_numpy.py"], "kinematics_numpy", "exec"),
         module.__dict__)
    return module


def urdf_chain(path: Path, base: str | None, tip: str) -> list[ET.Element]:
    """The <joint> elements from base (default: the root) to tip, read with ElementTree."""
    joints = {joint.find("child").get("link"): joint for joint in ET.parse(path).getroot().findall("joint")}
    chain, link = [], tip
    while link in joints and link != base:
        chain.append(joints[link])
        link = joints[link].find("parent").get("link")
    return chain[::-1]


def only_leaf(path: Path) -> str:
    root = ET.parse(path).getroot()
    parents = {joint.find("parent").get("link") for joint in root.findall("joint")}
    (leaf,) = [link.get("name") for link in root.findall("link") if link.get("name") not in parents]
    return leaf


def with_exact_angles(path: Path, chain: list[ET.Element]) -> str:
    """The URDF's text with the chain's origin angles within 1e-6 rad of k·π/12 set to it."""
    root = ET.parse(path).getroot()
    names = {joint.get("name") for joint in chain}
    for joint in root.findall("joint"):
        origin = joint.find("origin")
        if joint.get("name") in names and origin is not None and origin.get("rpy"):
            angles = [float(value) for value in origin.get("rpy").split()]
            exact = [round(angle * 12 / math.pi) * math.pi / 12 for angle in angles]
            origin.set("rpy", " ".join(repr(b if abs(a - b) <= 1e-6 else a)
                                       for a, b in zip(angles, exact, strict=True)))
    return ET.tostring(root, encoding="unicode")


class PinocchioArm:
    """Pinocchio's model of a URDF's chain: the chain's joints, all others locked at 0.

    ``exact``: the chain's angles near k·π/12 as derive reads them (:func:`with_exact_angles`);
    else the file exactly as written."""

    def __init__(self, path: Path, base: str | None, tip: str, *, exact: bool = True) -> None:
        self.chain = urdf_chain(path, base, tip)
        text = with_exact_angles(path, self.chain) if exact else path.read_text()
        full = pin.buildModelFromXML(text)
        self.moving = [joint.get("name") for joint in self.chain if joint.get("type") != "fixed"]
        locked = [index for index in range(1, full.njoints) if full.names[index] not in self.moving]
        self.model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
        self.data = self.model.createData()
        body = pin.FrameType.BODY  # a joint may have a link's name
        self.frames = [self.model.getFrameId(joint.find("child").get("link"), body)
                       for joint in self.chain]
        pin.framesForwardKinematics(self.model, self.data, pin.neutral(self.model))
        base_link = self.chain[0].find("parent").get("link")
        self.base = np.array(self.data.oMf[self.model.getFrameId(base_link, body)].homogeneous)
        # derive's world is the base link, gravity -9.81 m/s² along its z
        self.model.gravity.linear = self.base[:3, :3] @ np.array([0, 0, -9.81])
        self.columns = [self.model.joints[self.model.getJointId(name)].idx_v for name in self.moving]

    def configuration(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's q: integrated from neutral (0), so continuous joints get (cos, sin)."""
        return pin.integrate(self.model, pin.neutral(self.model), self.tangent(q))

    def tangent(self, x: np.ndarray) -> np.ndarray:
        result = np.zeros(self.model.nv)
        result[self.columns] = x
        return result

    def transforms(self, q: np.ndarray) -> np.ndarray:
        """(N, 4, 4): each chain joint's child link in the base link's frame."""
        pin.framesForwardKinematics(self.model, self.data, self.configuration(q))
        inverse = np.linalg.inv(self.base)
        return np.array([inverse @ self.data.oMf[frame].homogeneous for frame in self.frames])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """(6, DOF): the tip's Jacobian, rows [v; ω], base-link axes, at the tip's origin."""
        full = pin.computeFrameJacobian(self.model, self.data, self.configuration(q),
                                        self.frames[-1], pin.LOCAL_WORLD_ALIGNED)[:, self.columns]
        rotation = self.base[:3, :3].T
        return np.vstack([rotation @ full[:3], rotation @ full[3:]])


# Two real URDFs by default; every arm, and the hand-written odd one (its oblique axes and
# unsnapped angles make a 20 s derivation), with -m exhaustive.
@pytest.fixture(scope="module", params=[
    arm if arm[0] in ("double_pendulum_continuous", "twodofs")
    else pytest.param(arm, marks=pytest.mark.exhaustive, id=arm[0])
    for arm in [*SERIAL_ARMS, ("hand_written", None, None, "tcp")]], ids=lambda arm: arm[0])
def arm(request, tmp_path_factory):
    """(robot, its NumPy module, Pinocchio's model) of one URDF, derived once per module."""
    name, relative, base, tip = request.param
    path = EXAMPLES / relative if relative else hand_written(tmp_path_factory.mktemp(name))
    robot = load_robot(path, base=base, tip=tip)
    return robot, numpy_module(robot), PinocchioArm(path, base, tip or only_leaf(path))


def configurations(robot: Robot, count: int, seed: int = 0) -> np.ndarray:
    """(count, DOF), uniform within the limits (±π for a joint without)."""
    bounds = np.array([joint.limits or (-math.pi, math.pi) for joint in robot.moving_joints])
    return np.random.default_rng(seed).uniform(bounds[:, 0], bounds[:, 1], (count, robot.dof))


def test_the_chain_and_its_names(arm):
    """One row per URDF joint of the chain, named as the URDF does unless a note says not."""
    robot, module, pinocchio = arm
    assert len(robot.joints) == len(pinocchio.chain)
    assert module.DOF == robot.dof == len(pinocchio.moving) == pinocchio.model.nv
    for joint, element in zip(robot.joints, pinocchio.chain, strict=True):
        name = element.get("name")
        if joint.name != name:
            assert any(note.startswith(f"joint {name!r} renamed {joint.name} (")
                       for note in robot.notes)
        assert (joint.type is JointType.FIXED) == (element.get("type") == "fixed")


def test_every_frame_and_the_jacobian_agree_with_pinocchio(arm):
    robot, module, pinocchio = arm
    for q in configurations(robot, 10):
        np.testing.assert_allclose(module.transforms(q), pinocchio.transforms(q), rtol=0,
                                   atol=TOLERANCE)
        np.testing.assert_allclose(module.jacobian(q), pinocchio.jacobian(q), rtol=0,
                                   atol=TOLERANCE)


def test_dynamics_agree_with_pinocchio(arm):
    """rnea, crba, gravity; derive's bodies (side branches merged) carry Pinocchio's mass."""
    robot, module, pinocchio = arm
    model, data = pinocchio.model, pinocchio.data
    first = next(i for i, joint in enumerate(robot.joints) if joint.is_moving)
    moved = [joint.body for joint in robot.joints[first:] if joint.body]  # rows before: fixed
    moving_mass = sum(inertia.mass for inertia in model.inertias[1:])  # [0]: fixed to the world
    assert sum(float(body.mass) for body in moved) == pytest.approx(moving_mass, rel=1e-12)
    rng = np.random.default_rng(1)
    for q in configurations(robot, 10, seed=2):
        qd, qdd = rng.uniform(-1, 1, (2, robot.dof))
        configuration = pinocchio.configuration(q)
        tau = pin.rnea(model, data, configuration, pinocchio.tangent(qd),
                       pinocchio.tangent(qdd))[pinocchio.columns]
        scale = max(1.0, float(np.abs(tau).max()))
        np.testing.assert_allclose(module.inverse_dynamics(q, qd, qdd), tau, rtol=0,
                                   atol=TOLERANCE * scale)
        upper = np.triu(pin.crba(model, data, configuration))
        mass = (upper + np.triu(upper, 1).T)[np.ix_(pinocchio.columns, pinocchio.columns)]
        np.testing.assert_allclose(module.mass_matrix(q), mass, rtol=0,
                                   atol=TOLERANCE * max(1.0, float(np.abs(mass).max())))
        gravity = pin.computeGeneralizedGravity(model, data, configuration)[pinocchio.columns]
        np.testing.assert_allclose(module.gravity(q), gravity, rtol=0, atol=TOLERANCE * scale)
        assert not np.any(module.friction(qd))  # URDF has no friction derive reads


def test_side_branches_and_renames_are_noted():
    panda = load_robot(EXAMPLES / "panda_description/urdf/panda.urdf", tip="panda_hand_tcp")
    assert "link 'panda_hand' carries the links off the chain below it, merged at their zero " \
           "position: panda_leftfinger, panda_rightfinger" in panda.notes
    ur5 = load_robot(EXAMPLES / "ur_description/urdf/ur5_robot.urdf", tip="tool0")
    assert "joint 'wrist_3_link-tool0_fixed_joint' renamed wrist_3_link_tool0_fixed_joint " \
           "(not an ASCII identifier)" in ur5.notes
    assert "joint 'shoulder_lift_joint': origin: angle 1.57079632679 snapped to pi/2" in ur5.notes


MIMIC_ON_FIXED = """<robot name="talos_like">
  <link name="base"/><link name="upper"/><link name="tool">
    <inertial><mass value="0.5"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/>
    </inertial></link>
  <joint name="shoulder" type="continuous"><parent link="base"/><child link="upper"/>
    <axis xyz="0 0 1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="upper"/><child link="tool"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/><mimic joint="shoulder" multiplier="1"/></joint>
</robot>
"""


def test_a_mimic_on_a_fixed_joint_is_ignored_with_a_note(tmp_path, capsys):
    path = tmp_path / "talos_like.urdf"
    path.write_text(MIMIC_ON_FIXED)
    robot = load_robot(path)
    assert [joint.type for joint in robot.joints] == [JointType.REVOLUTE, JointType.FIXED]
    assert "joint 'tool_joint': a fixed joint, so its <mimic> of joint 'shoulder' is ignored" \
        in robot.notes
    assert main(["show", str(path)]) == 0
    assert "Note: joint 'tool_joint': a fixed joint, so its <mimic>" in capsys.readouterr().out


def test_show_names_the_link_of_each_mass(tmp_path, capsys):
    path = tmp_path / "talos_like.urdf"
    path.write_text(MIMIC_ON_FIXED)
    assert [joint.link for joint in load_robot(path).joints] == ["upper", "tool"]
    assert main(["show", str(path)]) == 0
    assert "Dynamics: masses [kg] tool (child of joint tool_joint) 0.5;" in capsys.readouterr().out
    assert main(["show", "denso_hsr"]) == 0
    assert "Dynamics: masses [kg] body 1 (phi) 4, body 2 (theta) 3, body 3 (d1) 0.5, " \
        "body 4 (psi) 0.2;" in capsys.readouterr().out


def test_names_derive_cannot_use_are_renamed(tmp_path):
    robot = load_robot(hand_written(tmp_path), tip="tcp")
    assert [joint.name for joint in robot.joints] == [
        "lambda_", "print_", "elbow_pitch", "q_", "wrist", "tcp_joint"]
    assert {"joint 'lambda' renamed lambda_ (a Python keyword)",
            "joint 'print' renamed print_ (a Python builtin)",
            "joint 'q' renamed q_ (a name derive's generated code uses)",
            "joint 'elbow-pitch' renamed elbow_pitch (not an ASCII identifier)"} <= set(robot.notes)
    assert "joint 3 (elbow_pitch): axis [1.0, 2.0, 2.0] normalised to unit length" in robot.notes


def test_names_that_collide_once_renamed_get_a_number(tmp_path):
    joints = "".join(
        f'<link name="l{i}"/><joint name="{name}" type="continuous"><parent link="l{i - 1}"/>'
        f'<child link="l{i}"/></joint>'
        for i, name in enumerate(["a-b", "a_b", "a.b", "x" * 40, "x" * 40 + "y"], start=1))
    path = tmp_path / "names.urdf"
    path.write_text(f'<robot name="names"><link name="l0"/>{joints}</robot>')
    names = [joint.name for joint in load_robot(path).joints]
    assert names == ["a_b", "a_b_2", "a_b_3", "x" * 32, "x" * 30 + "_2"]


# -- snapping ---------------------------------------------------------------------------------

ROUGH = """<robot name="rough">
  <link name="base"/><link name="one"/><link name="two"/><link name="three"/>
  <joint name="first" type="continuous"><parent link="base"/><child link="one"/>
    <origin xyz="0 0 0.2" rpy="{quarter} 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="second" type="continuous"><parent link="one"/><child link="two"/>
    <origin xyz="0.3 0 0" rpy="0 {half} {sixth}"/><axis xyz="0 0 1"/></joint>
  <joint name="third" type="continuous"><parent link="two"/><child link="three"/>
    <origin xyz="0.25 0.1 0" rpy="0 0 0.7"/><axis xyz="0 1 0"/></joint>
</robot>
"""


def test_angles_near_multiples_of_pi_over_12_are_snapped(tmp_path):
    """1.5707963 is read as π/2 (noted): derive's frames are Pinocchio's of the file with the
    exact angles, and differ from the file as written by about the snap (2.7e-8 rad)."""
    written = tmp_path / "rough.urdf"
    written.write_text(ROUGH.format(quarter="1.5707963", half="-3.1415927", sixth="0.5235988"))
    exact = tmp_path / "exact.urdf"
    exact.write_text(ROUGH.format(quarter=repr(math.pi / 2), half=repr(-math.pi),
                                  sixth=repr(math.pi / 6)))
    robot = load_robot(written)
    assert [tuple(str(value) for value in joint.origin.rpy) for joint in robot.joints] == [
        ("pi/2", "0", "0"), ("0", "-pi", "pi/6"), ("0", "0", "7/10")]
    assert "joint 'first': origin: angle 1.5707963 snapped to pi/2" in robot.notes
    assert not load_robot(exact).notes  # the doubles of π/2, π, π/6 are exact already
    module = numpy_module(robot)
    as_exact = PinocchioArm(exact, None, "three", exact=False)
    as_written = PinocchioArm(written, None, "three", exact=False)
    for q in configurations(robot, 5):
        np.testing.assert_allclose(module.transforms(q), as_exact.transforms(q), atol=1e-14)
        difference = np.abs(module.transforms(q) - as_written.transforms(q)).max()
        assert 1e-9 < difference < 1e-6


# -- the toolbox's Jaco and Mico: a flipped joint in the joint form ---------------------------


def degrees(angle: float) -> int:
    """A whole number of degrees, exactly (the toolbox's angles all are)."""
    value = round(math.degrees(angle))
    assert abs(angle - math.radians(value)) < 1e-12, angle
    return value


def joint_form_text(model) -> str:
    """A toolbox ``DHRobot`` (standard DH, revolute) as a joint-form robot file.

    Standard DH: A_i = Rz(θ_i) · Tz(d_i) Tx(a_i) Rx(α_i), θ_i = s_i q_i + o_i, with s_i = −1
    for a flipped joint (the toolbox's ``flip``) and o_i its offset. In the joint form the
    motion comes after the origin, so each DH row becomes two rows:

    - ``q<i>``: revolute, origin identity, axis s_i·z, offset s_i·o_i, since the motion about
      s_i·z by q + s_i·o_i is Rz(s_i q + o_i) = Rz(θ_i);
    - ``q<i>_dh``: fixed, origin Trans(a_i, 0, d_i)·Rx(α_i) (xyz = [a, 0, d], rpy = [α, 0, 0]),
      which is Tz(d_i) Tx(a_i) Rx(α_i).

    So the frame of row 2i is DH frame i (``fkine_all`` frame i) and that of row 2i−1 is DH
    frame i−1 turned by θ_i.
    """
    rows = []
    for i, link in enumerate(model.links, start=1):
        sign = -1 if link.isflip else 1
        rows.append(f'[[joints]]\nname = "q{i}"\ntype = "revolute"\n'
                    f'axis = [0, 0, {sign}]\noffset = {degrees(sign * link.offset)}\n')
        rows.append(f'[[joints]]\nname = "q{i}_dh"\ntype = "fixed"\n'
                    f'origin = {{ xyz = [{link.a!r}, 0, {link.d!r}], '
                    f'rpy = [{degrees(link.alpha)}, 0, 0] }}\n')
    return (f'name = "{model.name.lower()}"\nconvention = "joints"\nangle_unit = "deg"\n'
            'length_unit = "m"\n' + "".join(rows))


@pytest.mark.parametrize("name", [pytest.param(name, marks=pytest.mark.exhaustive) for name in ("Jaco", "Mico")])
def test_flipped_axes_match_the_toolbox(name):
    import roboticstoolbox as rtb

    model = getattr(rtb.models.DH, name)()
    assert [link.isflip for link in model.links] == [True] + [False] * 5
    robot = parse_robot(joint_form_text(model).encode(), f"{name.lower()}.toml")
    assert robot.joints[0].axis == (0, 0, -1)
    module = numpy_module(robot)
    for q in configurations(robot, 20):
        frames = model.fkine_all(q).A  # DH frames 0 … 6
        transforms = module.transforms(q)
        np.testing.assert_allclose(transforms[1::2], frames[1:], rtol=0, atol=TOLERANCE)
        thetas = [(-value if link.isflip else value) + link.offset
                  for value, link in zip(q, model.links, strict=True)]
        turned = [frame @ np.block([[rz(theta), np.zeros((3, 1))], [np.zeros(3), 1]])
                  for frame, theta in zip(frames[:-1], thetas, strict=True)]
        np.testing.assert_allclose(transforms[0::2], turned, rtol=0, atol=TOLERANCE)
        np.testing.assert_allclose(module.jacobian(q), model.jacob0(q), rtol=0, atol=TOLERANCE)


def rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


# -- hostile and malformed URDFs --------------------------------------------------------------

BAD = sorted((DATA / "bad_urdf").glob("*.urdf"))
ARM = """<link name="base"/><link name="upper"/>
<joint name="shoulder" type="continuous"><parent link="base"/><child link="upper"/></joint>"""
# Made here rather than stored: (file text, expected fragment).
LARGE = {
    "oversize": ('<robot name="big">' + ARM + "<!--" + "x" * (1 << 20) + "--></robot>",
                 "expected a robot file of at most 1048576 bytes"),
    "too_many_elements": ('<robot name="many">' + ARM + "<a/>" * 100_001 + "</robot>",
                          "expected at most 64 levels and 100000 elements of XML"),
    "deeper_than_the_parser": ('<robot name="deep">' + "<a>" * 50_000 + "</a>" * 50_000 + ARM
                               + "</robot>", "expected at most 64 levels"),
    "too_many_joints": ('<robot name="long"><link name="l0"/>' + "".join(
        f'<link name="l{i}"/><joint name="j{i}" type="continuous"><parent link="l{i - 1}"/>'
        f'<child link="l{i}"/></joint>' for i in range(1, 66)) + "</robot>", "at most 64"),
}


def expectation(path: Path) -> tuple[str, list[str]]:
    """The corpus file's expected message fragment and command-line options.

    Line 1 is ``<!-- expect: FRAGMENT -->``; an optional line 2 ``<!-- args: base X tip Y -->``
    gives --base/--tip (XML comments cannot hold "--")."""
    lines = path.read_bytes().decode("utf-8", "replace").splitlines()
    assert lines[0].startswith("<!-- expect: ") and lines[0].endswith(" -->"), path.name
    fragment = lines[0].removeprefix("<!-- expect: ").removesuffix(" -->")
    words = lines[1].removeprefix("<!-- args: ").removesuffix(" -->").split() \
        if lines[1].startswith("<!-- args: ") else []
    options = [f"--{word}" if position % 2 == 0 else word for position, word in enumerate(words)]
    return fragment, options


def assert_refused(path: Path, fragment: str, options: list[str], tmp_path: Path, capsys) -> None:
    """show and generate: exit 2, one line on stderr naming the file, nothing written."""
    out = tmp_path / "out"
    for command in (["show", str(path), *options],
                    ["generate", str(path), *options, "--out", str(out)]):
        assert main(command) == 2, command
        captured = capsys.readouterr()
        lines = captured.err.strip().splitlines()
        assert len(lines) == 1, captured.err
        assert lines[0].startswith(f"derive: error: {path}: "), lines[0]
        assert fragment in lines[0], lines[0]
        assert captured.out == ""
    assert not out.exists()


def test_the_corpus_covers_the_hostile_cases():
    stems = {path.stem for path in BAD}
    assert {"billion_laughs", "external_entity", "doctype", "deep_nesting", "nan_origin",
            "nan_mass", "floating_joint", "planar_joint", "mimic_joint", "two_roots",
            "branching", "tip_not_a_link", "not_well_formed", "no_robot_element",
            "inertia_triangle", "inertia_not_positive", "negative_mass", "cycle"} <= stems


@pytest.mark.parametrize("path", BAD, ids=lambda path: path.stem)
def test_a_bad_urdf_is_refused_with_one_line(path, tmp_path, capsys):
    fragment, options = expectation(path)
    assert_refused(path, fragment, options, tmp_path / "work", capsys)


@pytest.mark.parametrize("name", LARGE)
def test_a_large_urdf_is_refused_with_one_line(name, tmp_path, capsys):
    text, fragment = LARGE[name]
    path = tmp_path / f"{name}.urdf"
    path.write_text(text)
    assert_refused(path, fragment, [], tmp_path / "work", capsys)


@pytest.mark.exhaustive  # subprocesses; the same refusals in-process are tested above
def test_the_command_line_refuses_hostile_xml_without_a_traceback(tmp_path):
    paths = [DATA / "bad_urdf" / f"{stem}.urdf"
             for stem in ("billion_laughs", "external_entity", "deep_nesting", "not_well_formed")]

    def run(path: Path) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "derive", "show", str(path)], check=False,
                              cwd=tmp_path, capture_output=True, text=True, timeout=120)

    with concurrent.futures.ThreadPoolExecutor(len(paths)) as pool:
        results = list(pool.map(run, paths))
    for path, result in zip(paths, results, strict=True):
        lines = result.stderr.strip().splitlines()
        assert result.returncode == 2 and len(lines) == 1, result.stderr
        assert lines[0].startswith(f"derive: error: {path}: ") and expectation(path)[0] in lines[0]
        assert result.stdout == "" and "Traceback" not in result.stderr
    assert list(tmp_path.iterdir()) == []


def test_the_corpus_covers_names_limits_and_numbers():
    stems = {path.stem for path in BAD}
    assert {"control_character_link", "control_character_joint", "control_character_robot",
            "line_separator_link", "parse_error_control_characters", "limit_nan",
            "limit_reversed", "limit_negative_velocity", "limit_negative_effort",
            "python_number_underscore"} <= stems


@pytest.mark.parametrize("options, fragment", [
    (["--base", ""], "--base '': expected a link name (not empty, without control characters)"),
    (["--tip", ""], "--tip '': expected a link name"),
    (["--tip", "upper\n__import__('os')"], "--tip \"upper\\n__import__('os')\": expected a link name"),
    (["--base", "base\u2028"], "--base 'base\\u2028': expected a link name"),
], ids=["empty_base", "empty_tip", "newline_tip", "line_separator_base"])
def test_a_base_or_tip_that_is_empty_or_has_control_characters_is_refused(options, fragment,
                                                                         tmp_path, capsys):
    path = tmp_path / "arm.urdf"
    path.write_text(f'<robot name="arm">{ARM}</robot>')
    assert_refused(path, fragment, options, tmp_path / "work", capsys)


def test_long_names_are_cut_in_messages(tmp_path, capsys):
    """Thirteen roots of 10 kB names and a 10 kB --tip: one short line each, not 112 kB."""
    names = [f"link{index}_" + "x" * 10_000 for index in range(13)]
    roots = tmp_path / "roots.urdf"
    roots.write_text('<robot name="arm">' + "".join(f'<link name="{name}"/>' for name in names)
                     + "</robot>")
    assert_refused(roots, "expected one root link, found link0_xxx", [], tmp_path / "work", capsys)
    arm = tmp_path / "arm.urdf"
    arm.write_text(f'<robot name="arm">{ARM}</robot>')
    assert_refused(arm, "is not a link of the URDF", ["--tip", "y" * 10_000], tmp_path / "work",
                   capsys)
    for path, options in ((roots, []), (arm, ["--tip", "y" * 10_000])):
        assert main(["show", str(path), *options]) == 2
        assert len(capsys.readouterr().err) < 1_500


def test_limits_equal_or_zero_stay_unlimited(tmp_path):
    """URDF's defaults (lower = upper = 0, velocity or effort 0) mean no limit, as before."""
    path = tmp_path / "arm.urdf"
    path.write_text('<robot name="arm"><link name="base"/><link name="upper"/>'
                    '<joint name="shoulder" type="revolute"><parent link="base"/>'
                    '<child link="upper"/><limit effort="0" velocity="1.5"/></joint></robot>')
    joint = load_robot(path).joints[0]
    assert (joint.limits, joint.velocity_limit, joint.effort_limit) == (None, 1.5, None)
