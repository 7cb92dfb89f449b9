"""The dynamics oracles themselves, before they judge derive: roboticstoolbox-python's
``DHRobot`` (``rne``, ``inertia``, ``coriolis``, ``gravload``, ``friction``, ``accel``) and
Pinocchio on the URDF export (``rnea``, ``crba``, ``computeCoriolisMatrix``,
``computeGeneralizedGravity``, ``aba``, with ``model.armature``) agree with each other on
test robots that exercise every feature of the robot file, each satisfies the identities of
rigid-body dynamics on its own, and both reproduce closed forms worked out by hand."""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from derive.check.oracles import (
    PinocchioOracle,
    ToolboxDynamics,
    pinocchio_dynamics,
    si_scale,
    toolbox_dynamics,
)
from derive.output.render import import_generated
from derive.model.robot import Convention, JointType, Robot, load_robot, parse_robot
from derive.check.verify import arm_size, random_configurations
from tests.conftest import DATA

ROBOTS = sorted((DATA / "robots").glob("dyn_*.toml"))
# The toolbox's DHRobot needs a DH table; the joint-form robots are Pinocchio's alone.
DH_ROBOTS = [path for path in ROBOTS if load_robot(path).convention.is_dh]
RTOL = 1e-9
FD_STEP = 1e-6
FD_RTOL = 1e-6
SAMPLES = 6
FACTORIES = {"toolbox": toolbox_dynamics, "pinocchio": pinocchio_dynamics}


def states(robot: Robot, count: int = SAMPLES, seed: int = 7):
    """(q, q̇, q̈) rows in the file's units: q within limits, rates of moderate size in SI
    (±1 rad/s, ±2 rad/s²; ±0.5 m/s, ±1 m/s² for prismatic joints)."""
    rng = np.random.default_rng(seed)
    scale = si_scale(robot)
    prismatic = np.array([joint.type is JointType.PRISMATIC for joint in robot.moving_joints])
    q = random_configurations(robot, count, rng)
    qd = rng.uniform(-1, 1, q.shape) * np.where(prismatic, 0.5, 1.0) / scale
    qdd = rng.uniform(-1, 1, q.shape) * np.where(prismatic, 1.0, 2.0) / scale
    return list(zip(q, qd, qdd, strict=True))


_CACHE: dict[tuple[str, str], ToolboxDynamics | PinocchioOracle] = {}


def oracle(kind: str, path: Path):
    key = (kind, str(path))
    if key not in _CACHE:
        _CACHE[key] = FACTORIES[kind](load_robot(path))
    return _CACHE[key]


def assert_close(actual, expected, rtol: float = RTOL) -> None:
    """Agreement relative to the largest entry of ``expected`` (its scale at this state)."""
    expected = np.asarray(expected)
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rtol * np.abs(expected).max())


# Axes off every coordinate axis (a prismatic one too), origins turned, full inertia tensors:
# a small joint-form arm with the general case, for the default run (3-4-5 axes and quarter
# turns keep its closed forms short; odd angles are dyn_joint_form_mm's, with -m exhaustive).
TILTED = """name = "tilted"
convention = "joints"
angle_unit = "deg"
length_unit = "m"

[[joints]]
name = "yaw"
type = "revolute"
origin = { xyz = [0, 0, 0.3], rpy = [0, 0, 0] }
axis = [0, 0.6, 0.8]
mass = 2.0
com = [0.05, 0, 0.1]
inertia = { xx = 0.02, yy = 0.018, zz = 0.01, xy = 0.001, xz = -0.002 }

[[joints]]
name = "pitch"
type = "revolute"
origin = { xyz = [0.25, 0, 0.05], rpy = [90, 0, 0] }
axis = [0.8, 0, 0.6]
mass = 1.0
com = [0.1, 0.01, 0]
inertia = { xx = 0.002, yy = 0.01, zz = 0.01, yz = 0.0005 }

[[joints]]
name = "slide"
type = "prismatic"
origin = { xyz = [0.3, 0, 0], rpy = [0, 90, 0] }
axis = [0.6, 0, -0.8]
limits = [0, 0.2]
mass = 0.5
com = [0, 0, -0.05]
inertia = { xx = 0.001, yy = 0.001, zz = 0.0002 }
"""


