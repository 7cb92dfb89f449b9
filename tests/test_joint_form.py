"""The joint form (origin + axis rows) against the DH form it can rewrite, and its file rules.

A modified-DH row A_i = Rx(α) Tx(a) Rz(θ) Tz(d) is, in the joint form, a revolute joint about
z whose origin is Rx(α) Tx(a) Tz(d) (Tz commutes with the rotation about z), or, for a
prismatic row, a fixed row Rx(α) Tx(a) followed by a joint sliding along z with origin
Rz(θ). The same random arms written both ways (the DH one checked against the toolbox in
tests/test_dynamics.py) must give the same tool pose, Jacobian and dynamics.
"""

from __future__ import annotations

import math

import numpy as np
import sympy as sp
import pytest

from derive.output.render import import_generated
from derive.model.robot import RobotFileError, parse_robot

DH_FIELDS = ("theta", "d", "a", "alpha")


def random_rows(seed: int) -> list[dict]:
    """3–5 modified-DH rows with random lengths, twists, bodies; one prismatic (radians, m)."""
    rng = np.random.default_rng(seed)
    rows = []
    count = int(rng.integers(3, 6))
    prismatic = int(rng.integers(0, count))
    for index in range(count):
        kind = "prismatic" if index == prismatic else "revolute"
        row = {"name": f"j{index + 1}", "type": kind, "a": rng.uniform(0, 0.4),
               "alpha": float(rng.choice([0, math.pi / 2, -math.pi / 2, 0.7])),
               "mass": rng.uniform(0.5, 3), "com": rng.uniform(-0.1, 0.1, 3).tolist()}
        row["theta" if kind == "prismatic" else "d"] = rng.uniform(-0.3, 0.3)
        a, b, c = rng.uniform(0.05, 0.4, 3)  # a box's sides: a valid tensor
        principal = row["mass"] / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
        row["inertia"] = dict(zip(("xx", "yy", "zz"), principal.tolist(), strict=True))
        rows.append(row)
    return rows


def toml_value(value: object) -> str:
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{key} = {toml_value(item)}" for key, item in value.items()) + " }"
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(item) for item in value) + "]"
    if isinstance(value, str):
        return f'"{value}"'
    return repr(float(value))


def robot_text(name: str, convention: str, rows: list[dict]) -> str:
    lines = [f'name = "{name}"', f'convention = "{convention}"', 'angle_unit = "rad"',
             'length_unit = "m"']
    for row in rows:
        lines.append("[[joints]]")
        lines += [f"{key} = {toml_value(value)}" for key, value in row.items()]
    return "\n".join(lines) + "\n"


def joint_form_rows(rows: list[dict]) -> list[dict]:
    """The modified-DH ``rows`` rewritten in the joint form (see the module docstring)."""
    converted = []
    for row in rows:
        body = {key: row[key] for key in ("mass", "com", "inertia")}
        a, alpha = row["a"], row["alpha"]
        if row["type"] == "revolute":
            d = row["d"]
            origin = {"xyz": [a, -d * math.sin(alpha), d * math.cos(alpha)], "rpy": [alpha, 0, 0]}
            converted.append({"name": row["name"], "type": "revolute", "origin": origin,
                              "axis": [0, 0, 1], **body})
        else:
            converted.append({"name": f"{row['name']}_twist", "type": "fixed",
                              "origin": {"xyz": [a, 0, 0], "rpy": [alpha, 0, 0]}})
            converted.append({"name": row["name"], "type": "prismatic",
                              "origin": {"xyz": [0, 0, 0], "rpy": [0, 0, row["theta"]]},
                              "axis": [0, 0, 1], **body})
    return converted


@pytest.mark.parametrize("seed", [pytest.param(0, marks=pytest.mark.exhaustive), 1,
                                  pytest.param(2, marks=pytest.mark.exhaustive)])
def test_joint_form_reproduces_the_modified_dh_arm(seed):
    rows = random_rows(seed)
    dh = import_generated(parse_robot(robot_text("as_dh", "modified", rows).encode(), "dh.toml"))
    joints = import_generated(parse_robot(
        robot_text("as_joints", "joints", joint_form_rows(rows)).encode(), "joints.toml"))
    assert joints.DOF == dh.DOF and joints.JOINT_NAMES == dh.JOINT_NAMES
    rng = np.random.default_rng(seed + 10)
    for _ in range(4):
        q, qd, qdd = rng.uniform(-1, 1, (3, dh.DOF))
        np.testing.assert_allclose(joints.forward(q), dh.forward(q), atol=1e-12)
        np.testing.assert_allclose(joints.jacobian(q), dh.jacobian(q), atol=1e-12)
        scale = 1 + np.abs(dh.inverse_dynamics(q, qd, qdd)).max()
        np.testing.assert_allclose(joints.inverse_dynamics(q, qd, qdd),
                                   dh.inverse_dynamics(q, qd, qdd), atol=1e-10 * scale)
        np.testing.assert_allclose(joints.mass_matrix(q), dh.mass_matrix(q), atol=1e-10 * scale)
        np.testing.assert_allclose(joints.coriolis(q, qd), dh.coriolis(q, qd), atol=1e-10 * scale)


