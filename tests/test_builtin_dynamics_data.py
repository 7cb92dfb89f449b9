"""The built-in robots' inertial data against their sources, without derive's dynamics.

- Puma 560, Stanford arm, UR5: roboticstoolbox-python's ``Puma560()``, ``Stanford()`` and
  ``UR5()`` are the source. Each link's m, r, I, Jm, G, B, Tc must be the file's mass, com,
  inertia and drive, except the values the files document as corrected (inertias that are not
  physical; the UR5's two transcription slips and its missing inertias, from Universal
  Robots' ROS 2 description); the model's frames must be the file's; and the toolbox's own
  ``inertia``, ``coriolis``, ``gravload`` and ``rne`` of a model built from the file must
  equal those of the toolbox model with the documented corrections patched in.
- Panda: the identified parameters of Gaz et al. (RA-L 2019, supplementary Tables VIII, IX as
  the authors list them), transcribed here a second time, their DH table, Franka's limits.
- Planar 2R: the toolbox's M(q) and g(q) of the file equal Spong's closed forms.
- Every built-in: has dynamics, a body on every moving row, physical inertias (checked with
  NumPy, not the loader's closed form), and M(q) symmetric positive definite.
"""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest
import sympy as sp

from derive.model.robot import Convention, JointType, Robot, builtin_robot_names, load_robot

rtb = pytest.importorskip("roboticstoolbox")

METRES = {"m": 1.0, "mm": 1e-3}


def numeric(robot: Robot, value) -> float:
    """A file value with every parameter at its default."""
    defaults = {parameter.symbol: parameter.value for parameter in robot.parameters}
    return float(sp.sympify(value).xreplace(defaults))


def body_of(robot: Robot, joint) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass kg, com (3,) file unit, inertia (3, 3) kg·unit²) of a row's body."""
    body = joint.body
    inertia = np.array([[numeric(robot, v) for v in row] for row in body.inertia_matrix().tolist()])
    return numeric(robot, body.mass), np.array([numeric(robot, c) for c in body.com]), inertia


def drive_of(robot: Robot, joint) -> tuple[float, float, float, list[float]]:
    drive = joint.drive
    return (numeric(robot, drive.motor_inertia), numeric(robot, drive.gear_ratio),
            numeric(robot, drive.viscous_friction),
            [numeric(robot, value) for value in drive.coulomb_friction])


def toolbox_model(robot: Robot):
    """A toolbox DHRobot of the file's numbers, in SI (its own small builder, so this test
    depends on no other part of derive). Trailing fixed rows must carry no body."""
    scale = METRES[robot.length_unit]
    modified = robot.convention is Convention.MODIFIED
    revolute = rtb.RevoluteMDH if modified else rtb.RevoluteDH
    prismatic = rtb.PrismaticMDH if modified else rtb.PrismaticDH
    assert robot.base is None and robot.tool is None and robot.payload is None
    joints = list(robot.joints)
    while joints[-1].type is JointType.FIXED:
        assert joints.pop().body is None
    links = []
    for joint in joints:
        assert joint.is_moving
        mass, com, inertia = body_of(robot, joint)
        jm, gear, viscous, coulomb = drive_of(robot, joint)
        common = dict(a=numeric(robot, joint.a) * scale, alpha=numeric(robot, joint.alpha),
                      m=mass, r=com * scale, I=inertia * scale**2, Jm=jm, G=gear, B=viscous,
                      Tc=coulomb)
        if joint.type is JointType.REVOLUTE:
            links.append(revolute(d=numeric(robot, joint.d) * scale,
                                  offset=numeric(robot, joint.offset), **common))
        else:
            links.append(prismatic(theta=numeric(robot, joint.theta),
                                   offset=numeric(robot, joint.offset) * scale, **common))
    return rtb.DHRobot(links, name=robot.name,
                       gravity=[numeric(robot, value) for value in robot.gravity])


def configurations(robot: Robot, count: int, rng: np.random.Generator) -> np.ndarray:
    """(count, DOF) within the file's limits (±π, or ±0.3 m of stroke, without), in SI."""
    scale = METRES[robot.length_unit]
    bounds = []
    for joint in robot.moving_joints:
        if joint.type is JointType.REVOLUTE:
            bounds.append(joint.limits or (-np.pi, np.pi))
        else:
            low, high = joint.limits or (-0.3 / scale, 0.3 / scale)
            bounds.append((low * scale, high * scale))
    low, high = np.array(bounds).T
    return rng.uniform(low, high, size=(count, robot.dof))


