"""``derive verify``: passes on built-in robots, lists every pair, fails on a broken module,
skips missing oracles, and rejects bad input; a URDF robot against Pinocchio on its original
file (the toolbox skipped: no DH table), a joint-form robot file against its export."""

from __future__ import annotations

import math
import re
import sys

import numpy as np
import pytest

import derive.check.verify
from derive.cli import main
from derive.model.robot import load_robot
from derive.check.verify import Comparison, arm_size, random_configurations
from tests.test_urdf import small_robot

PAIRS = ["numpy vs symbolic", "casadi vs symbolic", "roboticstoolbox vs symbolic",
         "pinocchio (URDF) vs symbolic"]


def table_rows(output: str) -> dict[tuple[str, str], str]:
    """(pair, quantity) → result, parsed from the printed table."""
    rows = {}
    for line in output.splitlines():
        cells = re.split(r"\s{2,}", line)  # columns are padded, cells hold single spaces
        if len(cells) == 5 and cells[-1] in ("OK", "FAIL"):
            rows[(cells[0], cells[1])] = cells[-1]
    return rows


@pytest.mark.parametrize("name", ["denso_hsr", pytest.param("panda", marks=pytest.mark.exhaustive)])
def test_builtin_robots_pass_and_every_pair_is_listed(name, capsys):
    assert main(["verify", name, "--samples", "8"]) == 0
    output = capsys.readouterr().out
    rows = table_rows(output)
    quantities = ("transforms", "forward", "jacobian")
    expected = {(pair, quantity) for pair in PAIRS for quantity in quantities}
    expected |= {("finite differences vs symbolic", "jacobian v"),
                 ("finite differences vs symbolic", "jacobian omega")}
    if load_robot(name).has_dynamics:
        expected |= dynamics_rows()
    assert set(rows) == expected
    assert set(rows.values()) == {"OK"}
    assert "8 configurations within limits" in output and "skipped" not in output
    assert f"OK: all {len(expected)} comparisons within tolerance" in output


def change_the_modules(monkeypatch, change) -> None:
    """Make ``derive.check.verify`` see its generated modules (target → module) after ``change``."""
    render = derive.check.verify.import_targets

    def changed(robot, targets):
        modules = render(robot, targets)
        change(modules)
        return modules

    monkeypatch.setattr(derive.check.verify, "import_targets", changed)


def test_a_broken_jacobian_fails(monkeypatch, capsys):
    def broken(modules):
        jacobian = modules["numpy"].jacobian
        modules["numpy"].jacobian = lambda q: jacobian(q) * (1 + 1e-6)

    change_the_modules(monkeypatch, broken)
    assert main(["verify", "planar_2r", "--samples", "5"]) == 1
    output = capsys.readouterr().out
    failed = {key for key, result in table_rows(output).items() if result == "FAIL"}
    assert failed == {("numpy vs symbolic", "jacobian")}
    assert re.search(r"FAIL: 1 of \d+ comparisons beyond tolerance", output)


