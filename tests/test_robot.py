"""Loader: the built-in HSR as the seed's DH table, and clear errors for bad robot files."""

from __future__ import annotations

from pathlib import Path

import pytest
import sympy as sp

from derive.model.expression import ExpressionError, parse_expression
from derive.model.robot import (
    Convention,
    JointType,
    RobotFileError,
    builtin_robot_names,
    load_robot,
    parse_robot,
)

HEADER = 'name = "arm"\nangle_unit = "deg"\n'
GOOD_JOINT = '[[joints]]\nname = "q1"\ntype = "revolute"\nd = 1\na = 2\nalpha = 90\n'


def test_builtin_hsr_is_the_seed_table():
    robot = load_robot("denso_hsr")
    assert "denso_hsr" in builtin_robot_names()
    assert robot.convention is Convention.STANDARD and robot.length_unit == "mm"
    assert [j.name for j in robot.joints] == ["phi", "theta", "d1", "psi"]
    assert [j.type for j in robot.joints] == [
        JointType.REVOLUTE, JointType.REVOLUTE, JointType.PRISMATIC, JointType.REVOLUTE]
    assert [(j.theta, j.d, j.a, j.alpha) for j in robot.joints] == [
        (None, 146, 205, 0), (None, -41, 275, sp.pi), (0, None, 0, 0), (None, 0, 0, 0)]
    assert [j.latex for j in robot.joints] == [r"\phi", r"\theta", "d_{1}", r"\psi"]
    assert robot.source.path == "derive/robots/denso_hsr.toml" and len(robot.source.sha256) == 64


def test_degrees_become_exact_radians_and_parameters_stay_symbols():
    robot = parse_robot((
        'name = "arm"\n[parameters]\nl1 = 0.4318\nl2 = "2 * l1"\n'
        '[[joints]]\nname = "q1"\ntype = "revolute"\nd = "l2"\na = 0\nalpha = -90\n'
        "offset = 45\nlimits = [-170, 170]\n"
    ).encode(), "arm.toml")
    (joint,) = robot.joints
    l1, l2 = (p.symbol for p in robot.parameters)
    assert robot.parameters[0].value == sp.Rational(2159, 5000)
    assert robot.parameters[1].value == sp.Rational(2159, 2500)
    assert joint.d == l2 and joint.alpha == -sp.pi / 2 and joint.offset == sp.pi / 4
    assert joint.limits == pytest.approx((-170 * 3.141592653589793 / 180, 170 * 3.141592653589793 / 180))


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("name = ", "not valid TOML"),
        ('title = "x"\n' + GOOD_JOINT, "field 'name': missing"),
        ('name = "Arm"\n' + GOOD_JOINT, "expected a robot name matching [a-z][a-z0-9_]*"),
        (HEADER + 'convention = "craig"\n' + GOOD_JOINT, "field 'convention': expected one of 'standard', 'modified'"),
        (HEADER, "[[joints]]: missing"),
        (HEADER + "joints = []\n", "expected at least one joint"),
        (HEADER + GOOD_JOINT.replace("revolute", "spherical"), "joint 1 (q1): field 'type': expected one of"),
        (HEADER + GOOD_JOINT + "theta = 3\n", "joint 1 (q1): field 'theta': a revolute joint's theta is its variable"),
        (HEADER + GOOD_JOINT.replace("revolute", "prismatic").replace("d = 1", "theta = 0\nd = 1"), "field 'd': a prismatic joint's d is its variable"),
        (HEADER + GOOD_JOINT.replace("a = 2\n", ""), "joint 1 (q1): field 'a': missing"),
        (HEADER + GOOD_JOINT.replace("a = 2", 'a = [2]'), "field 'a': expected a number"),
        (HEADER + GOOD_JOINT.replace("a = 2", "a = true"), "field 'a': expected a number"),
        (HEADER + GOOD_JOINT.replace("a = 2", "a = nan"), "field 'a': expected a finite number"),
        (HEADER + GOOD_JOINT.replace("a = 2", "a = inf"), "field 'a': expected a finite number"),
        (HEADER + GOOD_JOINT.replace("a = 2", 'a = "__import__(\'os\')"'), "field 'a': unexpected character"),
        (HEADER + GOOD_JOINT.replace("a = 2", 'a = "l9 + 1"'), "field 'a': unknown name 'l9'"),
        (HEADER + GOOD_JOINT.replace("alpha = 90", 'alpha = "pi/2"'), "'pi' is only allowed when angle_unit"),
        (HEADER + GOOD_JOINT + GOOD_JOINT, "joint 2 (q1): field 'name': expected a unique name"),
        (HEADER + GOOD_JOINT.replace('"q1"', '"lambda"'), "not a Python keyword"),
        (HEADER + GOOD_JOINT.replace('"q1"', '"print"'), "not a Python builtin"),
        (HEADER + GOOD_JOINT.replace('"q1"', '"qd"'), "not used by derive itself"),
        (HEADER + GOOD_JOINT.replace('"q1"', '"_t0"'), "an ASCII identifier"),
        (HEADER + GOOD_JOINT.replace('"q1"', '"q1; import os"'), "an ASCII identifier"),
        (HEADER + "[parameters]\nq1 = 3\n" + GOOD_JOINT, "expected a unique name, 'q1' is already a parameter"),
        (HEADER + GOOD_JOINT + "limits = [10, -10]\n", "field 'limits': expected low < high"),
        (HEADER + GOOD_JOINT + 'latex = "\\\\input{x}"\n', "field 'latex': expected one symbol"),
        (HEADER + 'title = "a\\nb"\n' + GOOD_JOINT, "field 'title': expected one line"),
        (HEADER + GOOD_JOINT.replace("a = 2", 'a = "' + "(" * 40 + "1" + ")" * 40 + '"'), "levels of nesting"),
        (HEADER + GOOD_JOINT.replace("a = 2", 'a = "2 ** 100"'), "exponent of magnitude at most 64"),
        (HEADER + GOOD_JOINT.replace("a = 2", "lenght = 2"), "unknown field 'lenght'"),
        (HEADER + '[dynamics]\nillustrative = "yes"\n' + GOOD_JOINT,
         "[dynamics]: field 'illustrative': expected true or false, got 'yes'"),
        (HEADER + '[[joints]]\nname = "f"\ntype = "fixed"\ntheta = 0\nd = 0\na = 1\nalpha = 0\n', "at least one revolute or prismatic joint"),
    ],
)
def test_bad_files_raise_one_clear_error(text, fragment):
    with pytest.raises(RobotFileError) as error:
        parse_robot(text.encode(), "bad.toml")
    message = str(error.value)
    assert message.startswith("bad.toml: ")
    assert fragment in message
    assert "\n" not in message