def principal_moments(inertia: np.ndarray) -> np.ndarray:
    return np.linalg.eigvalsh(inertia)  # ascending


def triangle_violation(inertia: np.ndarray) -> float:
    """How far the largest principal moment exceeds the sum of the other two (> 0: unphysical)."""
    small, middle, large = principal_moments(inertia)
    return large - small - middle


# -- every built-in ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", builtin_robot_names())
def test_every_builtin_has_physical_bodies_on_every_moving_row(name):
    robot = load_robot(name)
    assert robot.has_dynamics
    for joint in robot.joints:
        if not joint.is_moving:
            assert joint.body is None, f"{name}: fixed row {joint.name} carries a body"
            continue
        assert joint.body is not None, f"{name}: {joint.name} has no body"
        mass, _, inertia = body_of(robot, joint)
        assert mass >= 0
        np.testing.assert_array_equal(inertia, inertia.T)
        scale = max(1.0, np.abs(inertia).max())
        assert principal_moments(inertia)[0] >= -1e-12 * scale, (name, joint.name)
        assert triangle_violation(inertia) <= 1e-12 * scale, (name, joint.name)
    assert sum(body_of(robot, joint)[0] for joint in robot.joints if joint.body) > 0


@pytest.mark.parametrize("name", builtin_robot_names())
def test_mass_matrix_is_symmetric_positive_definite(name):
    robot = load_robot(name)
    model = toolbox_model(robot)
    for q in configurations(robot, 10, np.random.default_rng(7)):
        mass_matrix = model.inertia(q)
        np.testing.assert_allclose(mass_matrix, mass_matrix.T, rtol=0, atol=1e-12)
        assert np.linalg.eigvalsh(mass_matrix)[0] > 0


@pytest.mark.parametrize("name", ["denso_hsr", "spong_scara", "planar_2r"])
def test_illustrative_values_are_labelled_as_such(name):
    text = (resources.files("derive") / "robots" / f"{name}.toml").read_text()
    assert "illustrative" in text.lower()


# -- the toolbox's models ------------------------------------------------------------------------


def nearest_physical(diagonal: list[float]) -> np.ndarray:
    """The files' correction of a diagonal tensor that violates the triangle inequality by d:
    the largest moment minus d/3, the other two plus d/3 (the nearest tensor on the boundary)."""
    moments = np.array(diagonal, dtype=float)
    largest = int(np.argmax(moments))
    violation = moments[largest] - (moments.sum() - moments[largest])
    shift = np.full(3, violation / 3)
    shift[largest] = -violation / 3
    return np.diag(moments + shift)


# Universal Robots' ROS 2 description, config/ur5/physical_parameters.yaml: the cylinder
# approximations (moment about a transverse axis, moment about the cylinder axis, kg m²) and
# the cylinder axis in frame i (the description's frames and pitch = pi/2 mapped to frame i).
UR5_CYLINDERS = {
    1: (0.014972358333333331, 0.01040625, "y"),
    2: (0.13388583541666665, 0.0151074, "x"),
    3: (0.031216803515624995, 0.004095, "x"),
    4: (0.002013889583333333, 0.0021942, "y"),
    5: (0.0018310395833333333, 0.0021942, "y"),
    6: (8.062475833333332e-05, 0.0001321171875, "z"),
}


def ur5_cylinder(row: int) -> np.ndarray:
    transverse, axial, axis = UR5_CYLINDERS[row]
    moments = np.full(3, transverse)
    moments["xyz".index(axis)] = axial
    return np.diag(moments)


# (robot, row) -> the link values the file documents as corrected, from the toolbox link.
CORRECTIONS = {
    # Link 1 turns only about y1 (= z0): yy is kept, xx = zz = yy / 2 make it physical.
    ("puma560", 1): {"I": lambda link: np.diag([link.I[1, 1] / 2, link.I[1, 1], link.I[1, 1] / 2])},
    ("puma560", 3): {"I": lambda link: nearest_physical(np.diag(link.I))},
    ("stanford_arm", 5): {"I": lambda link: nearest_physical(np.diag(link.I))},
    **{("ur5", row): {"I": lambda link, row=row: ur5_cylinder(row)} for row in range(1, 7)},
}
CORRECTIONS[("ur5", 5)]["r"] = lambda link: np.array([0, 0.0018, 0.01634])
CORRECTIONS[("ur5", 6)]["m"] = lambda link: 0.1879
TOOLBOX_MODELS = {"puma560": "Puma560", "stanford_arm": "Stanford", "ur5": "UR5"}