def assert_matches_pinocchio(pinocchio: PinocchioOracle, module: ModuleType) -> None:
    """τ, M, C, g and q̈ of the robot's generated NumPy module against Pinocchio's."""
    for q, qd, qdd in states(pinocchio.robot):
        tau = pinocchio.inverse_dynamics(q, qd, qdd)
        assert_close(module.inverse_dynamics(q, qd, qdd), tau)
        assert_close(module.mass_matrix(q), pinocchio.mass_matrix(q))
        assert_close(module.coriolis(q, qd), pinocchio.coriolis(q, qd))
        assert_close(module.gravity(q), pinocchio.gravity(q))
        assert_close(module.forward_dynamics(q, qd, tau), pinocchio.forward_dynamics(q, qd, tau))


def test_tilted_axes_match_pinocchio(tmp_path):
    """The general joint form (no DH table, so no toolbox): frames, Jacobian and dynamics."""
    from tests.test_urdf import assert_pinocchio_agrees

    path = tmp_path / "tilted.toml"
    path.write_text(TILTED)
    robot = load_robot(path)
    module = import_generated(robot, "numpy")
    assert_pinocchio_agrees(robot, module)
    assert_matches_pinocchio(pinocchio_dynamics(robot), module)


@pytest.mark.exhaustive
def test_the_generated_joint_form_dynamics_match_pinocchio():
    """The joint-form test robot (mm, a rotated base, a flipped axis, a fixed flange with a
    body, drives, a payload) against Pinocchio on its URDF."""
    (path,) = [path for path in ROBOTS if path not in DH_ROBOTS]
    pinocchio = oracle("pinocchio", path)
    assert_matches_pinocchio(pinocchio, import_generated(pinocchio.robot, "numpy"))


def test_the_test_robots_cover_every_feature():
    robots = [load_robot(path) for path in ROBOTS]
    assert {robot.convention for robot in robots} == set(Convention)
    assert any(robot.length_unit == "mm" and any(joint.type is JointType.PRISMATIC
                                                 for joint in robot.joints) for robot in robots)
    assert any(robot.base is not None and any(value != 0 for value in robot.base.rpy)
               for robot in robots)
    assert any(joint.type is JointType.FIXED and joint.body is not None
               for robot in robots for joint in robot.joints)
    assert any(robot.joints[-1].type is JointType.FIXED and robot.payload is not None
               for robot in robots)
    assert any(robot.payload is not None and robot.tool is not None
               and any(value != 0 for value in robot.tool.rpy) for robot in robots)
    drives = [joint.drive for robot in robots for joint in robot.joints]
    assert any(drive.motor_inertia != 0 and drive.viscous_friction != 0
               and drive.coulomb_friction[0] != -drive.coulomb_friction[1] for drive in drives)
    assert any(float(drive.gear_ratio) < 0 for drive in drives)
    assert any(robot.gravity[:2] != (0, 0) for robot in robots)
    assert any(robot.parameters and any(not joint.body.mass.is_number for joint in robot.joints
                                        if joint.body is not None) for robot in robots)


@pytest.mark.parametrize("path", DH_ROBOTS, ids=lambda path: path.stem)
def test_toolbox_and_pinocchio_agree(path):
    toolbox, pinocchio = oracle("toolbox", path), oracle("pinocchio", path)
    for q, qd, qdd in states(toolbox.robot):
        tau = pinocchio.inverse_dynamics(q, qd, qdd)
        assert_close(toolbox.inverse_dynamics(q, qd, qdd), tau)
        assert_close(toolbox.mass_matrix(q), pinocchio.mass_matrix(q))
        assert_close(toolbox.coriolis(q, qd), pinocchio.coriolis(q, qd))
        assert_close(toolbox.gravity(q), pinocchio.gravity(q))
        assert_close(toolbox.friction(qd), pinocchio.friction(qd))
        assert_close(toolbox.forward_dynamics(q, qd, tau), pinocchio.forward_dynamics(q, qd, tau))


