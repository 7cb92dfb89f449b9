"""DH tables extracted from a chain: written back as DH robot files, they are the same arm.

An extracted table becomes a robot file (rows, [base], [tool]); its generated NumPy module
must give the original's tool pose and Jacobian (base frame, rows [v; ω], at the tool point)
to 1e-9 at random configurations: joint-form chains with fixed rows and skew, parallel,
intersecting and coincident axes; the built-in DH arms (the table of the other convention;
the same convention's numerically); two URDFs of example-robot-data. Many more random chains
(whose generic floats make derivation slow) are checked through ``DhTable.forward``.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from derive.cli import main
from derive.symbolic.dh_extraction import DhExtractionError, DhTable, dh_tables, xyz_rpy
from derive.output.render import import_generated
from derive.model.robot import (
    Convention,
    JointType,
    Robot,
    load_robot,
    parse_robot,
    without_inertial_data,
)
from tests.conftest import committed_module
from tests.test_joint_form import toml_value

TOLERANCE = 1e-9
ROBOTS = importlib.metadata.distribution("example-robot-data").locate_file(
    "cmeel.prefix/share/example-robot-data/robots")
URDFS = {"ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0"),
         "panda": ("panda_description/urdf/panda.urdf", "panda_hand_tcp")}


def random_joint_form(seed: int, count: int) -> Robot:
    """A chain of ``count`` moving joints (one prismatic) and fixed rows, metres and radians.

    Half of the rows have coordinate axes and no rotation in their origin, some no offset
    at all, so that parallel, intersecting and coincident axes occur besides skew ones.
    """
    rng = np.random.default_rng(seed)
    prismatic = int(rng.integers(0, count))
    lines = [f'name = "random_{seed}"', 'convention = "joints"', 'angle_unit = "rad"',
             'length_unit = "m"', f"[base]\nxyz = {toml_value(rng.uniform(-1, 1, 3).tolist())}",
             f"rpy = {toml_value(rng.uniform(-math.pi, math.pi, 3).tolist())}"]
    rows = []
    for index in range(count):
        if rng.random() < 0.3:
            rows.append({"name": f"f{index}", "type": "fixed", "origin": {
                "xyz": rng.uniform(-0.3, 0.3, 3).tolist(), "rpy": rng.uniform(-3, 3, 3).tolist()}})
        special = rng.random() < 0.5
        axis = np.eye(3)[rng.integers(0, 3)] * rng.choice([-1, 1]) if special else rng.normal(size=3)
        xyz = rng.uniform(-0.4, 0.4, 3) * (rng.integers(0, 3, 3) > 0 if special else 1)
        rpy = np.zeros(3) if special else rng.uniform(-3, 3, 3)
        rows.append({"name": f"j{index + 1}", "type": "prismatic" if index == prismatic else "revolute",
                     "origin": {"xyz": xyz.tolist(), "rpy": rpy.tolist()},
                     "axis": (axis / np.linalg.norm(axis)).tolist(), "offset": rng.uniform(-1, 1)})
    for row in rows:
        lines.append("[[joints]]")
        lines += [f"{key} = {toml_value(value)}" for key, value in row.items()]
    lines += ["[tool]", f"xyz = {toml_value(rng.uniform(-0.2, 0.2, 3).tolist())}",
              f"rpy = {toml_value(rng.uniform(-3, 3, 3).tolist())}"]
    return parse_robot(("\n".join(lines) + "\n").encode(), f"random_{seed}.toml")


def special_axes() -> Robot:
    """Coincident (j1, j2, j3), intersecting (j3, j4), parallel (j4, j5) and skew (j5, j6) axes."""
    rows = [("j1", "revolute", [0, 0, 0], [0, 0, 1]), ("j2", "revolute", [0, 0, 0.2], [0, 0, -1]),
            ("j3", "prismatic", [0, 0, 0.1], [0, 0, 1]), ("j4", "revolute", [0, 0, 0.1], [1, 0, 0]),
            ("j5", "revolute", [0, 0.3, 0], [1, 0, 0]), ("j6", "revolute", [0.1, 0, 0.2], [0, 1, 0])]
    lines = ['name = "special"', 'convention = "joints"', 'angle_unit = "deg"']
    for name, kind, xyz, axis in rows:
        lines += ["[[joints]]", f'name = "{name}"', f'type = "{kind}"',
                  f"origin = {{ xyz = {xyz}, rpy = [0, 0, 0] }}", f"axis = {axis}"]
    return parse_robot(("\n".join(lines) + "\n").encode(), "special.toml")


def chain_pose(robot: Robot, q: np.ndarray) -> np.ndarray:
    """4×4 tool pose of a joint-form ``robot`` at ``q``, with SciPy's rotations (an oracle)."""
    def placement(value) -> np.ndarray:
        matrix = np.eye(4)
        if value is not None:
            matrix[:3, :3] = Rotation.from_euler("xyz", [float(angle) for angle in value.rpy]).as_matrix()
            matrix[:3, 3] = [float(length) for length in value.xyz]
        return matrix

    pose, values = placement(robot.base), iter(q)
    for joint in robot.joints:
        pose = pose @ placement(joint.origin)
        if joint.is_moving:
            axis, value = np.array([float(x) for x in joint.axis]), next(values) + float(joint.offset)
            motion = np.eye(4)
            if joint.type is JointType.REVOLUTE:
                motion[:3, :3] = Rotation.from_rotvec(axis * value).as_matrix()
            else:
                motion[:3, 3] = axis * value
            pose = pose @ motion
    return pose @ placement(robot.tool)