@pytest.mark.exhaustive
def test_a_flipped_axis_turns_the_other_way():
    """axis = [0, 0, -1] (the toolbox's flip) is the same joint with q negated."""
    rows = random_rows(5)
    converted = joint_form_rows(rows)
    flipped = [dict(row, axis=[0, 0, -1]) if row["type"] == "revolute" else row for row in converted]
    plain = import_generated(parse_robot(robot_text("plain", "joints", converted).encode(), "a.toml"))
    turned = import_generated(parse_robot(robot_text("turned", "joints", flipped).encode(), "b.toml"))
    sign = np.array([-1.0 if kind == "revolute" else 1.0 for kind in plain.JOINT_TYPES])
    q = np.random.default_rng(6).uniform(-1, 1, plain.DOF)
    np.testing.assert_allclose(turned.forward(q), plain.forward(sign * q), atol=1e-12)
    np.testing.assert_allclose(turned.jacobian(q), plain.jacobian(sign * q) * sign, atol=1e-12)


def joint_form_file(row_text: str) -> bytes:
    return ('name = "arm"\nconvention = "joints"\n[[joints]]\nname = "q1"\n' + row_text).encode()


@pytest.mark.parametrize(("row", "message"), [
    ('type = "revolute"\nd = 0.1\naxis = [0, 0, 1]\n', "field 'd': a DH field"),
    ('type = "revolute"\naxis = [0, 0, 0]\n', "expected a non-zero direction"),
    ('type = "revolute"\naxis = [0, 1]\n', "field 'axis': expected [x, y, z]"),
    ('type = "revolute"\norigin = { xyz = [0, 0], rpy = [0, 0, 0] }\n', "field 'origin': field 'xyz'"),
    ('type = "revolute"\norigin = { xyz = [0, 0, 1], turn = 1 }\n', "unknown field 'turn'"),
    ('type = "revolute"\naxis = ["nan", 0, 1]\n', "field 'axis'"),
])
def test_joint_form_errors_name_the_row_and_field(row, message):
    with pytest.raises(RobotFileError) as error:
        parse_robot(joint_form_file(row), "arm.toml")
    assert message in str(error.value) and "joint 1 (q1)" in str(error.value)


def test_a_dh_row_with_an_origin_is_refused():
    text = b'name = "arm"\n[[joints]]\nname = "q1"\ntype = "revolute"\nd = 0\na = 1\nalpha = 0\naxis = [0, 0, 1]\n'
    with pytest.raises(RobotFileError, match="'axis' belongs to the joint form"):
        parse_robot(text, "arm.toml")


def test_a_non_unit_axis_is_normalised_and_noted():
    robot = parse_robot(joint_form_file('type = "revolute"\naxis = [0, 3, 4]\n'), "arm.toml")
    assert [float(value) for value in robot.joints[0].axis] == pytest.approx([0, 0.6, 0.8])
    assert robot.notes == ("joint 1 (q1): axis [0, 3, 4] normalised to unit length",)


def test_decimal_radians_near_multiples_of_pi_over_12_are_snapped_and_noted():
    """The toolbox writes alpha = 1.5707963267948966; people write 1.5707963. Both become π/2
    (exact trigonometry), only the second is worth a note; 0.7 stays 0.7."""
    text = (b'name = "arm"\nangle_unit = "rad"\n'
            b'[[joints]]\nname = "q1"\ntype = "revolute"\nd = 0\na = 1\nalpha = 1.5707963267948966\n'
            b'[[joints]]\nname = "q2"\ntype = "revolute"\nd = 0\na = 1\nalpha = -1.5707963\n'
            b'[[joints]]\nname = "q3"\ntype = "revolute"\nd = 0\na = 1\nalpha = 0.7\noffset = 3.14159265\n')
    robot = parse_robot(text, "arm.toml")
    assert [joint.alpha for joint in robot.joints][:2] == [sp.pi / 2, -sp.pi / 2]
    assert robot.joints[2].alpha == sp.Rational(7, 10) and robot.joints[2].offset == sp.pi
    assert robot.notes == ("joint 2 (q2): field 'alpha': -1.5707963 snapped to -pi/2",
                           "joint 3 (q3): field 'offset': 3.14159265 snapped to pi")
