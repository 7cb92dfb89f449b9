"""``--parametric``: every non-zero constant DH length becomes a parameter; the parametric
functions with other lengths equal roboticstoolbox-python's DHRobot with those lengths, and
an ``Opti`` study over the lengths (a calibration) recovers them."""

from __future__ import annotations

import dataclasses

import casadi
import numpy as np
import pytest

from derive.cli import main
from derive.check.oracles import toolbox_robot
from derive.model.robot import (
    RobotFileError,
    default_latex,
    dh_lengths,
    load_robot,
    with_length_parameters,
)
from tests.conftest import DATA
from tests.test_kinematics import import_file

PUMA_LIKE = DATA / "robots" / "puma_like.toml"


def with_values(robot, values):
    """The robot with its parameters set to ``values`` (the oracle's lengths)."""
    parameters = tuple(dataclasses.replace(p, value=value) for p, value in zip(robot.parameters, values, strict=True))
    return dataclasses.replace(robot, parameters=parameters)


def test_the_puma_lengths_become_named_parameters_with_the_file_values():
    robot = load_robot("puma560")
    parametric = with_length_parameters(robot)
    assert [p.name for p in parametric.parameters] == ["d1", "a2", "a3", "d3", "d4"]
    by_row = {joint.index: joint for joint in robot.joints}
    for parameter in parametric.parameters:
        field, row = parameter.name[0], int(parameter.name[1:])
        assert parameter.value == getattr(by_row[row], field) != 0
    assert parametric.source.command_argument == "puma560 --parametric"


def test_names_that_are_taken_get_a_suffix_and_the_joint_form_is_refused():
    hsr = with_length_parameters(load_robot("denso_hsr"))  # its prismatic joint is called d1
    assert [p.name for p in hsr.parameters] == ["a1", "d1_dh", "a2", "d2"]
    spong = load_robot("spong_scara")  # its lengths are parameters already
    assert with_length_parameters(spong) is spong
    with pytest.raises(RobotFileError, match="joint form"):
        with_length_parameters(load_robot(DATA / "robots" / "dyn_joint_form_mm.toml"))


def test_a_modified_table_names_its_lengths_as_craig_does_in_both_uses():
    """Craig's row i carries a_{i-1}: the Panda's a on rows 4 and 5 are a3 and a4 (Craig's
    table of the Panda), for --parametric and the write-up's symbols alike."""
    panda = load_robot("panda")
    rows = {joint.index: joint for joint in panda.joints}
    parametric = with_length_parameters(panda)
    a_names = [p.name for p in parametric.parameters if p.name.startswith("a")]
    assert a_names == [f"a{index - 1}" for index in sorted(rows) if rows[index].a != 0]
    assert a_names[:2] == ["a3", "a4"]
    lengths = dh_lengths(panda.convention, panda.joints)
    assert [length.name for length in lengths] == [p.name for p in parametric.parameters]
    assert [length.latex for length in lengths][:1] == [default_latex(lengths[0].name)]


@pytest.fixture(scope="module")
def generated_puma_like(tmp_path_factory):
    out = tmp_path_factory.mktemp("parametric")
    assert main(["generate", str(PUMA_LIKE), "--parametric", "--out", str(out),
                 "--targets", "numpy,casadi"]) == 0
    name = load_robot(PUMA_LIKE).name
    return (import_file(out / name / "kinematics_numpy.py", "puma_like_parametric_numpy"),
            import_file(out / name / "kinematics_casadi.py", "puma_like_parametric_casadi"))


def test_parametric_functions_with_other_lengths_equal_the_toolbox(generated_puma_like, rng, capsys):
    numeric, _ = generated_puma_like
    capsys.readouterr()
    robot = with_length_parameters(load_robot(PUMA_LIKE))
    assert numeric.PARAMETER_NAMES == tuple(p.name for p in robot.parameters)
    for _ in range(10):
        lengths = np.asarray(numeric.PARAMETER_DEFAULTS) * rng.uniform(0.5, 1.5, len(robot.parameters))
        oracle = toolbox_robot(with_values(robot, [float(x) for x in lengths]))
        q = rng.uniform(-2, 2, robot.dof)
        np.testing.assert_allclose(numeric.forward_parametric(q, lengths), oracle.fkine(q).A, atol=1e-12)
        np.testing.assert_allclose(numeric.jacobian_parametric(q, lengths), oracle.jacob0(q), atol=1e-12)
    # The ordinary functions keep the file's lengths.
    q = rng.uniform(-2, 2, robot.dof)
    np.testing.assert_allclose(numeric.forward(q), toolbox_robot(load_robot(PUMA_LIKE)).fkine(q).A, atol=1e-12)


def test_a_calibration_over_the_link_lengths_recovers_them(generated_puma_like, rng):
    numeric, symbolic = generated_puma_like
    robot = with_length_parameters(load_robot(PUMA_LIKE))
    true = np.asarray(numeric.PARAMETER_DEFAULTS) * rng.uniform(0.8, 1.2, len(robot.parameters))
    oracle = toolbox_robot(with_values(robot, [float(x) for x in true]))
    poses = [(q, oracle.fkine(q).A[:3, 3]) for q in rng.uniform(-2, 2, (12, robot.dof))]
    opti = casadi.Opti()
    lengths = opti.variable(len(true))
    opti.minimize(sum(casadi.sumsqr(symbolic.forward_parametric(q, lengths)[:3, 3] - p) for q, p in poses))
    opti.set_initial(lengths, numeric.PARAMETER_DEFAULTS)
    opti.solver("ipopt", {"expand": True, "print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                          "ipopt.tol": 1e-14})
    np.testing.assert_allclose(opti.solve().value(lengths), true, atol=1e-9)