@pytest.mark.parametrize("value", ["pi/2", "1 + 2", "a1 * 2"])
def test_an_unquoted_expression_gets_the_hint_that_expressions_are_strings(value):
    text = HEADER.replace("deg", "rad") + GOOD_JOINT.replace("alpha = 90", f"alpha = {value}")
    with pytest.raises(RobotFileError) as error:
        parse_robot(text.encode(), "bad.toml")
    assert str(error.value).startswith("bad.toml: not valid TOML (")
    assert str(error.value).endswith('; an expression is written as a quoted string, e.g. alpha = "pi/2"')


def test_other_toml_errors_get_no_expression_hint():
    with pytest.raises(RobotFileError) as error:
        parse_robot(b'name = "arm"\nname = "again"\n', "bad.toml")
    assert "not valid TOML" in str(error.value) and "quoted string" not in str(error.value)


def test_too_many_joints_and_too_large_files_are_refused():
    with pytest.raises(RobotFileError, match="at most 64 joints"):
        parse_robot((HEADER + "".join(GOOD_JOINT.replace("q1", f"q{i}") for i in range(65))).encode(), "big.toml")
    with pytest.raises(RobotFileError, match="at most 1048576 bytes"):
        parse_robot(b"#" * (1 << 20 + 1), "huge.toml")


@pytest.mark.parametrize(
    "text, expected",
    [
        ("1 + 2 * 3", 7),
        ("2 ** 3 ** 2", 512),  # right associative, as in Python
        ("-2 ** 2", -4),
        ("(1 + 2) * 3 / 4", sp.Rational(9, 4)),
        ("sqrt(2) * sqrt(2)", 2),
        ("cos(0) + sin(0)", 1),
        ("1.5e3", 1500),
        ("0.1 + 0.2", sp.Rational(3, 10)),
    ],
)
def test_expression_grammar(text, expected):
    assert parse_expression(text, {}, allow_pi=False) == expected


def test_expression_with_pi_and_parameters():
    a = sp.Symbol("a")
    assert parse_expression("pi / 2 + a", {"a": a}, allow_pi=True) == sp.pi / 2 + a


@pytest.mark.parametrize("text", ["", "1 +", "(1", "1)", "2 3", "a.b", "x[0]", "1 if 1 else 2", "'s'", "1/0", "f(1)"])
def test_expressions_outside_the_grammar_are_refused(text):
    with pytest.raises(ExpressionError):
        parse_expression(text, {}, allow_pi=False)


def test_the_earlier_path_exports_what_other_stages_import():
    import derive.model.robot as model_robot
    import derive.robot

    assert derive.robot is model_robot
    for name in ("AngleUnit", "Body", "Convention", "FileKindError", "GENERATED_NAMES", "IDENTIFIER",
                 "Joint", "JointType", "LATEX_SYMBOL", "MAX_FILE_BYTES", "Placement", "ROBOT_NAME",
                 "Robot", "RobotFileError", "builtin_robot_names", "default_latex", "describe_robot",
                 "dh_lengths", "load_robot", "parse_robot", "parse_urdf", "read_regular_file",
                 "with_length_parameters", "without_inertial_data"):
        assert hasattr(model_robot, name), name


def test_drive_fields_are_si_and_the_velocity_limit_is_in_file_units():
    """A mm file: motor inertia and friction are read as written (SI), the velocity limit of
    a prismatic joint in mm/s, as the README's dynamics fields say."""
    robot = parse_robot((
        'name = "slide"\nlength_unit = "mm"\n[[joints]]\nname = "s"\ntype = "prismatic"\n'
        "theta = 0\na = 0\nalpha = 0\nmass = 1\ncom = [0, 0, 0]\n"
        "inertia = { xx = 1, yy = 1, zz = 1 }\nmotor_inertia = 2e-4\nviscous_friction = 1e-3\n"
        "coulomb_friction = [0.4, -0.4]\nvelocity_limit = 250\neffort_limit = 80\n"
    ).encode(), "slide.toml")
    (joint,) = robot.joints
    assert joint.drive.motor_inertia == sp.Rational(2, 10000)
    assert joint.drive.viscous_friction == sp.Rational(1, 1000)
    assert joint.velocity_limit == 250 and joint.effort_limit == 80
    page = (Path(__file__).parents[1] / "docs" / "robot-files.md").read_text()
    assert "`motor_inertia`, `viscous_friction` and `coulomb_friction` are SI in every\nfile" in page
    assert "`velocity_limit` is in\nthe file's units" in page
