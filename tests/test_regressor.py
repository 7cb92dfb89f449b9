"""The regressor Y (τ = Y π) and the base parameters (Y_b K π = Y π), judged by tools that
share only the robot file with derive: roboticstoolbox-python's ``rne`` (DH robots) and
Pinocchio's ``rnea`` and ``computeJointTorqueRegressor`` on the URDF export, plus the
mathematics of the two-link planar arm."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from derive.check.oracles import pinocchio_dynamics, si_scale, toolbox_dynamics
from derive.check.urdf_export import link_name
from derive.check.verify import random_configurations
from derive.model.robot import JointType, Robot, load_robot
from derive.symbolic.base_parameters import BaseParameters, derive_base_parameters
from derive.symbolic.kinematics import derive_kinematics
from derive.symbolic.regressor import Regressor, derive_regressor, regressor_function
from tests.conftest import DATA

ROBOTS = DATA / "robots"
RTOL = 1e-9
# Every feature: both DH conventions, the joint form, prismatic joints (first, vertical,
# in mm), mm files, fixed rows with bodies, rotated bases, payloads on rotated tools, drives.
# The default run: standard DH (the HSR's vertical prismatic joint, a SCARA in mm with a
# payload, fixed rows with bodies on a wall-mounted base with [parameters]), modified DH in
# mm with a prismatic first joint on a rotated base, and Spong's planar arm in parameters.
FAST = ["denso_hsr", "planar_2r", str(ROBOTS / "dyn_scara_mm.toml"), str(ROBOTS / "dyn_modified_mm.toml"),
        str(ROBOTS / "dyn_fixed_rows.toml")]
# Slower kinematics: a tilted base with a payload on a rotated tool (modified DH), the joint
# form (oblique and flipped axes, mm), and the six- and seven-joint built-ins.
SLOW = [str(ROBOTS / "dyn_craig_base.toml"), str(ROBOTS / "dyn_joint_form_mm.toml"),
        "puma560", "stanford_arm", "panda", "ur5"]
SLOW_DH = [name for name in SLOW if "joint_form" not in name]


@functools.cache
def regressor(name: str) -> tuple[Robot, Regressor]:
    robot = load_robot(name)
    return robot, derive_regressor(derive_kinematics(robot))


@functools.cache
def base(name: str) -> BaseParameters:
    return derive_base_parameters(regressor(name)[1])


@functools.cache
def evaluate(name: str):
    return regressor_function(regressor(name)[1])


def states(robot: Robot, count: int = 5, seed: int = 3):
    """(q, q̇, q̈) in the file's units within the limits; SI rates ±1 (±0.5 m/s for
    prismatic joints); the last state has joint 1 at rest (Coulomb columns zero there)."""
    rng = np.random.default_rng(seed)
    scale = si_scale(robot)
    prismatic = np.array([joint.type is JointType.PRISMATIC for joint in robot.moving_joints])
    q = random_configurations(robot, count, rng)
    qd = rng.uniform(-1, 1, q.shape) * np.where(prismatic, 0.5, 1.0) / scale
    qdd = rng.uniform(-1, 1, q.shape) * 2 / scale
    qd[-1, 0] = 0.0
    return list(zip(q, qd, qdd, strict=True))


def close(actual: np.ndarray, expected: np.ndarray, rtol: float = RTOL) -> None:
    scale = max(1.0, float(np.max(np.abs(expected))))
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rtol * scale)


def file_pi(name: str) -> np.ndarray:
    robot, reg = regressor(name)
    return reg.parameters.numeric(reg.kin.parameter_values)


# -- π ------------------------------------------------------------------------------------


def test_names_and_order_follow_pinocchio_and_khalil():
    _, reg = regressor("denso_hsr")
    names = reg.parameters.names
    assert len(names) == 14 * 4
    assert names[:10] == ("m1", "mx1", "my1", "mz1", "XX1", "XY1", "YY1", "XZ1", "YZ1", "ZZ1")
    assert names[40:44] == ("Ia1", "fv1", "fcp1", "fcn1")
    assert all(name.isidentifier() for name in names)
    assert reg.matrix.shape == (4, 56)


def test_values_are_the_files_in_si():
    """The HSR (mm): body 1's mass, m·c and origin inertia, and joint 1's drive, by hand
    from the file (com [-110, 4, -20] mm, kg·mm² about the centre of mass, G = 80)."""
    robot, reg = regressor(str(ROBOTS / "dyn_scara_mm.toml"))
    body, drive = robot.joints[0].body, robot.joints[0].drive
    m = float(body.mass)
    c = np.array([float(x) for x in body.com]) / 1000
    xx, yy, zz, xy, xz, yz = (float(x) * 1e-6 for x in body.inertia)
    about_origin = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]) + m * (c @ c * np.eye(3) - np.outer(c, c))
    expected = [m, *(m * c), about_origin[0, 0], about_origin[0, 1], about_origin[1, 1],
                about_origin[0, 2], about_origin[1, 2], about_origin[2, 2]]
    pi = file_pi(str(ROBOTS / "dyn_scara_mm.toml"))
    np.testing.assert_allclose(pi[:10], expected, rtol=1e-14)
    g, jm, b = float(drive.gear_ratio), float(drive.motor_inertia), float(drive.viscous_friction)
    tc = [float(x) for x in drive.coulomb_friction]
    np.testing.assert_allclose(pi[40:44], [g * g * jm, g * g * b, abs(g) * tc[0], abs(g) * tc[1]], rtol=1e-14)


def test_fixed_rows_and_payload_ride_on_the_moving_body_before_them():
    robot, reg = regressor(str(ROBOTS / "dyn_fixed_rows.toml"))
    lumped = reg.parameters.bodies
    assert lumped[-1][-1] == "[tool]"
    assert sum(len(rows) for rows in lumped) > robot.dof


# -- τ = Y π --------------------------------------------------------------------------------


@pytest.mark.parametrize("name", FAST)  # all of them have DH tables
def test_y_pi_is_the_toolbox_rne(name):
    robot, _ = regressor(name)
    oracle = toolbox_dynamics(robot)
    pi, function = file_pi(name), evaluate(name)
    for q, qd, qdd in states(robot):
        close(function(q, qd, qdd) @ pi, oracle.inverse_dynamics(q, qd, qdd))


@pytest.mark.parametrize("name", FAST)
def test_y_pi_is_pinocchio_rnea_for_any_pi(name):
    """At the file's π against ``rnea`` (+ armature and friction); at random π (positive
    masses) Y's body columns against ``computeJointTorqueRegressor`` after Pinocchio's own
    change of frame (joint frame ← derive's frame i)."""
    robot, _ = regressor(name)
    oracle = pinocchio_dynamics(robot)
    pin = oracle.pinocchio
    pi, function = file_pi(name), evaluate(name)
    transforms = _pinocchio_frame_maps(oracle, robot)
    for q, qd, qdd in states(robot):
        y = function(q, qd, qdd)
        close(y @ pi, oracle.inverse_dynamics(q, qd, qdd))
        full = pin.computeJointTorqueRegressor(oracle.model, oracle.data, oracle.configuration(q),
                                               oracle.tangent(qd), oracle.tangent(qdd))
        for k, (joint, transform) in enumerate(zip(oracle.joints, transforms, strict=True)):
            pinocchio_columns = np.asarray(full)[oracle.velocity_columns, 10 * (joint.id - 1):10 * joint.id]
            close(y[:, 10 * k:10 * k + 10], pinocchio_columns @ transform)


def _pinocchio_frame_maps(oracle, robot: Robot) -> list[np.ndarray]:
    """Per moving body, T (10×10) with π_joint = T π_derive: Pinocchio's ``SE3.act`` of
    inertias on a basis of 10 random inertias, from derive's frame i (the exported link_i)
    to the Pinocchio joint's frame. Bodies of later fixed rows are lumped by Pinocchio."""
    pin = oracle.pinocchio
    rng = np.random.default_rng(5)
    maps = []
    for joint in robot.moving_joints:
        frame = oracle.model.frames[oracle.model.getFrameId(link_name(joint.index), pin.FrameType.BODY)]
        inertias = []
        while len(inertias) < 10:
            mass, com = rng.uniform(0.5, 2), rng.uniform(-0.3, 0.3, 3)
            root = rng.normal(size=(3, 3))
            inertias.append(pin.Inertia(mass, com, root @ root.T + 0.1 * np.eye(3)))
        own = np.column_stack([inertia.toDynamicParameters() for inertia in inertias])
        moved = np.column_stack([frame.placement.act(inertia).toDynamicParameters() for inertia in inertias])
        maps.append(moved @ np.linalg.inv(own))
    return maps


@pytest.mark.exhaustive
@pytest.mark.parametrize("name", SLOW_DH)
def test_y_pi_is_the_toolbox_rne_on_slower_arms(name):
    test_y_pi_is_the_toolbox_rne(name)


@pytest.mark.exhaustive
@pytest.mark.parametrize("name", SLOW)
def test_y_pi_is_pinocchio_on_slower_arms(name):
    test_y_pi_is_pinocchio_rnea_for_any_pi(name)


# -- base parameters -----------------------------------------------------------------------


def check_base(name: str, samples: int = 6) -> None:
    """Y_b K π = Y π at random π and states; Y_b of full column rank b on the samples; b the
    rank of Pinocchio's regressor joined with the drive columns (built from the states)."""
    robot, reg = regressor(name)
    result = base(name)
    full = evaluate(name)
    reduced = regressor_function(reg, result.regressor)
    mapping = np.array(result.map.xreplace(reg.kin.parameter_values).evalf(), dtype=float)
    rng = np.random.default_rng(11)
    oracle = pinocchio_dynamics(robot)
    stacked, oracle_stacked = [], []
    scale = si_scale(robot)
    for index, (q, qd, qdd) in enumerate(states(robot, samples + 4 * len(result.names) // robot.dof)):
        qd = np.where(np.arange(robot.dof) == index % (robot.dof + 1), 0.0, qd)
        y, y_base = full(q, qd, qdd), reduced(q, qd, qdd)
        for pi in rng.normal(size=(2, y.shape[1])):
            close(y_base @ (mapping @ pi), y @ pi)
        stacked.append(y_base)
        pin = oracle.pinocchio
        regressor_pin = np.asarray(pin.computeJointTorqueRegressor(
            oracle.model, oracle.data, oracle.configuration(q), oracle.tangent(qd),
            oracle.tangent(qdd)))[oracle.velocity_columns]
        drives = np.zeros((robot.dof, 4 * robot.dof))
        for k in range(robot.dof):
            drives[k, 4 * k:4 * k + 4] = [qdd[k] * scale[k], qd[k] * scale[k], qd[k] > 0, qd[k] < 0]
        oracle_stacked.append(np.hstack([regressor_pin, drives]))
    w = np.vstack(stacked)
    w = w / np.linalg.norm(w, axis=0)
    singular = np.linalg.svd(w, compute_uv=False)
    assert singular[-1] > 1e-8 * singular[0], "Y_b is rank-deficient"
    assert _rank(np.vstack(oracle_stacked)) == len(result.names)


def _rank(matrix: np.ndarray) -> int:
    """Numerical rank with columns scaled to unit norm (vanishing columns dropped)."""
    norms = np.linalg.norm(matrix, axis=0)
    kept = norms > 1e-10 * norms.max()
    singular = np.linalg.svd(matrix[:, kept] / norms[kept], compute_uv=False)
    return int(np.sum(singular > 1e-8 * singular[0]))


@pytest.mark.parametrize("name", FAST)
def test_base_parameters(name):
    check_base(name)


@pytest.mark.exhaustive
@pytest.mark.parametrize("name", SLOW)
def test_base_parameters_of_slower_arms(name):
    check_base(name)


def test_planar_arm_base_parameters_by_hand():
    """Spong's two-link arm (frames at the link ends, x_i along link i, gravity in the
    plane): the classic six inertial base parameters. Joint i's axis is at x = −a_i in
    frame i, so body i's first moment about it is mx_i + a_i m_i, plus body 2's mass at
    distance a1 for body 1; its inertia about the axis, ZZ_i + 2 a_i mx_i + a_i² m_i, is
    ZZ_i − a_i² m_i (− a1² m2 for body 1, + a1² m2 for body 2's mass at a1) plus 2 a_i times
    that first moment, a base parameter of its own. Joint 1's armature joins ZZ1 (both only
    ever multiply q̈1); XX, XY, YY, XZ, YZ, mz, and m2 alone never act in the plane."""
    result = base("planar_2r")
    _, reg = regressor("planar_2r")
    p = dict(zip(reg.parameters.names, reg.parameters.symbols, strict=True))
    a1, a2 = (parameter.symbol for parameter in reg.kin.robot.parameters[:2])
    expressions = dict(zip(result.names, result.expressions, strict=True))
    assert result.exact
    assert set(expressions) == {"mx1R", "my1", "ZZ1R", "mx2R", "my2", "ZZ2R", "Ia2",
                                "fv1", "fcp1", "fcn1", "fv2", "fcp2", "fcn2"}
    assert (expressions["mx2R"] - (p["mx2"] + a2 * p["m2"])).expand() == 0
    assert (expressions["mx1R"] - (p["mx1"] + a1 * (p["m1"] + p["m2"]))).expand() == 0
    # ZZ about joint 1's axis: ZZ1 − a1² m1 (origin → axis through the com's side) + body 2 at a1
    assert (expressions["ZZ1R"] - (p["ZZ1"] + p["Ia1"] - a1**2 * p["m1"] - a1**2 * p["m2"])).expand() == 0
    assert (expressions["ZZ2R"] - (p["ZZ2"] - a2**2 * p["m2"])).expand() == 0


def test_exact_maps_have_rational_entries():
    result = base("denso_hsr")
    assert result.exact
    assert all(entry.is_Rational for entry in result.map)
    assert base(str(ROBOTS / "dyn_modified_mm.toml")).exact is False  # a base rpy of 20°


def test_regressor_definitions_grow_linearly_per_entry():
    """Every definition is one recursion step: a few dozen operations at most."""
    _, reg = regressor(str(ROBOTS / "dyn_modified_mm.toml"))
    assert max(sum(1 for _ in __import__("sympy").preorder_traversal(expression))
               for _, expression in reg.matrix.definitions) < 80