@pytest.mark.parametrize(("kind", "path"), [
    (kind, path) for path in ROBOTS for kind in FACTORIES if kind == "pinocchio" or path in DH_ROBOTS
], ids=lambda value: getattr(value, "stem", value))
def test_identities_of_each_oracle(kind, path):
    """M symmetric positive definite and ∂τ/∂q̈; C q̇ + g = τ(q, q̇, 0) − friction(q̇);
    forward dynamics inverts inverse dynamics; Ṁ − 2C skew-symmetric."""
    dynamics = oracle(kind, path)
    robot = dynamics.robot
    scale, dof, size = si_scale(robot), robot.dof, arm_size(robot)
    for q, qd, qdd in states(robot):
        mass = dynamics.mass_matrix(q)
        assert_close(mass, mass.T)
        assert np.linalg.eigvalsh((mass + mass.T) / 2).min() > 0
        tau = dynamics.inverse_dynamics(q, qd, qdd)
        columns = np.stack([dynamics.inverse_dynamics(q, qd, qdd + np.eye(dof)[k] / scale[k])
                            - tau for k in range(dof)], axis=1)
        assert_close(columns, mass, rtol=1e-7)  # a unit SI step: rounding of τ's size
        at_rest = dynamics.inverse_dynamics(q, qd, np.zeros(dof))
        assert_close(dynamics.coriolis(q, qd) @ (qd * scale) + dynamics.gravity(q),
                     at_rest - dynamics.friction(qd))
        assert_close(mass @ (qdd * scale) + at_rest, tau)
        assert_close(dynamics.forward_dynamics(q, qd, tau) * scale, qdd * scale)
        step = FD_STEP / max(np.abs(qd * np.where(scale == 1.0, 1.0, 1.0 / size)).max(), 1e-300)
        ahead, behind = dynamics.mass_matrix(q + step * qd), dynamics.mass_matrix(q - step * qd)
        rate = (ahead - behind) / (2 * step)
        coriolis = dynamics.coriolis(q, qd)
        skew = rate - 2 * coriolis
        np.testing.assert_allclose(skew + skew.T, 0, rtol=0,
                                   atol=FD_RTOL * np.abs(coriolis).max())


