"""A singular mass matrix is found from the robot's structure, before the dynamics is derived:
roboticstoolbox-python's UR3 and UR5 (point masses, the last on the last axis), IRB 140
(massless wrist) and rtb-data's AL5D URDF (point masses) have joints that move no inertia;
the built-in robots have none. Such a robot is generated whole but for forward_dynamics and its
derivatives (one note on stderr); τ and M agree with Pinocchio's rnea and crba on the URDF,
``derive verify`` passes and says why it skips the forward dynamics, and the compiled functions
leave it out too."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from derive.cli import main
from derive.compiled.functions import compiled_functions, routine_names
from derive.model.robot import builtin_robot_names, load_robot, parse_robot
from derive.symbolic.dynamics import derive_dynamics
from derive.symbolic.inertia_check import forward_dynamics_reason, joints_moving_no_inertia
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


REASON = ("mass matrix singular: joint 4 (j4) moves no inertia (the bodies moved are massless "
          "or point masses on the axis, and no motor inertia)")


def test_a_singular_mass_matrix_is_one_line_found_before_the_derivation(monkeypatch):
    robot = toolbox_robot("IRB140")

    def refused(*_):
        raise AssertionError("the structure check derived the chain")

    import derive.symbolic.dynamics
    import derive.symbolic.kinematics

    monkeypatch.setattr(derive.symbolic.kinematics, "derive_kinematics", refused)
    monkeypatch.setattr(derive.symbolic.dynamics, "derive_dynamics", refused)
    reason = forward_dynamics_reason(robot)  # the structure only, not the derivation (minutes)
    assert reason == ("mass matrix singular: joints 4 (q4), 5 (q5), 6 (q6) move no inertia (the "
                      "bodies moved are massless or point masses on the axis, and no motor "
                      "inertia)")
    assert forward_dynamics_reason(load_robot("puma560")) is None


def test_the_dynamics_keep_everything_but_the_forward_dynamics():
    dyn = derive_dynamics(derive_kinematics(load_robot(AL5D)))
    assert dyn.forward_dynamics is None and dyn.no_forward_dynamics == REASON
    assert dyn.inverse_dynamics.shape == (4,) and dyn.mass_matrix.shape == (4, 4)


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """The AL5D's NumPy and CasADi modules as ``derive generate`` writes them, with its stderr."""
    out = tmp_path_factory.mktemp("singular")
    command = [sys.executable, "-m", "derive", "generate", str(AL5D), "--out", str(out),
               "--targets", "numpy,casadi", "-q"]
    result = subprocess.run(command, capture_output=True, text=True, check=False,
                            cwd=Path(__file__).parents[1])
    modules = {}
    for target in ("numpy", "casadi"):
        path = out / "al5d" / f"kinematics_{target}.py"
        spec = importlib.util.spec_from_file_location(f"singular_al5d_{target}", path)
        modules[target] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(modules[target])
        modules[f"{target} text"] = path.read_text(encoding="utf-8")
    return result, modules


def test_generate_writes_everything_else_and_says_so_once(generated):
    result, modules = generated
    assert result.returncode == 0, result.stderr
    note = f"derive: note: al5d: {REASON}; forward_dynamics and forward_dynamics_derivatives left out\n"
    assert result.stderr.count(note) == 1 and result.stderr.count("derive: note:") == 1
    for target in ("numpy", "casadi"):
        module, text = modules[target], modules[f"{target} text"]
        for name in ("inverse_dynamics", "mass_matrix", "coriolis", "gravity", "friction",
                     "kinetic_energy", "potential_energy", "regressor", "base_regressor",
                     "inverse_dynamics_derivatives"):
            assert hasattr(module, name), (target, name)
        assert "forward_dynamics" not in text  # neither defined nor mentioned
        assert f"No forward dynamics: {REASON}." in module.__doc__


def pinocchio_model():
    pinocchio = pytest.importorskip("pinocchio")
    model = pinocchio.buildModelFromUrdf(str(AL5D))
    return pinocchio, model, model.createData()


def test_the_torques_and_mass_matrix_are_pinocchios(generated):
    """An independent oracle on the URDF itself: rnea and crba, the zero row at j4."""
    _, modules = generated
    pinocchio, model, data = pinocchio_model()
    rng = np.random.default_rng(28)
    for _ in range(5):
        q, qd, qdd = (rng.uniform(-1.5, 1.5, 4) for _ in range(3))
        expected_tau = pinocchio.rnea(model, data, q, qd, qdd)
        expected_m = pinocchio.crba(model, data, q)
        expected_m = np.triu(expected_m) + np.triu(expected_m, 1).T
        for target in ("numpy", "casadi"):
            module = modules[target]
            tau = np.asarray(module.inverse_dynamics(q, qd, qdd), dtype=float).reshape(-1)
            mass = np.asarray(module.mass_matrix(q), dtype=float).reshape(4, 4)
            # 1e-8 of the largest entry: derive snaps the file's rpy 3.141592653 to π,
            # Pinocchio takes it as written (a 6e-10 rad tilt)
            np.testing.assert_allclose(tau, expected_tau, rtol=0,
                                       atol=1e-8 * np.abs(expected_tau).max())
            np.testing.assert_allclose(mass, expected_m, rtol=0, atol=1e-8 * np.abs(expected_m).max())
            assert np.all(mass[3] == 0) and np.all(mass[:, 3] == 0)
            assert np.linalg.eigvalsh(mass[:3, :3]).min() > 0


def test_derive_verify_passes_and_says_why_it_skips_the_forward_dynamics(capsys):
    assert main(["verify", str(AL5D), "--samples", "4"]) == 0
    out = capsys.readouterr().out
    assert f"skipped: forward_dynamics: {REASON}" in out
    assert "forward_dynamics(inverse_dynamics)" not in out


@pytest.mark.skipif(not (shutil.which("cc") or shutil.which("gcc")), reason="no C compiler")
def test_the_compiled_functions_leave_it_out_too(compiled_cache, generated):
    robot = load_robot(AL5D)
    assert "forward_dynamics" not in routine_names(robot)
    assert "forward_dynamics_derivatives" not in routine_names(robot)
    compiled = compiled_functions(robot, compiled_cache)
    assert not hasattr(compiled, "forward_dynamics")
    assert not hasattr(compiled, "forward_dynamics_derivatives")
    q, qd, qdd = np.random.default_rng(3).uniform(-1, 1, (3, 4))
    np.testing.assert_allclose(compiled.inverse_dynamics(q, qd, qdd),
                               generated[1]["numpy"].inverse_dynamics(q, qd, qdd), atol=1e-12)
    derivatives = compiled.inverse_dynamics_derivatives(q, qd, qdd)
    assert len(derivatives) == 2
