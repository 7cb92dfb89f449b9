"""Robot-file parameters passed at call time: the ``<name>_parametric`` functions.

Expected values come from roboticstoolbox-python models of robot files whose parameters are
rewritten to the values passed, from the closed form of the planar 2R arm, and from the
ordinary functions (which bake the file's values in) at the defaults.
"""

from __future__ import annotations

import re
from pathlib import Path
from types import ModuleType

import casadi
import numpy as np
import pytest

from derive.output.render import import_generated
from derive.model.robot import Robot, load_robot, parse_robot
from tests.conftest import REPO, committed_module
from tests.oracles import ToolboxOracle
from tests.test_library import assert_matches, configurations

ROUTINES = ("transforms", "forward", "jacobian", "twist")
WITH_PARAMETERS = {
    "planar_2r": REPO / "derive" / "robots" / "planar_2r.toml",
    "spong_scara": REPO / "derive" / "robots" / "spong_scara.toml",
    "odd_chain": REPO / "tests" / "data" / "robots" / "odd_chain.toml",
}


def modules(name: str) -> tuple[ModuleType, ModuleType]:
    """(NumPy, CasADi) modules: the committed ones for built-ins, rendered ones otherwise."""
    if name in ("planar_2r", "spong_scara"):
        return committed_module(name, "numpy"), committed_module(name, "casadi")
    robot = load_robot(WITH_PARAMETERS[name])
    return import_generated(robot, "numpy"), import_generated(robot, "casadi")


def with_parameter_values(path: Path, values: dict[str, float]) -> Robot:
    """The robot file at ``path`` with its [parameters] set to ``values`` (literal numbers)."""
    text = path.read_text()
    for name, value in values.items():
        text, count = re.subn(rf"(?m)^{name} = .*$", f"{name} = {value!r}", text)
        assert count == 1, name
    return parse_robot(text.encode(), str(path))


def casadi_call(function: casadi.Function, *arguments: np.ndarray) -> list[np.ndarray]:
    return [casadi.DM(result).full() for result in function.call(list(arguments))]


@pytest.mark.parametrize("name", [name if name != "odd_chain" else pytest.param(name, marks=pytest.mark.exhaustive)
                                  for name in sorted(WITH_PARAMETERS)])
def test_parametric_functions_at_the_defaults_equal_the_baked_ones(name):
    numeric, symbolic = modules(name)
    robot = load_robot(WITH_PARAMETERS[name])
    assert numeric.PARAMETER_NAMES == symbolic.PARAMETER_NAMES == tuple(
        parameter.name for parameter in robot.parameters)
    assert numeric.PARAMETER_DEFAULTS == symbolic.PARAMETER_DEFAULTS
    defaults = np.array(numeric.PARAMETER_DEFAULTS)
    rng = np.random.default_rng(7)
    q = configurations(robot, 12, rng)
    qd = rng.uniform(-1, 1, q.shape)
    for routine in ROUTINES:
        joints = (q, qd) if routine == "twist" else (q,)
        np.testing.assert_allclose(getattr(numeric, f"{routine}_parametric")(*joints, defaults),
                                   getattr(numeric, routine)(*joints), rtol=1e-12, atol=1e-9)
        single = tuple(array[0] for array in joints)
        np.testing.assert_allclose(
            casadi_call(getattr(symbolic, f"{routine}_parametric"), *single, defaults),
            casadi_call(getattr(symbolic, routine), *single), rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("name", [name if name != "odd_chain" else pytest.param(name, marks=pytest.mark.exhaustive)
                                  for name in sorted(WITH_PARAMETERS)])
def test_parametric_functions_match_the_toolbox_model_of_the_values_passed(name):
    numeric, symbolic = modules(name)
    rng = np.random.default_rng(11)
    for _ in range(3):
        values = {parameter: float(default * rng.uniform(0.5, 2.0))
                  for parameter, default in zip(numeric.PARAMETER_NAMES,
                                                numeric.PARAMETER_DEFAULTS, strict=True)}
        robot = with_parameter_values(WITH_PARAMETERS[name], values)
        oracle = ToolboxOracle(robot)
        params = np.array(list(values.values()))
        for q in configurations(robot, 5, rng):
            expected = oracle.transforms(q), oracle.jacobian(q)
            assert_matches(robot, numeric.transforms_parametric(q, params),
                           numeric.forward_parametric(q, params),
                           numeric.jacobian_parametric(q, params), *expected)
            transforms = np.array(casadi_call(symbolic.transforms_parametric, q, params))
            (forward,) = casadi_call(symbolic.forward_parametric, q, params)
            (jacobian,) = casadi_call(symbolic.jacobian_parametric, q, params)
            assert_matches(robot, transforms, forward, jacobian, *expected)
            qd = rng.uniform(-1, 1, robot.dof)
            twist = expected[1] @ qd  # ξ = J q̇ with the toolbox's J
            scale = 1 + np.abs(twist).max()
            for actual in (numeric.twist_parametric(q, qd, params),
                           casadi_call(symbolic.twist_parametric, q, qd, params)[0].ravel()):
                np.testing.assert_allclose(actual, twist, rtol=0, atol=1e-9 * scale)


def test_planar_2r_link_lengths_vary_across_a_batch():
    """Each configuration with its own (a1, a2): x = a1 cos θ1 + a2 cos(θ1 + θ2), and so on."""
    numeric = committed_module("planar_2r", "numpy")
    rng = np.random.default_rng(3)
    q = rng.uniform(-np.pi, np.pi, (50, 2))
    # The lengths a1, a2 vary; the masses and inertias (the file's other parameters) keep
    # their defaults, which forward ignores.
    assert numeric.PARAMETER_NAMES[:2] == ("a1", "a2")
    params = np.tile(numeric.PARAMETER_DEFAULTS, (50, 1))
    params[:, :2] = rng.uniform(0.1, 3.0, (50, 2))
    (a1, a2), (t1, t2) = params[:, :2].T, q.T
    position = numeric.forward_parametric(q, params)[:, :3, 3]
    np.testing.assert_allclose(position[:, 0], a1 * np.cos(t1) + a2 * np.cos(t1 + t2), atol=1e-12)
    np.testing.assert_allclose(position[:, 1], a1 * np.sin(t1) + a2 * np.sin(t1 + t2), atol=1e-12)
    np.testing.assert_allclose(position[:, 2], 0, atol=1e-12)
    # One length vector broadcast against the batch gives the same as repeating it.
    np.testing.assert_allclose(numeric.jacobian_parametric(q, params[0]),
                               numeric.jacobian_parametric(q, np.tile(params[0], (50, 1))))


def test_params_of_the_wrong_length_raise_naming_the_shape():
    numeric = committed_module("planar_2r", "numpy")
    count = len(numeric.PARAMETER_NAMES)
    with pytest.raises(ValueError, match=rf"params must have shape \({count},\) or \(\.\.\., {count}\)"):
        numeric.forward_parametric(np.zeros(2), np.ones(count + 1))
    with pytest.raises(TypeError, match="params must be a real numeric array"):
        numeric.forward_parametric(np.zeros(2), np.array(["a"] * count))


def test_robots_without_parameters_have_no_parametric_functions():
    for target in ("numpy", "casadi"):
        module = committed_module("denso_hsr", target)
        assert module.PARAMETER_NAMES == module.PARAMETER_DEFAULTS == ()
        assert not hasattr(module, "forward_parametric")
