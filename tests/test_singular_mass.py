"""A singular mass matrix is found from the robot's structure, before the dynamics is derived:
roboticstoolbox-python's UR3 and UR5 (point masses, the last on the last axis), IRB 140
(massless wrist) and rtb-data's AL5D URDF (point masses) have joints that move no inertia;
the built-in robots have none."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from derive.cli import main
from derive.model.robot import builtin_robot_names, load_robot, parse_robot
from derive.symbolic.dynamics import DynamicsError, derive_dynamics
from derive.symbolic.inertia_check import joints_moving_no_inertia
from derive.symbolic.kinematics import derive_kinematics

rtb = pytest.importorskip("roboticstoolbox")
rtbdata = pytest.importorskip("rtbdata")
AL5D = Path(rtbdata.__file__).parent / "xacro/lynxmotion_al5d_description/urdf/al5d_robot.urdf"


def toolbox_file(model) -> str:
    """A standard-DH robot file of a toolbox DHRobot with its links' dynamics (m, r, I, Jm, G)."""
    rows = []
    for i, link in enumerate(model.links, start=1):
        inertia = np.asarray(link.I, dtype=float)
        entries = ", ".join(f"{key} = {float(inertia[row, column])!r}" for key, (row, column) in
                            {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1),
                             "xz": (0, 2), "yz": (1, 2)}.items())
        rows.append(f'[[joints]]\nname = "q{i}"\ntype = "revolute"\nd = {float(link.d)!r}\n'
                    f"a = {float(link.a)!r}\nalpha = {float(link.alpha)!r}\noffset = {float(link.offset)!r}\n"
                    f"mass = {float(link.m)!r}\ncom = [{', '.join(map(repr, map(float, link.r)))}]\n"
                    f"inertia = {{ {entries} }}\nmotor_inertia = {float(link.Jm)!r}\n"
                    f"gear_ratio = {float(link.G)!r}\n")
    name = model.name.lower().replace(" ", "")
    return (f'name = "{name}"\nconvention = "standard"\nangle_unit = "rad"\n'
            'length_unit = "m"\n' + "".join(rows))


def toolbox_robot(name: str):
    model = getattr(rtb.models.DH, name)()
    return parse_robot(toolbox_file(model).encode(), f"{name.lower()}.toml")


@pytest.mark.parametrize("name, still", [("UR3", ["q6"]), ("UR5", ["q6"]),
                                         ("IRB140", ["q4", "q5", "q6"])])
def test_the_toolbox_models_with_point_masses_have_joints_that_move_no_inertia(name, still):
    kin = derive_kinematics(toolbox_robot(name))
    assert [joint.name for joint in joints_moving_no_inertia(kin)] == still


def test_the_al5d_urdf_has_a_joint_that_moves_no_inertia():
    kin = derive_kinematics(load_robot(AL5D))
    assert [joint.name for joint in joints_moving_no_inertia(kin)] == ["j4"]


@pytest.mark.parametrize("name", builtin_robot_names())
def test_no_built_in_robot_has_a_joint_that_moves_no_inertia(name):
    robot = load_robot(name)
    if robot.has_dynamics:
        assert joints_moving_no_inertia(derive_kinematics(robot)) == ()


def test_motor_inertia_or_an_offset_mass_makes_the_joint_move_inertia():
    model = rtb.models.DH.UR5()
    text = toolbox_file(model)
    with_motor = text.replace("motor_inertia = 0.0\ngear_ratio = 1.0\n", "motor_inertia = 1e-5\n"
                              "gear_ratio = 100.0\n")  # every joint, the last one too
    assert joints_moving_no_inertia(derive_kinematics(parse_robot(with_motor.encode(), "a.toml"))) == ()
    off_axis = text.replace("com = [0.0, 0.0, -0.001159]", "com = [0.01, 0.0, -0.001159]")
    assert joints_moving_no_inertia(derive_kinematics(parse_robot(off_axis.encode(), "b.toml"))) == ()


def test_a_singular_mass_matrix_is_one_line_before_the_derivation(capsys):
    kin = derive_kinematics(toolbox_robot("IRB140"))
    started = time.perf_counter()
    with pytest.raises(DynamicsError) as error:
        derive_dynamics(kin)
    assert time.perf_counter() - started < 5  # the structure, not the derivation (minutes)
    assert str(error.value) == (
        "irb140.toml: mass matrix singular: joints 4 (q4), 5 (q5), 6 (q6) move no inertia (the "
        "bodies moved are massless or point masses on the axis, and no motor inertia), so there "
        "is no forward dynamics")
    assert main(["generate", str(AL5D), "--check", "-q"]) == 2
    assert capsys.readouterr().err.endswith(
        "al5d_robot.urdf: mass matrix singular: joint 4 (j4) moves no inertia (the bodies moved "
        "are massless or point masses on the axis, and no motor inertia), so there is no "
        "forward dynamics\n")