def toolbox_source(name: str):
    return getattr(rtb.models.DH, TOOLBOX_MODELS[name])()


@pytest.mark.parametrize("name", TOOLBOX_MODELS)
def test_links_are_the_toolbox_models_values(name):
    robot, source = load_robot(name), toolbox_source(name)
    assert robot.dof == source.n and all(joint.is_moving for joint in robot.joints)
    for joint, link in zip(robot.joints, source.links, strict=True):
        where = f"{name} row {joint.index} ({joint.name})"
        mass, com, inertia = body_of(robot, joint)
        jm, gear, viscous, coulomb = drive_of(robot, joint)
        corrections = CORRECTIONS.get((name, joint.index), {})
        expected = {key: corrections[key](link) if key in corrections else getattr(link, key)
                    for key in ("m", "r", "I")}
        assert mass == expected["m"], where
        np.testing.assert_array_equal(com, expected["r"], err_msg=where)
        np.testing.assert_allclose(inertia, expected["I"], rtol=0, atol=1e-15, err_msg=where)
        assert (jm, gear, viscous) == (link.Jm, link.G, link.B), where
        np.testing.assert_array_equal(coulomb, link.Tc, err_msg=where)
        if "I" in corrections and name != "ur5":  # an unphysical tensor moved onto the boundary
            assert triangle_violation(link.I) > 1e-4, f"{where}: the correction is not needed"
            assert abs(triangle_violation(inertia)) < 1e-15, where
        if "m" in corrections or "r" in corrections:  # a slip of the model, not a new value
            assert (mass, *com) != (link.m, *link.r), where
        if link.qlim is not None:  # the UR5 model has none (the file's ±360° are the manual's)
            np.testing.assert_allclose(joint.limits, link.qlim, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", TOOLBOX_MODELS)
def test_toolbox_frames_are_the_files_frames(name):
    # Same rotations, and every origin shifted by one constant vector along z0 (the models'
    # d1 differ in the last digits): a com or inertia in frame i means the same in both.
    robot, source = load_robot(name), toolbox_source(name)
    ours = toolbox_model(robot)
    shifts = []
    for q in configurations(robot, 5, np.random.default_rng(3)):
        theirs = np.array(source.fkine_all(q).A[1:])
        mine = np.array(ours.fkine_all(q).A[1:])
        np.testing.assert_allclose(mine[:, :3, :3], theirs[:, :3, :3], rtol=0, atol=1e-12)
        shifts.append(theirs[:, :3, 3] - mine[:, :3, 3])
    shifts = np.concatenate(shifts)
    np.testing.assert_allclose(shifts, np.broadcast_to(shifts[0], shifts.shape), rtol=0, atol=1e-12)
    np.testing.assert_allclose(shifts[0][:2], 0, atol=1e-15)
    assert abs(shifts[0][2]) <= 3e-4


@pytest.mark.parametrize("name", TOOLBOX_MODELS)
def test_toolbox_dynamics_of_the_file_are_the_models(name):
    # The reference is the toolbox model with only the corrections that matter patched in:
    # the Puma's link-1 correction is left out, because it changes no torque.
    robot, reference = load_robot(name), toolbox_source(name)
    for (robot_name, row), corrections in CORRECTIONS.items():
        if robot_name == name and (robot_name, row) != ("puma560", 1):
            link = reference.links[row - 1]
            values = {key: correction(link) for key, correction in corrections.items()}
            for key, value in values.items():
                setattr(link, key, value)
    ours = toolbox_model(robot)
    rng = np.random.default_rng(11)
    for q in configurations(robot, 10, rng):
        qd, qdd = rng.normal(size=(2, robot.dof))
        expected = reference.inertia(q)
        scale = np.abs(expected).max()
        np.testing.assert_allclose(ours.inertia(q), expected, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(ours.coriolis(q, qd), reference.coriolis(q, qd),
                                   rtol=0, atol=1e-11 * scale)
        np.testing.assert_allclose(ours.gravload(q), reference.gravload(q), rtol=0, atol=1e-10)
        np.testing.assert_allclose(ours.rne(q, qd, qdd), reference.rne(q, qd, qdd),
                                   rtol=0, atol=1e-10)


def test_puma_link_1_correction_changes_no_torque():
    robot = load_robot("puma560")
    original, ours = toolbox_source("puma560"), toolbox_model(robot)
    original.links[2].I = CORRECTIONS[("puma560", 3)]["I"](original.links[2])
    assert original.links[0].I[0, 0] == 0 and body_of(robot, robot.joints[0])[2][0, 0] > 0
    rng = np.random.default_rng(5)
    for q in configurations(robot, 5, rng):
        qd, qdd = rng.normal(size=(2, 6))
        np.testing.assert_allclose(ours.rne(q, qd, qdd), original.rne(q, qd, qdd),
                                   rtol=0, atol=1e-10)


def test_ur5_limits_are_universal_robots():
    robot = load_robot("ur5")
    assert [joint.velocity_limit for joint in robot.joints] == [np.pi] * 6
    assert [joint.effort_limit for joint in robot.joints] == [150.0] * 3 + [28.0] * 3


# -- Panda: Gaz et al. 2019 --------------------------------------------------------------------

# Retrieved parameters, supplementary Tables VIII and IX, links 1..7 (the authors'
# matlab/ConvertDynPars2VREP/DynPars2VREP.m): mass kg, centre of mass m (frame i),
# inertia about the centre of mass kg m² as (Ixx, Ixy, Ixz, Iyy, Iyz, Izz).
GAZ_MASSES = [4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555, 7.35522e-01]
GAZ_COMS = [
    [3.875e-03, 2.081e-03, 0],
    [-3.141e-03, -2.872e-02, 3.495e-03],
    [2.7518e-02, 3.9252e-02, -6.6502e-02],
    [-5.317e-02, 1.04419e-01, 2.7454e-02],
    [-1.1953e-02, 4.1065e-02, -3.8437e-02],
    [6.0149e-02, -1.4117e-02, -1.0517e-02],
    [1.0517e-02, -4.252e-03, 6.1597e-02],
]
GAZ_INERTIAS = [
    [7.0337e-01, -1.3900e-04, 6.7720e-03, 7.0661e-01, 1.9169e-02, 9.1170e-03],
    [7.9620e-03, -3.9250e-03, 1.0254e-02, 2.8110e-02, 7.0400e-04, 2.5995e-02],
    [3.7242e-02, -4.7610e-03, -1.1396e-02, 3.6155e-02, -1.2805e-02, 1.0830e-02],
    [2.5853e-02, 7.7960e-03, -1.3320e-03, 1.9552e-02, 8.6410e-03, 2.8323e-02],
    [3.5549e-02, -2.1170e-03, -4.0370e-03, 2.9474e-02, 2.2900e-04, 8.6270e-03],
    [1.9640e-03, 1.0900e-04, -1.1580e-03, 4.3540e-03, 3.4100e-04, 5.4330e-03],
    [1.2516e-02, -4.2800e-04, -1.1960e-03, 1.0027e-02, -7.4100e-04, 4.8150e-03],
]
GAZ_TOTAL_MASS = 16.062132  # kg, the sum of the table's seven link masses
# Their modified DH table (matlab/utils/Load_Franka_DH.m), the flange row last.
GAZ_DH = {"d": [0.333, 0, 0.316, 0, 0.384, 0, 0, 0.107],
          "a": [0, 0, 0, 0.0825, -0.0825, 0, 0.088, 0],
          "alpha": [0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2, 0]}


def test_panda_rows_are_gaz_frames():
    robot = load_robot("panda")
    assert robot.convention is Convention.MODIFIED and len(robot.joints) == 8
    for key in ("d", "a", "alpha"):
        values = [numeric(robot, getattr(joint, key) if getattr(joint, key) is not None else 0)
                  for joint in robot.joints]
        np.testing.assert_allclose(values, GAZ_DH[key], rtol=0, atol=1e-15, err_msg=key)
    assert robot.joints[-1].type is JointType.FIXED and robot.joints[-1].body is None


def test_panda_bodies_are_gaz_identified_parameters():
    robot = load_robot("panda")
    moving = robot.moving_joints
    assert len(moving) == 7
    for joint, mass, com, entries in zip(moving, GAZ_MASSES, GAZ_COMS, GAZ_INERTIAS, strict=True):
        ours_mass, ours_com, ours_inertia = body_of(robot, joint)
        xx, xy, xz, yy, yz, zz = entries
        assert ours_mass == mass, joint.name
        np.testing.assert_array_equal(ours_com, com, err_msg=joint.name)
        np.testing.assert_array_equal(ours_inertia, [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]],
                                      err_msg=joint.name)
        assert principal_moments(ours_inertia)[0] > 0, joint.name  # positive definite
        assert triangle_violation(ours_inertia) < 0, joint.name
        assert joint.drive.is_trivial  # the paper's sigmoid friction is not representable
    total = sum(body_of(robot, joint)[0] for joint in moving)
    assert total == pytest.approx(GAZ_TOTAL_MASS, rel=0, abs=1e-12)
    assert total == pytest.approx(sum(GAZ_MASSES), rel=0, abs=1e-12)


def test_panda_limits_are_frankas():
    robot = load_robot("panda")
    assert [joint.velocity_limit for joint in robot.moving_joints] == [2.175] * 4 + [2.61] * 3
    assert [joint.effort_limit for joint in robot.moving_joints] == [87.0] * 4 + [12.0] * 3


# -- planar 2R: Spong's closed forms ---------------------------------------------------------------


def test_planar_2r_bodies_are_spongs_symbols():
    robot = load_robot("planar_2r")
    symbols = {parameter.name: parameter.symbol for parameter in robot.parameters}
    for i, joint in enumerate(robot.joints, start=1):
        a, lc, inertia = symbols[f"a{i}"], symbols[f"lc{i}"], symbols[f"I{i}"]
        assert joint.body.mass == symbols[f"m{i}"]
        assert sp.simplify(joint.body.com[0] - (lc - a)) == 0 and joint.body.com[1:] == (0, 0)
        assert joint.body.inertia == (0, inertia, inertia, 0, 0, 0)
    assert robot.gravity == (0, sp.Rational(-981, 100), 0)


def test_planar_2r_toolbox_dynamics_are_spongs_closed_forms():
    robot = load_robot("planar_2r")
    values = {parameter.name: float(parameter.value) for parameter in robot.parameters}
    a1, m1, m2 = values["a1"], values["m1"], values["m2"]
    lc1, lc2, inertia1, inertia2 = values["lc1"], values["lc2"], values["I1"], values["I2"]
    gravity = 9.81
    model = toolbox_model(robot)
    for q1, q2 in np.random.default_rng(2).uniform(-np.pi, np.pi, size=(10, 2)):
        d11 = m1 * lc1**2 + m2 * (a1**2 + lc2**2 + 2 * a1 * lc2 * np.cos(q2)) + inertia1 + inertia2
        d12 = m2 * (lc2**2 + a1 * lc2 * np.cos(q2)) + inertia2
        d22 = m2 * lc2**2 + inertia2
        np.testing.assert_allclose(model.inertia([q1, q2]), [[d11, d12], [d12, d22]],
                                   rtol=0, atol=1e-12)
        g2 = m2 * lc2 * gravity * np.cos(q1 + q2)
        g1 = (m1 * lc1 + m2 * a1) * gravity * np.cos(q1) + g2
        np.testing.assert_allclose(model.gravload([q1, q2]), [g1, g2], rtol=0, atol=1e-12)


# The one DH number of a built-in that is not its toolbox model's, on purpose: the UR5 file
# keeps Universal Robots' published d1 = 0.089159 m (UR's "DH parameters for calculations of
# kinematics and dynamics"), the toolbox model has 0.089459 m.
OWN_VALUES = {("ur5", 1, "d"): 0.089159}


@pytest.mark.parametrize("name", TOOLBOX_MODELS)
def test_every_dh_number_and_frame_is_the_toolbox_models(name):
    """d, a, alpha and offset (theta of a prismatic row) of every row to 1e-12, and the
    committed generated module's frames against the model's ``fkine_all`` to 1e-12."""
    from tests.conftest import committed_module

    robot, source = load_robot(name), toolbox_source(name)
    for joint, link in zip(robot.joints, source.links, strict=True):
        fields = {"a": joint.a, "alpha": joint.alpha}
        fields["theta" if joint.type is JointType.PRISMATIC else "d"] = (
            joint.theta if joint.type is JointType.PRISMATIC else joint.d)
        fields["offset"] = joint.offset
        for field, value in fields.items():
            theirs = getattr(link, field)
            own = OWN_VALUES.get((name, joint.index, field))
            if own is not None:
                assert numeric(robot, value) == own and abs(theirs - own) > 1e-4, field
                setattr(link, field, own)  # compare the frames with UR's value
                continue
            assert abs(numeric(robot, value) - theirs) <= 1e-12, f"{name} row {joint.index} {field}"
    module = committed_module(name)
    for q in configurations(robot, 10, np.random.default_rng(5)):
        np.testing.assert_allclose(module.transforms(q), np.array(source.fkine_all(q).A[1:]),
                                   rtol=0, atol=1e-12)