def dh_robot(robot: Robot, table: DhTable) -> Robot:
    """``table`` as a robot file (radians, ``robot``'s length unit) with [base] and [tool]."""
    lines = [f'name = "{robot.name}_dh"', f'convention = "{table.convention.value}"',
             'angle_unit = "rad"', f'length_unit = "{robot.length_unit}"']
    for row in table.rows:
        variable = "theta" if row.type is JointType.REVOLUTE else "d"
        fields = {"theta": row.theta, "d": row.d, "a": row.a, "alpha": row.alpha}
        lines += ["[[joints]]", f'name = "{row.name}"', f'type = "{row.type.value}"',
                  f"offset = {fields.pop(variable)!r}",
                  *(f"{key} = {value!r}" for key, value in fields.items())]
    for field, matrix in (("base", table.base), ("tool", table.tool)):
        xyz, rpy = xyz_rpy(matrix)
        lines += [f"[{field}]", f"xyz = {toml_value(xyz)}", f"rpy = {toml_value(rpy)}"]
    return parse_robot(("\n".join(lines) + "\n").encode(), f"{robot.name}_dh.toml")


def assert_same_arm(original, table: DhTable, robot: Robot, seed: int = 0) -> None:
    """The DH robot of ``table`` and the ``original`` module agree at random q (and q = 0)."""
    # Without inertial data: the same kinematics, derived faster.
    extracted = import_generated(without_inertial_data(dh_robot(robot, table)), "numpy")
    rng = np.random.default_rng(seed)
    for q in [np.zeros(robot.dof), *rng.uniform(-math.pi, math.pi, (5, robot.dof))]:
        pose = original.forward(q)
        np.testing.assert_allclose(extracted.forward(q), pose, atol=TOLERANCE, rtol=0)
        np.testing.assert_allclose(table.forward(q), pose, atol=TOLERANCE, rtol=0)
        np.testing.assert_allclose(extracted.jacobian(q), original.jacobian(q), atol=TOLERANCE, rtol=0)


@pytest.mark.parametrize("seed", range(20))
def test_random_joint_form_tables(seed: int) -> None:
    """Both tables reproduce random chains of 2–7 joints (a SciPy oracle: fast, many)."""
    robot = random_joint_form(seed, count=2 + seed % 6)
    extraction = dh_tables(robot)
    for table in (extraction.standard, extraction.modified):
        assert [row.name for row in table.rows] == [joint.name for joint in robot.moving_joints]
        for q in np.random.default_rng(seed).uniform(-math.pi, math.pi, (5, robot.dof)):
            np.testing.assert_allclose(table.forward(q), chain_pose(robot, q), atol=TOLERANCE, rtol=0)


@pytest.mark.parametrize("make", [pytest.param(lambda: random_joint_form(11, count=3),
                                              marks=pytest.mark.exhaustive), special_axes],
                         ids=["random", "special"])