def test_missing_oracles_are_skipped(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pinocchio", None)  # import pinocchio raises ImportError
    assert main(["verify", "planar_2r", "--samples", "3"]) == 0
    output = capsys.readouterr().out
    assert "skipped: pinocchio (URDF): not installed" in output
    assert not any(pair.startswith("pinocchio") for pair, _ in table_rows(output))


def test_a_length_unit_urdf_cannot_express_skips_pinocchio():
    result = derive.check.verify.verify(small_robot("in"), samples=3)
    assert result.ok
    (reason,) = result.skipped
    assert reason.startswith("pinocchio (URDF): small.toml: field 'length_unit'")


def test_bad_input_exits_2(capsys):
    assert main(["verify", "no_such_robot"]) == 2
    assert "no built-in robot" in capsys.readouterr().err
    for samples in ("0", "-3", "many"):
        with pytest.raises(SystemExit) as exit_info:
            main(["verify", "planar_2r", "--samples", samples])
        assert exit_info.value.code == 2


def test_nan_is_a_failure():
    assert not Comparison("a vs b", "forward", math.nan, 1e-9).ok
    assert Comparison("a vs b", "forward", 1e-9, 1e-9).ok


def test_configurations_respect_limits_and_arm_size():
    robot = small_robot("mm")  # a = 250, d = 100, tool 50 mm, prismatic limit 200 mm
    assert arm_size(robot) == 250 + 100 + 200 + 50
    q = random_configurations(robot, 500, np.random.default_rng(1))
    assert np.all(np.abs(q[:, 0]) <= math.pi / 2) and np.all((q[:, 1] >= -20) & (q[:, 1] <= 200))
    hsr = load_robot("denso_hsr")  # no limits: [-pi, pi] and [-L, L] for the prismatic joint
    q = random_configurations(hsr, 500, np.random.default_rng(1))
    assert np.all(np.abs(q[:, [0, 1, 3]]) <= math.pi) and np.abs(q[:, 2]).max() > math.pi
    assert np.all(np.abs(q[:, 2]) <= arm_size(hsr))


# -- dynamics --------------------------------------------------------------------------------

DYNAMICS_PAIRS = [f"{module} vs {oracle}" for module in ("numpy", "casadi")
                  for oracle in ("roboticstoolbox", "pinocchio (URDF)")]
DYNAMICS_QUANTITIES = ["inverse_dynamics", "mass_matrix", "coriolis", "gravity", "friction",
                       "forward_dynamics"]
IDENTITIES = ["M = d tau / d qdd", "C qd + g = tau(q, qd, 0) - friction",
              "forward_dynamics(inverse_dynamics) = qdd", "Mdot - 2C skew-symmetric",
              "kinetic_energy = (s qd)' M (s qd) / 2", "gravity = d potential_energy / d (s q)"]


def dynamics_robot():
    from tests.test_dynamics_oracles import units_robot

    return units_robot("mm")  # 2 DOF, a prismatic joint in mm, drives, friction, payload


def dynamics_rows() -> set[tuple[str, str]]:
    """(pair, quantity) of every dynamics row ``derive verify`` prints."""
    expected = {(pair, quantity) for pair in DYNAMICS_PAIRS
                for quantity in [*DYNAMICS_QUANTITIES, "SI_SCALE"]}
    expected |= {("roboticstoolbox vs pinocchio (URDF)", quantity)
                 for quantity in DYNAMICS_QUANTITIES}
    expected |= {(f"{module} (identity)", identity) for module in ("numpy", "casadi")
                 for identity in IDENTITIES}
    return expected


def test_a_robot_with_dynamics_lists_every_dynamics_row():
    result = derive.check.verify.verify(dynamics_robot(), samples=4)
    output = result.table()
    rows = table_rows(output)
    assert dynamics_rows() <= set(rows)
    assert set(rows.values()) == {"OK"}, output
    assert result.ok and "skipped" not in output and "note" not in output


def test_a_friction_with_the_toolbox_sign_fails(monkeypatch):
    def broken(modules):
        friction = modules["numpy"].friction
        modules["numpy"].friction = lambda qd: -friction(qd)

    change_the_modules(monkeypatch, broken)
    result = derive.check.verify.verify(dynamics_robot(), samples=4)
    failed = {(c.pair, c.quantity) for c in result.comparisons if not c.ok}
    assert failed == {("numpy vs roboticstoolbox", "friction"),
                      ("numpy vs pinocchio (URDF)", "friction"),
                      ("numpy (identity)", "C qd + g = tau(q, qd, 0) - friction")}


def test_modules_without_dynamics_are_noted_and_the_oracles_still_compared(monkeypatch):
    def kinematics_only(modules):
        del modules["numpy"].inverse_dynamics
        del modules["casadi"].inverse_dynamics

    change_the_modules(monkeypatch, kinematics_only)
    result = derive.check.verify.verify(dynamics_robot(), samples=3)
    output = result.table()
    assert result.ok
    assert "note: dynamics of the numpy module not checked: it defines no inverse_dynamics" \
        in output
    pairs = {pair for pair, _ in table_rows(output)}
    assert "roboticstoolbox vs pinocchio (URDF)" in pairs
    assert not any(pair.startswith(("numpy vs r", "numpy vs p", "casadi vs r", "casadi vs p",
                                    "numpy (", "casadi (")) for pair in pairs)


def test_dynamics_without_pinocchio_compares_the_toolbox(monkeypatch):
    monkeypatch.setitem(sys.modules, "pinocchio", None)
    result = derive.check.verify.verify(dynamics_robot(), samples=3)
    pairs = {c.pair for c in result.comparisons}
    assert result.ok and {"numpy vs roboticstoolbox", "casadi vs roboticstoolbox"} <= pairs
    assert not any("pinocchio" in pair for pair in pairs)


def test_a_kinematic_robot_has_no_dynamics_rows():
    result = derive.check.verify.verify(small_robot("mm"), samples=2)
    assert {c.quantity for c in result.comparisons}.isdisjoint(DYNAMICS_QUANTITIES)
    assert not result.notes


# -- URDF input and the joint form ---------------------------------------------------------

# A stand (joints above the chain's --base), a rotated base link, angles written as people
# write them (1.5707963 is snapped to pi/2) and a side branch with mass (a camera, merged).
URDF = """<robot name="stand arm">
  <link name="floor"/>
  <link name="stand"><inertial><mass value="5"/>
    <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <link name="mount"/>
  <link name="upper"><inertial><origin xyz="0.1 0 0.02"/><mass value="1.5"/>
    <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="fore"><inertial><origin xyz="0.12 0.01 0" rpy="0 0.3 0"/><mass value="0.8"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.006" iyz="0" izz="0.006"/></inertial></link>
  <link name="camera"><inertial><origin xyz="0 0 0.03"/><mass value="0.2"/>
    <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0001"/></inertial></link>
  <link name="hand"><inertial><mass value="0.3"/>
    <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0002"/></inertial></link>
  <joint name="lift" type="prismatic"><parent link="floor"/><child link="stand"/>
    <axis xyz="0 0 1"/><limit lower="0" upper="0.5" effort="100" velocity="0.2"/></joint>
  <joint name="tilt" type="fixed"><parent link="stand"/><child link="mount"/>
    <origin xyz="0 0 0.8" rpy="0.4 -1.5707963 0"/></joint>
  <joint name="shoulder" type="revolute"><parent link="mount"/><child link="upper"/>
    <origin xyz="0 0 0.05" rpy="0 0 0.2"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="20" velocity="2"/></joint>
  <joint name="elbow" type="continuous"><parent link="upper"/><child link="fore"/>
    <origin xyz="0.25 0 0" rpy="1.5707963 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="camera_mount" type="fixed"><parent link="upper"/><child link="camera"/>
    <origin xyz="0.1 0 0.05" rpy="0 0 0.5"/></joint>
  <joint name="wrist" type="revolute"><parent link="fore"/><child link="hand"/>
    <origin xyz="0.2 0 0" rpy="0 0.5 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="5" velocity="3"/></joint>
</robot>
"""


def test_a_urdf_robot_is_verified_against_pinocchio_on_the_original_file(tmp_path, capsys):
    path = tmp_path / "stand_arm.urdf"
    path.write_text(URDF)
    assert main(["verify", str(path), "--base", "mount", "--tip", "hand", "--samples", "4"]) == 0
    output = capsys.readouterr().out
    rows = table_rows(output)
    pinocchio_rows = {key for key in rows if "pinocchio" in key[0]}
    assert {("pinocchio (URDF) vs symbolic", "jacobian"),
            ("numpy vs pinocchio (URDF)", "inverse_dynamics")} <= pinocchio_rows
    assert set(rows.values()) == {"OK"} and not any("roboticstoolbox" in key[0] for key in rows)
    assert "3 DOF, joint form" in output
    assert ('skipped: roboticstoolbox: a DHRobot needs a DH table; this robot is in the joint '
            'form (convention = "joints")') in output
    assert (f"note: pinocchio (URDF) reads the original URDF {path} (the joints off the chain "
            "locked at 0; the chain's 1 snapped angle as derive reads them)") in output


@pytest.mark.exhaustive
def test_a_urdf_that_changed_since_it_was_loaded_skips_pinocchio(tmp_path):
    path = tmp_path / "stand_arm.urdf"
    path.write_text(URDF)
    robot = load_robot(path, base="mount", tip="hand")
    path.write_text(URDF.replace('"0.25 0 0"', '"0.26 0 0"'))
    result = derive.check.verify.verify(robot, samples=2)
    assert result.ok
    assert f"pinocchio (URDF): {path}: the file changed since the robot was loaded" in result.skipped
    assert not any("pinocchio" in c.pair for c in result.comparisons)


@pytest.mark.exhaustive
def test_a_joint_form_robot_file_is_verified_against_its_export():
    from tests.test_urdf import joint_form_robot

    result = derive.check.verify.verify(joint_form_robot(), samples=3)
    pairs = {c.pair for c in result.comparisons}
    assert result.ok, result.table()
    assert {"pinocchio (URDF) vs symbolic", "numpy vs pinocchio (URDF)"} <= pairs
    assert not any("roboticstoolbox" in pair for pair in pairs)
    assert not result.notes  # Pinocchio reads the export: no note about an original URDF


def test_the_arm_size_of_the_joint_form_counts_its_origins():
    from tests.test_urdf import joint_form_robot

    robot = joint_form_robot()  # origins 120, 50, 250, 15 mm; base 10, -20, 30; tool 80
    expected = 120 + math.hypot(30, 40) + 250 + 15 + math.hypot(10, 20, 30) + 80 + 150 + 20
    assert arm_size(robot) == pytest.approx(expected, rel=1e-12)
