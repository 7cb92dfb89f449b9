"""rigid_body_dynamics, nonlinear_effects, friction_smooth and inverse_dynamics_smooth (issue
26, item 3) in the NumPy and CasADi modules: against Pinocchio's rnea (armature, no friction)
and nonLinearEffects on the URDF export of the Panda and the Puma 560, and the smooth model
against the exact one (far from q̇ = 0, as ε → 0) and central differences at q̇ = 0. Modules
are rendered in memory from the working tree, not imported from generated/."""

from __future__ import annotations

import casadi
import numpy as np
import pytest

from derive.model.robot import load_robot
from derive.output.render import import_targets

ROBOTS = ["panda", "puma560"]


@pytest.fixture(scope="module")
def modules():
    """robot name → (NumPy module, CasADi module), rendered once per test module."""
    cache = {}

    def get(name: str):
        if name not in cache:
            rendered = import_targets(load_robot(name), ["numpy", "casadi"])
            cache[name] = rendered["numpy"], rendered["casadi"]
        return cache[name]

    return get


def _states(module, rng, count=4):
    q, qd, qdd = rng.uniform(-1, 1, size=(3, count, module.DOF))
    qd = np.where(np.abs(qd) < 0.05, 0.3, qd)  # |q̇| ≥ 0.05 rad/s: far from Coulomb's step
    return q, qd, qdd


def _column(value) -> np.ndarray:
    return np.asarray(value, dtype=float).reshape(-1)


@pytest.mark.parametrize("name", ROBOTS)
def test_rigid_terms_and_bias_match_pinocchio(modules, name, rng):
    pinocchio = pytest.importorskip("pinocchio")
    from derive.check.oracles import pinocchio_dynamics

    numeric, symbolic = modules(name)
    oracle = pinocchio_dynamics(load_robot(name))
    columns = oracle.velocity_columns
    for q, qd, qdd in zip(*_states(numeric, rng)):
        configuration, velocity = oracle.configuration(q), oracle.tangent(qd)
        rigid = pinocchio.rnea(oracle.model, oracle.data, configuration, velocity,
                               oracle.tangent(qdd))[columns]
        bias = pinocchio.nonLinearEffects(oracle.model, oracle.data, configuration, velocity)[columns]
        scale = np.abs(rigid).max()
        for label, module in (("numpy", numeric), ("casadi", symbolic)):
            np.testing.assert_allclose(_column(module.rigid_body_dynamics(q, qd, qdd)), rigid,
                                       atol=1e-10 * scale, err_msg=label)
            np.testing.assert_allclose(_column(module.nonlinear_effects(q, qd)), bias,
                                       atol=1e-10 * scale, err_msg=label)
        # and in derive's own terms: τ = rigid + friction, h = C s∘q̇ + g
        s = np.asarray(numeric.SI_SCALE)
        np.testing.assert_allclose(numeric.rigid_body_dynamics(q, qd, qdd) + numeric.friction(qd),
                                   numeric.inverse_dynamics(q, qd, qdd), atol=1e-12 * scale)
        np.testing.assert_allclose(numeric.nonlinear_effects(q, qd),
                                   numeric.coriolis(q, qd) @ (s * qd) + numeric.gravity(q),
                                   atol=1e-12 * scale)


def test_puma_has_friction_to_take_out(modules, rng):
    """The Puma's drives have viscous and asymmetric Coulomb friction, so the tests above
    check that it is taken out, not that there was none."""
    numeric, _ = modules("puma560")
    q, qd, qdd = (value[0] for value in _states(numeric, rng))
    friction = numeric.friction(qd)
    assert np.all(np.abs(friction) > 1e-3)
    assert not np.allclose(numeric.friction(-qd), -friction)  # Tc⁺ ≠ −Tc⁻: asymmetric


@pytest.mark.parametrize("name", ["puma560", "denso_hsr"])
def test_smooth_equals_exact_far_from_rest(modules, name, rng):
    """|q̇| = 20 ε: tanh(q̇/ε) is sign(q̇) to 2 exp(−40) ≈ 1e-17 (the Puma's joint-side
    Coulomb torques are up to 25 N·m)."""
    numeric, symbolic = modules(name)
    for q, qd, qdd in zip(*_states(numeric, rng)):
        epsilon = np.abs(qd) / 20
        exact = numeric.inverse_dynamics(q, qd, qdd)
        for label, module in (("numpy", numeric), ("casadi", symbolic)):
            np.testing.assert_allclose(_column(module.inverse_dynamics_smooth(q, qd, qdd, epsilon)),
                                       exact, rtol=0, atol=1e-9, err_msg=label)
            np.testing.assert_allclose(_column(module.friction_smooth(qd, epsilon)),
                                       numeric.friction(qd), rtol=0, atol=1e-9, err_msg=label)
        np.testing.assert_allclose(numeric.rigid_body_dynamics(q, qd, qdd)
                                   + numeric.friction_smooth(qd, 0.3 * epsilon),
                                   numeric.inverse_dynamics_smooth(q, qd, qdd, 0.3 * epsilon),
                                   rtol=0, atol=1e-12 * np.abs(exact).max())


