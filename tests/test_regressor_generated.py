"""The regressor and base parameters of the committed generated modules (NumPy, CasADi and
compiled): τ = regressor @ π against the modules' own ``inverse_dynamics`` and against tools
that share only the robot file with derive (roboticstoolbox-python's ``rne`` at the file's
π, Pinocchio's ``rnea`` and, for random π, ``computeJointTorqueRegressor``), the base
regressor against the regressor for random π, and the batching rules of the other
functions."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

from derive.check.oracles import pinocchio_dynamics, toolbox_dynamics
from derive.check.verify import random_configurations
from derive.model.robot import JointType, Robot, builtin_robot_names, load_robot
from tests.conftest import committed_module
from tests.test_regressor import _pinocchio_frame_maps

ROBOTS = [name for name in builtin_robot_names() if load_robot(name).has_dynamics]
RTOL = 1e-10
# The independent tools on small arms of both kinds in the default run (a vertical
# prismatic joint in mm, [parameters] in the masses, a SCARA), the six-joint arms as well
# in the exhaustive one.
ORACLE_ROBOTS = ["planar_2r", "denso_hsr", "spong_scara",
                 *(pytest.param(name, marks=pytest.mark.exhaustive)
                   for name in ("puma560", "stanford_arm", "ur5", "panda"))]


def close(actual: np.ndarray, expected: np.ndarray, rtol: float = RTOL) -> None:
    """Relative to the largest expected magnitude (at least 1)."""
    assert actual.shape == expected.shape
    scale = max(1.0, float(np.max(np.abs(expected), initial=0.0)))
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rtol * scale)


def batch(robot: Robot, shape: tuple[int, ...], seed: int = 7) -> tuple[np.ndarray, ...]:
    """(q, q̇, q̈) of ``shape`` + (DOF,), the file's units, within the limits; SI rates ±1
    (prismatic ±0.5 m/s); each joint at rest (its Coulomb columns 0) in every fourth state,
    so that those columns differ from a constant one (a vertical prismatic joint's gravity)."""
    rng = np.random.default_rng(seed)
    count = int(np.prod(shape))
    scale = np.array(committed_module(robot.name).SI_SCALE)
    prismatic = np.array([joint.type is JointType.PRISMATIC for joint in robot.moving_joints])
    q = random_configurations(robot, count, rng)
    qd = rng.uniform(-1, 1, q.shape) * np.where(prismatic, 0.5, 1.0) / scale
    qdd = rng.uniform(-2, 2, q.shape) / scale
    for k in range(robot.dof):
        qd[-k % 4::4, k] = 0.0
    return tuple(x.reshape(*shape, robot.dof) for x in (q, qd, qdd))


@pytest.fixture(scope="module", params=ROBOTS)
def generated(request):
    return load_robot(request.param), committed_module(request.param)


# -- the constants ---------------------------------------------------------------------------


def test_constants_name_pi_and_the_base_parameters(generated):
    robot, module = generated
    names, pi = module.DYNAMIC_PARAMETER_NAMES, module.DYNAMIC_PARAMETERS
    assert len(names) == len(set(names)) == 14 * robot.dof == pi.shape[0]
    assert names[:10] == ("m1", "mx1", "my1", "mz1", "XX1", "XY1", "YY1", "XZ1", "YZ1", "ZZ1")
    assert names[10 * robot.dof:10 * robot.dof + 4] == ("Ia1", "fv1", "fcp1", "fcn1")
    base_names, beta = module.BASE_PARAMETER_NAMES, module.BASE_PARAMETERS
    assert len(base_names) == len(set(base_names)) == beta.shape[0] < len(names)
    assert all(name.rstrip("R") in names for name in base_names)
    assert pi.dtype == beta.dtype == np.float64
    assert not pi.flags.writeable and not beta.flags.writeable
    # the masses, SI: the file's bodies of each moving joint (no fixed rows in the built-ins)
    masses = [float(joint.body.mass.xreplace(_defaults(robot))) if joint.body else 0.0
              for joint in robot.moving_joints]
    if robot.payload is not None:
        masses[-1] += float(robot.payload.mass)
    np.testing.assert_allclose(pi[:10 * robot.dof:10], masses, rtol=1e-15)


def _defaults(robot: Robot) -> dict:
    return {parameter.symbol: parameter.value for parameter in robot.parameters}


# -- τ = Y π -----------------------------------------------------------------------------


def test_regressor_times_the_files_pi_is_inverse_dynamics(generated):
    robot, module = generated
    q, qd, qdd = batch(robot, (3, 4))
    y = module.regressor(q, qd, qdd)
    assert y.shape == (3, 4, robot.dof, 14 * robot.dof)
    close(y @ module.DYNAMIC_PARAMETERS, module.inverse_dynamics(q, qd, qdd))
    close(module.base_regressor(q, qd, qdd) @ module.BASE_PARAMETERS,
          module.inverse_dynamics(q, qd, qdd))


def test_base_regressor_times_base_parameters_is_the_regressor_for_any_pi(generated):
    robot, module = generated
    q, qd, qdd = batch(robot, (6,), seed=11)
    rng = np.random.default_rng(13)
    pi = rng.normal(size=(6, len(module.DYNAMIC_PARAMETER_NAMES)))
    beta = module.base_parameters(pi)
    assert beta.shape == (6, len(module.BASE_PARAMETER_NAMES))
    expected = np.einsum("kij,kj->ki", module.regressor(q, qd, qdd), pi)
    close(np.einsum("kij,kj->ki", module.base_regressor(q, qd, qdd), beta), expected)
    close(module.base_parameters(module.DYNAMIC_PARAMETERS), module.BASE_PARAMETERS, 1e-14)


def test_base_parameters_are_linear(generated):
    _, module = generated
    rng = np.random.default_rng(17)
    x, y = rng.normal(size=(2, len(module.DYNAMIC_PARAMETER_NAMES)))
    close(module.base_parameters(2.5 * x - y),
          2.5 * module.base_parameters(x) - module.base_parameters(y), 1e-13)
    np.testing.assert_array_equal(module.base_parameters(np.zeros_like(x)), 0.0)


def test_base_regressor_has_full_column_rank(generated):
    robot, module = generated
    w = module.base_regressor(*batch(robot, (4 * len(module.BASE_PARAMETER_NAMES) // robot.dof + 8,),
                                     seed=19)).reshape(-1, len(module.BASE_PARAMETER_NAMES))
    singular = np.linalg.svd(w / np.linalg.norm(w, axis=0), compute_uv=False)
    assert singular[-1] > 1e-8 * singular[0]


# -- the batching rules of the other functions -------------------------------------------


@pytest.mark.parametrize("name", ["regressor", "base_regressor"])
def test_single_batched_broadcast_and_out_calls_agree(name):
    robot, module = load_robot("denso_hsr"), committed_module("denso_hsr")
    function = getattr(module, name)
    q, qd, qdd = batch(robot, (5,), seed=23)
    batched = function(q, qd, qdd)
    size = batched.shape[-1]
    for k in range(5):  # the scalar (math) path performs the block path's operations
        np.testing.assert_array_equal(function(q[k], qd[k], qdd[k]), batched[k])
    np.testing.assert_array_equal(function(list(q[0]), tuple(qd[0]), qdd[0].astype(np.float32)),
                                  function(q[0], qd[0], qdd[0].astype(np.float32).astype(float)))
    np.testing.assert_array_equal(function(q[0], qd, qdd), function(np.broadcast_to(q[0], q.shape), qd, qdd))
    np.testing.assert_array_equal(function(q[:, None], qd[None], qdd[:, None]).shape, (5, 5, 4, size))
    assert function(q[:0], qd[:0], qdd[:0]).shape == (0, 4, size)
    assert function(q[0][:, None], qd[0], qdd[0]).shape == (4, size)  # a column, as casadi.DM
    out = np.full((5, 4, size), np.nan)
    assert function(q, qd, qdd, out=out) is out
    np.testing.assert_array_equal(out, batched)
    with pytest.raises(ValueError, match=r"out must have shape \(5, 4, "):
        function(q, qd, qdd, out=np.empty((5, 4, size + 1)))
    with pytest.raises(ValueError, match=r"qd must have shape \(4,\) or \(\.\.\., 4\)"):
        function(q, qd[:, :3], qdd)
    with pytest.raises(TypeError, match="real numeric"):
        function(q, qd, qdd.astype(complex))


def test_base_parameters_batches_and_checks_like_the_others():
    module = committed_module("denso_hsr")
    size, count = len(module.DYNAMIC_PARAMETER_NAMES), len(module.BASE_PARAMETER_NAMES)
    pi = np.random.default_rng(29).normal(size=(2, 3, size))
    beta = module.base_parameters(pi)
    assert beta.shape == (2, 3, count)
    np.testing.assert_array_equal(module.base_parameters(pi[1, 2]), beta[1, 2])
    out = np.empty((2, 3, count))
    assert module.base_parameters(pi, out=out) is out
    np.testing.assert_array_equal(out, beta)
    with pytest.raises(ValueError, match=rf"pi must have shape \({size},\)"):
        module.base_parameters(pi[..., 1:])


# -- against tools that share only the robot file ------------------------------------------


@pytest.mark.parametrize("name", ORACLE_ROBOTS)
def test_regressor_times_pi_is_the_toolbox_rne(name):
    robot, module = load_robot(name), committed_module(name)
    oracle = toolbox_dynamics(robot)
    for q, qd, qdd in zip(*batch(robot, (4,), seed=31), strict=True):
        close(module.regressor(q, qd, qdd) @ module.DYNAMIC_PARAMETERS, oracle.inverse_dynamics(q, qd, qdd),
              1e-9)


@pytest.mark.parametrize("name", ORACLE_ROBOTS)
def test_regressor_is_pinocchios_for_any_pi(name):
    """At the file's π against ``rnea`` (+ armature and friction); the body columns against
    ``computeJointTorqueRegressor`` after Pinocchio's own change of frame (joint frame ←
    derive's frame i), so that Y π = Pinocchio's τ for every inertial π; the drive columns
    by their definition (s·q̈, s·q̇, [q̇ > 0], [q̇ < 0])."""
    robot, module = load_robot(name), committed_module(name)
    oracle = pinocchio_dynamics(robot)
    pin = oracle.pinocchio
    transforms = _pinocchio_frame_maps(oracle, robot)
    scale = np.array(module.SI_SCALE)
    dof = robot.dof
    for q, qd, qdd in zip(*batch(robot, (4,), seed=37), strict=True):
        y = module.regressor(q, qd, qdd)
        close(y @ module.DYNAMIC_PARAMETERS, oracle.inverse_dynamics(q, qd, qdd), 1e-9)
        full = np.asarray(pin.computeJointTorqueRegressor(
            oracle.model, oracle.data, oracle.configuration(q), oracle.tangent(qd),
            oracle.tangent(qdd)))[oracle.velocity_columns]
        for k, (joint, transform) in enumerate(zip(oracle.joints, transforms, strict=True)):
            close(y[:, 10 * k:10 * k + 10], full[:, 10 * (joint.id - 1):10 * joint.id] @ transform, 1e-9)
        drives = np.zeros((dof, 4 * dof))
        for k in range(dof):
            drives[k, 4 * k:4 * k + 4] = [scale[k] * qdd[k], scale[k] * qd[k], qd[k] > 0, qd[k] < 0]
        np.testing.assert_allclose(y[:, 10 * dof:], drives, rtol=1e-15, atol=0)


# -- the CasADi module and the compiled path -----------------------------------------------


@pytest.mark.parametrize("name", ["planar_2r", "denso_hsr",
                                  pytest.param("puma560", marks=pytest.mark.exhaustive)])
def test_casadi_functions_equal_the_numpy_ones(name):
    robot, module, symbolic = load_robot(name), committed_module(name), committed_module(name, "casadi")
    for constant in ("DYNAMIC_PARAMETER_NAMES", "BASE_PARAMETER_NAMES"):
        assert getattr(symbolic, constant) == getattr(module, constant)
    for constant in ("DYNAMIC_PARAMETERS", "BASE_PARAMETERS"):
        np.testing.assert_array_equal(getattr(symbolic, constant), getattr(module, constant))
    q, qd, qdd = batch(robot, (5,), seed=41)
    for function in ("regressor", "base_regressor"):
        close(symbolic.evaluate_batch(getattr(symbolic, function), q, qd, qdd),
              getattr(module, function)(q, qd, qdd), 1e-12)
        assert getattr(symbolic, function).name_in() == ["q", "qd", "qdd"]
    pi = np.random.default_rng(43).normal(size=(5, len(module.DYNAMIC_PARAMETER_NAMES)))
    close(symbolic.evaluate_batch(symbolic.base_parameters, pi), module.base_parameters(pi), 1e-12)
    single = np.asarray(symbolic.regressor(q[0], qd[0], qdd[0]))
    close(single, module.regressor(q[0], qd[0], qdd[0]), 1e-12)


HAVE_COMPILER = bool(shutil.which("cc") or shutil.which("gcc"))


@pytest.mark.skipif(not HAVE_COMPILER and os.environ.get("CI") != "true",
                    reason="no C compiler (cc or gcc) on PATH")
def test_compiled_regressors_equal_the_numpy_ones(compiled_cache):
    from derive.compiled.functions import MAP_SIZES, compiled_functions

    robot, module = load_robot("denso_hsr"), committed_module("denso_hsr")
    compiled = compiled_functions(robot, compiled_cache)
    count = MAP_SIZES[-1] + 3  # one mapped call and single ones
    q, qd, qdd = batch(robot, (count,), seed=47)
    for name in ("regressor", "base_regressor"):
        expected = getattr(module, name)(q, qd, qdd)
        close(getattr(compiled, name)(q, qd, qdd), expected, 1e-12)
        close(getattr(compiled, name)(q[2], qd[2], qdd[2]), expected[2], 1e-12)
        out = np.empty_like(expected[:2])
        assert getattr(compiled, name)(q[:2], qd[:2], qdd[:2], out=out) is out
        close(out, expected[:2], 1e-12)
    assert compiled.base_regressor(q[0], qd[0], qdd[0]).shape == (robot.dof, len(module.BASE_PARAMETER_NAMES))