def test_joint_form_dh_robots(make) -> None:
    """Both tables written as DH robot files: generated code equal to the original's."""
    robot = make()
    extraction = dh_tables(robot)
    original = import_generated(without_inertial_data(robot), "numpy")
    for table in (extraction.standard, extraction.modified):
        assert_same_arm(original, table, robot)


def test_special_axes_parameters() -> None:
    """Coincident axes (j1, j2 opposite, j3): a = d = 0, α = 180°; intersecting (j3, j4):
    a = 0; parallel (j4, j5): α = 0 and d = 0 chosen; skew (j5, j6): the common normal."""
    rows = dh_tables(special_axes()).standard.rows
    assert [(row.d, row.a, row.alpha) for row in rows[:2]] == [(0.0, 0.0, math.pi)] * 2
    assert (rows[2].a, rows[2].d) == (0.0, pytest.approx(0.4))
    assert (rows[3].d, rows[3].a, rows[3].alpha) == (0.0, pytest.approx(0.3), 0.0)
    assert (rows[4].d, rows[4].a) == (pytest.approx(0.1), pytest.approx(0.2))


@pytest.mark.parametrize("name", ["puma560", pytest.param("panda", marks=pytest.mark.exhaustive), "ur5"])
def test_builtin_dh_robots(name: str) -> None:
    """The table of the other convention through generated code, the same one numerically."""
    robot = load_robot(name)
    extraction = dh_tables(robot)
    original = committed_module(name)
    other = extraction.modified if robot.convention is Convention.STANDARD else extraction.standard
    assert_same_arm(original, other, robot)
    same = extraction.standard if robot.convention is Convention.STANDARD else extraction.modified
    for q in np.random.default_rng(1).uniform(-math.pi, math.pi, (5, robot.dof)):
        np.testing.assert_allclose(same.forward(q), original.forward(q), atol=TOLERANCE, rtol=0)


@pytest.mark.parametrize("name", [pytest.param(name, marks=pytest.mark.exhaustive) for name in sorted(URDFS)])
def test_example_robot_data_urdfs(name: str) -> None:
    path, tip = URDFS[name]
    robot = load_robot(ROBOTS / path, tip=tip)
    extraction = dh_tables(robot)
    original = import_generated(without_inertial_data(robot), "numpy")
    for table in (extraction.standard, extraction.modified):
        assert_same_arm(original, table, robot)


def test_no_moving_joint_is_refused() -> None:
    """A Robot built in code may have only fixed rows (a robot file may not)."""
    robot = special_axes()
    rigid = dataclasses.replace(robot, joints=tuple(dataclasses.replace(joint, type=JointType.FIXED)
                                                    for joint in robot.joints))
    with pytest.raises(DhExtractionError, match="no moving joint"):
        dh_tables(rigid)


def test_nearly_parallel_axes_are_reported(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    """Axes 1e-8 rad from parallel, 0.5 m apart: their common normal is 50,000 km away."""
    path = tmp_path / "near.toml"
    path.write_text('name = "near"\nconvention = "joints"\nangle_unit = "rad"\n'
                    '[[joints]]\nname = "j1"\ntype = "revolute"\n'
                    "origin = { xyz = [0, 0, 0], rpy = [0, 0, 0] }\naxis = [0, 0, 1]\n"
                    '[[joints]]\nname = "j2"\ntype = "revolute"\n'
                    "origin = { xyz = [0.5, 0, 0], rpy = [0, 1e-8, 0] }\naxis = [0, 0, 1]\n")
    with pytest.raises(DhExtractionError, match="nearly parallel axes"):
        dh_tables(load_robot(path))
    assert main(["show", str(path), "--dh"]) == 1
    assert "nearly parallel axes" in capsys.readouterr().err


def test_show_dh(capsys: pytest.CaptureFixture[str]) -> None:
    path, tip = URDFS["ur5"]
    assert main(["show", str(ROBOTS / path), "--tip", tip, "--dh"]) == 0
    output = capsys.readouterr().out
    assert "Standard DH (Spong)" in output and "Modified DH (Craig)" in output
    assert "Base (world <- frame 0)" in output and "Tool (frame 6 <- last frame)" in output
    assert "0.425" in output and "0.39225" in output  # the UR5's upper arm and forearm