@pytest.mark.parametrize("kind", FACTORIES)
def test_scara_closed_forms(kind):
    """The mm SCARA: every revolute axis is vertical and the prismatic joint moves down, so
    g = (0, 0, −9.81·m, 0) with m the mass it carries (0.9 + 0.4 + the 0.6 payload), and
    its row of M is (0, 0, m + G²·Jm, 0); 1000 mm/s² there takes m + G²·Jm newtons."""
    dynamics = oracle(kind, DATA / "robots" / "dyn_scara_mm.toml")
    carried, armature = 0.9 + 0.4 + 0.6, 400**2 * 1.1e-5
    for q, qd, _ in states(dynamics.robot):
        np.testing.assert_allclose(dynamics.gravity(q), [0, 0, -9.81 * carried, 0],
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(dynamics.mass_matrix(q)[2], [0, 0, carried + armature, 0],
                                   rtol=1e-14, atol=1e-14)
        push = dynamics.inverse_dynamics(q, np.zeros(4), [0, 0, 1000, 0])
        assert push[2] == pytest.approx(carried + armature - 9.81 * carried, rel=1e-13)
        accel = dynamics.forward_dynamics(q, np.zeros(4), push)
        np.testing.assert_allclose(accel, [0, 0, 1000, 0], rtol=0, atol=1e-9)
    # friction: G²·B·q̇ + |G|·Tc± (joint 1: G = 80, B = 2.1e-5, Tc = [0.012, -0.015];
    # joint 2: G = -50, B = 1.5e-5, Tc = [0.008, -0.006]), zero at rest
    friction = dynamics.friction([0.5, -0.25, 0, 0])
    np.testing.assert_allclose(friction[:2], [80**2 * 2.1e-5 * 0.5 + 80 * 0.012,
                                              -50**2 * 1.5e-5 * 0.25 - 50 * 0.006], rtol=1e-14)
    assert friction[2:].tolist() == [0, 0]
    assert dynamics.friction(np.zeros(4)).tolist() == [0, 0, 0, 0]
    # a prismatic rate in mm/s: 100 mm/s is 0.1 m/s at the motor side's G²·B, |G|·Tc+
    assert dynamics.friction([0, 0, 100, 0])[2] == pytest.approx(
        400**2 * 3e-6 * 0.1 + 400 * 0.004, rel=1e-14)


def without_base(path: Path) -> tuple[Robot, Robot]:
    """The robot of ``path`` and the same robot without its [base] rotation, gravity rotated
    into frame 0 instead (Rᵀ g): the two have the same joint-space dynamics."""
    text = path.read_text()
    robot = parse_robot(text.encode(), str(path))
    roll, pitch, yaw = (float(value) for value in robot.base.rpy)
    rotation = rz(yaw) @ ry(pitch) @ rx(roll)
    gravity = rotation.T @ np.array([float(value) for value in robot.gravity])
    line = "gravity = [" + ", ".join(repr(float(value)) for value in gravity) + "]"
    text = re.sub(r"(?ms)^\[base\]\n.*?\n\n", "", text)
    text = re.sub(r"(?m)^gravity = .*$", line, text)
    if "[dynamics]" not in text:
        text += "\n[dynamics]\n" + line + "\n"
    moved = parse_robot(text.encode(), str(path))
    assert moved.base is None and "base" in tomllib.loads(path.read_text())
    return robot, moved


def rx(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@pytest.mark.parametrize("kind", FACTORIES)
@pytest.mark.parametrize("name", ["dyn_craig_base", "dyn_fixed_rows", "dyn_modified_mm"])
def test_a_base_rotation_only_rotates_gravity(kind, name):
    robot, moved = without_base(DATA / "robots" / f"{name}.toml")
    mounted, level = FACTORIES[kind](robot), FACTORIES[kind](moved)
    for q, qd, qdd in states(robot):
        assert_close(mounted.inverse_dynamics(q, qd, qdd), level.inverse_dynamics(q, qd, qdd))
        assert_close(mounted.gravity(q), level.gravity(q))


UNITS = """
name = "units"
length_unit = "{unit}"
[tool]
xyz = [{tx}, 0, {tz}]
mass = 0.5
com = [{cx}, 0, {cz}]
inertia = {{ xx = {i1}, yy = {i2}, zz = {i3}, xy = {i4} }}
[[joints]]
name = "turn"
type = "revolute"
d = {d1}
a = {a1}
alpha = 90
mass = 2.0
com = [{cx}, {cz}, 0]
inertia = {{ xx = {i2}, yy = {i1}, zz = {i3}, xz = {i4} }}
motor_inertia = 1e-4
gear_ratio = 50
[[joints]]
name = "slide"
type = "prismatic"
theta = 90
a = {a2}
alpha = -90
offset = {d1}
limits = [0, {a1}]
mass = 1.0
com = [0, {cx}, {cz}]
inertia = {{ xx = {i1}, yy = {i3}, zz = {i2}, yz = {i4} }}
motor_inertia = 2e-5
gear_ratio = 300
viscous_friction = 1e-5
coulomb_friction = [0.01, -0.02]
"""


def units_robot(unit: str) -> Robot:
    """The same arm written in ``unit``: lengths in m × per, inertias in kg·m² × per²."""
    per = {"m": 1, "mm": 1000}[unit]
    lengths = dict(tx=0.02, tz=0.1, cx=-0.05, cz=0.03, d1=0.3, a1=0.25, a2=0.04)
    inertias = dict(i1=0.02, i2=0.015, i3=0.012, i4=0.001)
    values = {key: value * per for key, value in lengths.items()}
    values |= {key: value * per**2 for key, value in inertias.items()}
    return parse_robot(UNITS.format(unit=unit, **values).encode(), f"units_{unit}.toml")


@pytest.mark.parametrize("kind", FACTORIES)
def test_units_do_not_change_the_dynamics(kind):
    """The same arm in mm and in m has the same τ, M, C, g, friction and forward dynamics;
    only the prismatic joint's q, q̇, q̈ scale with the unit."""
    millimetres, metres = (FACTORIES[kind](units_robot(unit)) for unit in ("mm", "m"))
    unit = np.array([1, 1e-3])
    for q, qd, qdd in states(millimetres.robot):
        tau = millimetres.inverse_dynamics(q, qd, qdd)
        assert_close(metres.inverse_dynamics(q * unit, qd * unit, qdd * unit), tau)
        assert_close(metres.mass_matrix(q * unit), millimetres.mass_matrix(q))
        assert_close(metres.coriolis(q * unit, qd * unit), millimetres.coriolis(q, qd))
        assert_close(metres.gravity(q * unit), millimetres.gravity(q))
        assert_close(metres.friction(qd * unit), millimetres.friction(qd))
        assert_close(metres.forward_dynamics(q * unit, qd * unit, tau),
                     millimetres.forward_dynamics(q, qd, tau) * unit)


PRISMATIC_FIRST = """
name = "gantry"
convention = "{convention}"
length_unit = "m"
[base]
rpy = [10, 20, 30]
[[joints]]
name = "lift"
type = "prismatic"
theta = 30
a = 0.2
alpha = 50
offset = 0.1
mass = 2.0
com = [0.05, -0.03, 0.1]
inertia = {{ xx = 0.03, yy = 0.02, zz = 0.025, xy = 0.002 }}
motor_inertia = 1e-4
gear_ratio = 200
coulomb_friction = [0.01, -0.02]
[[joints]]
name = "turn"
type = "revolute"
d = 0.1
a = 0.3
alpha = -40
mass = 1.0
com = [-0.1, 0.02, 0]
inertia = {{ xx = 0.01, yy = 0.02, zz = 0.015, xz = 0.001 }}
"""


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_a_prismatic_first_joint(convention):
    """The toolbox's C ``rne`` is wrong for these robots; the oracle's ``rne_python`` (also
    in the copy ``coriolis`` makes with ``nofriction``) agrees with Pinocchio."""
    import roboticstoolbox as rtb

    text = PRISMATIC_FIRST.format(convention=convention)
    robot = parse_robot(text.encode(), f"gantry_{convention}.toml")
    toolbox, pinocchio = toolbox_dynamics(robot), pinocchio_dynamics(robot)
    copy = toolbox.model.nofriction(True, True)
    assert type(copy) is type(toolbox.model) is not rtb.DHRobot
    for q, qd, qdd in states(robot):
        tau = pinocchio.inverse_dynamics(q, qd, qdd)
        assert_close(toolbox.inverse_dynamics(q, qd, qdd), tau)
        assert_close(toolbox.mass_matrix(q), pinocchio.mass_matrix(q))
        assert_close(toolbox.coriolis(q, qd), pinocchio.coriolis(q, qd))
        assert_close(toolbox.forward_dynamics(q, qd, tau), qdd)
    x = [toolbox.toolbox_vector(value) for value in states(robot, 1)[0]]
    c_path = rtb.DHRobot.rne(toolbox.model, *x)  # the C extension, for the record
    assert np.abs(c_path - toolbox.model.rne_python(*x)).max() > 1e-6 * np.abs(c_path).max()


@pytest.mark.parametrize("path", DH_ROBOTS, ids=lambda path: path.stem)
def test_the_toolbox_c_path_is_kept_where_it_is_right(path):
    import roboticstoolbox as rtb

    dynamics = oracle("toolbox", path)
    first_prismatic = dynamics.robot.joints[0].type is JointType.PRISMATIC
    assert (type(dynamics.model) is rtb.DHRobot) is not first_prismatic
    if first_prismatic:
        return  # test_a_prismatic_first_joint
    for q, qd, qdd in states(dynamics.robot, 3):
        x = [dynamics.toolbox_vector(value) for value in (q, qd, qdd)]
        assert_close(dynamics.model.rne(*x), dynamics.model.rne_python(*x), rtol=1e-12)


def test_unknown_length_units_have_no_dynamics_oracle():
    from derive.check.urdf_export import UrdfError

    text = (DATA / "robots" / "dyn_scara_mm.toml").read_text().replace(
        'length_unit = "mm"', 'length_unit = "in"')
    robot = parse_robot(text.encode(), "inches.toml")
    for factory in FACTORIES.values():
        with pytest.raises(UrdfError, match="length_unit"):
            factory(robot)
