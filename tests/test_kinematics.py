"""Derivation: symbolic form of the HSR, and both conventions, fixed rows, parameters, base
and tool against roboticstoolbox-python and against symbolic differentiation."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import derive
from derive.symbolic.kinematics import cross_product, derive_kinematics, matrix_product
from derive.model.robot import load_robot
from tests.conftest import DATA
from tests.oracles import full_configuration, moving_columns, toolbox_robot

TEST_ROBOTS = sorted((DATA / "robots").glob("*.toml"))


def import_file(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_hsr_frames_read_in_sums_of_angles():
    kin = derive_kinematics(load_robot("denso_hsr"))
    phi, theta, d1, psi = kin.q
    h02 = kin.transforms[1]
    assert h02[0, 0] == sp.cos(phi + theta)
    assert h02[0, 1] == sp.sin(phi + theta)
    assert sp.expand(h02[0, 3] - (205 * sp.cos(phi) + 275 * sp.cos(phi + theta))) == 0
    assert not any(
        isinstance(factor, sp.Mul) and len(factor.atoms(sp.cos, sp.sin)) > 1
        for entry in h02 for factor in sp.Add.make_args(entry)
    ), "H_0^2 must not contain products of separate sines and cosines"
    assert kin.transforms[2][2, 3] == 105 - d1
    assert kin.jacobian.shape == (6, 4)
    assert list(kin.jacobian[:, 2]) == [0, 0, -1, 0, 0, 0]  # prismatic column [z_2; 0]


@pytest.mark.parametrize("name", ["denso_hsr", *[path.stem if path.stem in ("odd_chain", "puma_like")
                                                  else pytest.param(path.stem, marks=pytest.mark.exhaustive)
                                                  for path in TEST_ROBOTS]])
def test_linear_jacobian_rows_are_the_derivative_of_the_position(name):
    path = name if name == "denso_hsr" else DATA / "robots" / f"{name}.toml"
    kin = derive_kinematics(load_robot(path))
    position = kin.transforms[-1][:3, 3]
    difference = position.jacobian(sp.Matrix(kin.q)) - kin.jacobian[:3, :]
    rng = np.random.default_rng(7)
    values = {**kin.parameter_values, **dict(zip(kin.q, rng.uniform(-1, 1, len(kin.q)), strict=True))}
    np.testing.assert_allclose(np.array(difference.evalf(subs=values), dtype=float), 0, atol=1e-9)


@pytest.fixture(scope="module")
def generated_test_robots(tmp_path_factory):
    out = tmp_path_factory.mktemp("generated")
    derive.generate(TEST_ROBOTS, out)
    return {
        path.stem: import_file(out / path.stem / "kinematics_numpy.py", f"_test_{path.stem}")
        for path in TEST_ROBOTS
    }


@pytest.mark.exhaustive  # its fixture derives every test robot; test_urdf checks them against Pinocchio
@pytest.mark.parametrize("path", [path for path in TEST_ROBOTS if load_robot(path).convention.is_dh],
                         ids=lambda path: path.stem)
def test_generated_module_matches_the_toolbox(path, generated_test_robots):
    robot = load_robot(path)
    module = generated_test_robots[robot.name]
    oracle = toolbox_robot(robot)
    rng = np.random.default_rng(11)
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, robot.dof)
        full = full_configuration(robot, q)
        np.testing.assert_allclose(module.forward(q), oracle.fkine(full).A, rtol=0, atol=1e-9)
        frames = np.array(oracle.fkine_all(full).A[1:])
        np.testing.assert_allclose(module.transforms(q)[:-1], frames[:-1], rtol=0, atol=1e-9)
        np.testing.assert_allclose(
            module.jacobian(q), oracle.jacob0(full)[:, moving_columns(robot)], rtol=0, atol=1e-9
        )


def test_matrix_and_cross_products_build_sympys_expressions():
    """The zero-skipping products give exactly SymPy's own expressions (same objects' values,
    structurally equal), so the generated code cannot change through them."""
    x, y, z = sp.symbols("x y z", real=True)
    rng = np.random.default_rng(5)
    atoms = [0, 0, 1, -1, sp.Rational(3, 7), sp.Float(0.3090169943749474, 17), x, sp.cos(y),
             sp.sin(x + y) * z, x * y - 2]
    for _ in range(50):
        left = sp.Matrix(4, 4, [atoms[k] for k in rng.integers(len(atoms), size=16)])
        right = sp.Matrix(4, 3, [atoms[k] for k in rng.integers(len(atoms), size=12)])
        product = matrix_product(left, right)
        assert product.shape == (4, 3)
        assert list(product) == list(left * right)
        a, b = left[:3, 0], left[:3, 1]
        assert list(cross_product(a, b)) == list(a.cross(b))
    with pytest.raises(ValueError, match="cannot multiply"):
        matrix_product(sp.eye(3), sp.eye(4))