def test_smooth_converges_to_exact_as_epsilon_shrinks(modules, rng):
    numeric, _ = modules("puma560")
    q, qd, qdd = (value[0] for value in _states(numeric, rng))
    exact = numeric.inverse_dynamics(q, qd, qdd)
    gaps = [np.abs(numeric.inverse_dynamics_smooth(q, qd, qdd, np.full(6, epsilon)) - exact).max()
            for epsilon in (1.0, 0.1, 0.01, 0.001)]
    assert gaps[0] > 1e-3 and all(later < earlier for earlier, later in zip(gaps, gaps[1:]))
    assert gaps[-1] < 1e-12


def test_smooth_derivative_at_rest(modules, rng):
    """At q̇ = 0 the smooth model has a derivative (the exact one has a step): CasADi's
    Jacobian in q̇ equals central differences of both modules, and its friction part is
    |G|(B|G| s + (Tc⁺ − Tc⁻)/(2ε)) on the diagonal."""
    numeric, symbolic = modules("puma560")
    q, _, qdd = (value[0] for value in _states(numeric, rng))
    qd, epsilon = np.zeros(6), np.full(6, 0.02)
    qd_symbol = casadi.SX.sym("qd", 6)
    jacobian = casadi.Function("j", [qd_symbol], [casadi.jacobian(
        symbolic.inverse_dynamics_smooth(q, qd_symbol, qdd, epsilon), qd_symbol)])
    analytic = np.asarray(jacobian(qd))
    assert np.all(np.isfinite(analytic))
    step = 1e-6
    central = np.array([(numeric.inverse_dynamics_smooth(q, qd + step * unit, qdd, epsilon)
                         - numeric.inverse_dynamics_smooth(q, qd - step * unit, qdd, epsilon)) / (2 * step)
                        for unit in np.eye(6)]).T
    np.testing.assert_allclose(analytic, central, rtol=1e-6, atol=1e-6 * np.abs(central).max())
    friction = np.asarray(casadi.Function("f", [qd_symbol], [casadi.jacobian(
        symbolic.friction_smooth(qd_symbol, epsilon), qd_symbol)])(qd))
    robot = load_robot("puma560")
    expected = [abs(float(j.drive.gear_ratio)) * (float(j.drive.viscous_friction) * abs(float(j.drive.gear_ratio))
                + (float(j.drive.coulomb_friction[0]) - float(j.drive.coulomb_friction[1])) / (2 * 0.02))
                for j in robot.moving_joints]
    np.testing.assert_allclose(friction, np.diag(expected), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(numeric.friction_smooth(qd, epsilon), numeric.friction(qd))  # both 0


def test_batches_equal_single_calls(modules, rng):
    numeric, symbolic = modules("puma560")
    q, qd, qdd = _states(numeric, rng, count=6)
    epsilon = np.full(6, 0.01)
    calls = {"rigid_body_dynamics": (q, qd, qdd), "nonlinear_effects": (q, qd),
             "friction_smooth": (qd, epsilon), "inverse_dynamics_smooth": (q, qd, qdd, epsilon)}
    for name, arguments in calls.items():
        function = getattr(numeric, name)
        batch = function(*arguments)
        assert batch.shape == (6, 6)
        for k in range(6):
            single = function(*(argument[k] if argument.ndim == 2 else argument for argument in arguments))
            np.testing.assert_allclose(batch[k], single, rtol=1e-12, atol=1e-12, err_msg=name)
        rows = symbolic.evaluate_batch(getattr(symbolic, name), *arguments)
        np.testing.assert_allclose(rows, batch, rtol=1e-10, atol=1e-10, err_msg=name)


def test_compiled_functions_have_them(modules, rng):
    """compiled_functions: the four routines (single calls through the extension, batches,
    epsilon as a fourth joint array) equal the NumPy module's."""
    from derive.compiled import compiled_functions

    numeric, _ = modules("puma560")
    arm = compiled_functions(load_robot("puma560"))
    q, qd, qdd = _states(numeric, rng, count=5)
    epsilon = np.full(6, 0.02)
    calls = {"rigid_body_dynamics": (q, qd, qdd), "nonlinear_effects": (q, qd),
             "friction_smooth": (qd, np.tile(epsilon, (5, 1))),
             "inverse_dynamics_smooth": (q, qd, qdd, np.tile(epsilon, (5, 1)))}
    for name, arrays in calls.items():
        expected = getattr(numeric, name)(*arrays)
        np.testing.assert_allclose(getattr(arm, name)(*arrays), expected, rtol=1e-12, atol=1e-12)
        single = getattr(arm, name)(*(array[2] for array in arrays))
        np.testing.assert_allclose(single, expected[2], rtol=1e-12, atol=1e-12)
