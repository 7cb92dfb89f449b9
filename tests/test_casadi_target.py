"""The committed CasADi module of the Denso HSR against the committed NumPy module, the seed
report and CasADi's own automatic differentiation; the printer's function table; the test
robots' CasADi modules against their NumPy modules."""

from __future__ import annotations

import math
import subprocess
import sys
from types import ModuleType

import casadi
import numpy as np
import pytest
import sympy as sp

import derive
from derive.codegen.casadi_target import CasadiPrinter
from tests.conftest import REPO, committed_module, imported_modules
from tests.test_kinematics import TEST_ROBOTS, import_file
from tests.test_numpy_target import POSITION_TOL, assert_close_to_printed, random_configurations

MODULE = "generated.denso_hsr.kinematics_casadi"
RTOL = 1e-12


@pytest.fixture(scope="module")
def cas() -> ModuleType:
    return committed_module("denso_hsr", "casadi")


def assert_agrees(actual: casadi.DM, expected: np.ndarray) -> None:
    """Relative 1e-12, with an absolute floor of 1e-12 × the array's scale for entries near 0."""
    actual = np.asarray(casadi.DM(actual).full())
    expected = np.asarray(expected).reshape(actual.shape)
    scale = 1 + np.abs(expected).max()
    np.testing.assert_allclose(actual, expected, rtol=RTOL, atol=RTOL * scale)


def test_module_constants(cas, hsr):
    assert cas.DOF == 4
    assert cas.JOINT_NAMES == ("phi", "theta", "d1", "psi")
    assert cas.JOINT_TYPES == ("revolute", "revolute", "prismatic", "revolute")
    assert cas.LENGTH_UNIT == "mm"
    for name in ("DOF", "JOINT_NAMES", "JOINT_TYPES", "LENGTH_UNIT"):
        assert getattr(cas, name) == getattr(hsr, name)


def test_functions_with_named_inputs_and_outputs(cas):
    expected = {
        "transforms": (["q"], ["T_0_1", "T_0_2", "T_0_3", "T_0_4"]),
        "forward": (["q"], ["T_0_n"]),
        "jacobian": (["q"], ["J"]),
        "twist": (["q", "qd"], ["xi"]),
    }
    shapes = {"T_0_1": (4, 4), "T_0_2": (4, 4), "T_0_3": (4, 4), "T_0_4": (4, 4),
              "T_0_n": (4, 4), "J": (6, 4), "xi": (6, 1)}
    for name, (inputs, outputs) in expected.items():
        function = getattr(cas, name)
        assert isinstance(function, casadi.Function)
        assert function.name() == name
        assert function.name_in() == inputs and function.name_out() == outputs
        assert [function.size_in(i) for i in range(function.n_in())] == [(4, 1)] * len(inputs)
        assert [function.size_out(o) for o in outputs] == [shapes[o] for o in outputs]


def test_calls_by_name_equal_positional_calls(cas, rng):
    q, qd = random_configurations(rng, 1)[0], rng.normal(size=4)
    assert_agrees(cas.forward(q=q)["T_0_n"], cas.forward(q).full())
    assert_agrees(cas.twist(q=q, qd=qd)["xi"], cas.twist(q, qd).full())
    assert_agrees(cas.transforms(q=q)["T_0_3"], cas.transforms(q)[2].full())


def test_200_random_configurations_equal_the_numpy_module(cas, hsr, rng):
    configurations = random_configurations(rng, 200)
    rates = rng.normal(size=(200, 4))
    frames = hsr.transforms(configurations)
    for q, qd, expected_frames in zip(configurations, rates, frames, strict=True):
        for actual, expected in zip(cas.transforms(q), expected_frames, strict=True):
            assert_agrees(actual, expected)
        assert_agrees(cas.forward(q), hsr.forward(q))
        assert_agrees(cas.jacobian(q), hsr.jacobian(q))
        assert_agrees(cas.twist(q, qd), hsr.twist(q, qd))


def test_structural_nonzeros_are_the_nonzero_entries_of_the_numpy_module(cas, hsr, rng):
    q = random_configurations(rng, 1)[0]
    for function, expected in ((cas.forward, hsr.forward(q)), (cas.jacobian, hsr.jacobian(q))):
        pattern = np.array(function.sparsity_out(0), dtype=bool)
        np.testing.assert_array_equal(pattern, expected != 0)


def test_seed_step15_at_the_printed_configuration(cas, seed_step15):
    q = np.array(seed_step15["configuration_printed"]["q"])
    for i, frame in enumerate(cas.transforms(q)):
        assert_close_to_printed(frame.full(), seed_step15[f"H_0_{i + 1}"])
    assert_close_to_printed(cas.forward(q).full(), seed_step15["H_0_4"])
    printed = np.array(seed_step15["jacobian_v_over_w"]["J"])
    np.testing.assert_allclose(cas.jacobian(q).full(), printed, rtol=0, atol=POSITION_TOL)


@pytest.mark.parametrize("symbol", [casadi.SX, casadi.MX])
def test_automatic_differentiation_of_forward_equals_the_jacobian(cas, rng, symbol):
    q = symbol.sym("q", 4)
    frame = cas.forward(q)
    linear = casadi.jacobian(frame[:3, 3], q)
    rotation = frame[:3, :3]
    # skew(omega_j) = (dR/dq_j) R^T: the angular rows, also from AD of the rotation
    rotation_rate = casadi.jacobian(casadi.vec(rotation), q)  # 9 x 4, column-major vec(R)
    angular = [casadi.reshape(rotation_rate[:, j], 3, 3) @ rotation.T for j in range(4)]
    angular = casadi.horzcat(*[casadi.vertcat(w[2, 1], w[0, 2], w[1, 0]) for w in angular])
    by_ad = casadi.Function("by_ad", [q], [casadi.vertcat(linear, angular)])
    for value in random_configurations(rng, 25):
        assert_agrees(by_ad(value), cas.jacobian(value).full())


def test_twist_is_the_jacobian_times_the_joint_rates(cas, rng):
    for q, qd in zip(random_configurations(rng, 50), rng.normal(size=(50, 4)), strict=True):
        assert_agrees(cas.twist(q, qd), cas.jacobian(q).full() @ qd)
    q, qd = casadi.MX.sym("q", 4), casadi.MX.sym("qd", 4)
    both = casadi.Function("both", [q, qd], [cas.twist(q, qd), cas.jacobian(q) @ qd])
    for value, rate in zip(random_configurations(rng, 10), rng.normal(size=(10, 4)), strict=True):
        twist, product = both(value, rate)
        assert_agrees(twist, product.full())


def test_generated_module_imports_only_casadi_and_numpy():
    """numpy (which casadi itself needs) for evaluate_batch's arrays; never derive or sympy."""
    path = REPO / "generated" / "denso_hsr" / "kinematics_casadi.py"
    source = path.read_text()
    assert imported_modules(path) == {"casadi", "numpy", "__future__"}
    assert source.startswith("# DO NOT EDIT")


def test_module_namespace_holds_only_the_api(cas):
    public = {name for name in vars(cas) if not name.startswith("_")}
    assert public == {"DOF", "JOINT_NAMES", "JOINT_TYPES", "LENGTH_UNIT", "PARAMETER_NAMES",
                      "PARAMETER_DEFAULTS", "SI_SCALE", "JOINT_LIMITS", "VELOCITY_LIMITS",
                      "EFFORT_LIMITS", "annotations", "casadi", "numpy", "transforms", "forward",
                      "jacobian", "twist", "jacobian_dot", "tool_acceleration", "evaluate_batch",
                      "position_error", "orientation_error", "yaw_error", "inverse_dynamics", "mass_matrix", "coriolis",
                      "gravity", "friction", "forward_dynamics", "kinetic_energy",
                      "potential_energy", "regressor", "base_regressor", "base_parameters",
                      "DYNAMIC_PARAMETER_NAMES", "DYNAMIC_PARAMETERS", "BASE_PARAMETER_NAMES",
                      "BASE_PARAMETERS", "inverse_dynamics_derivatives",
                      "forward_dynamics_derivatives", "rigid_body_dynamics", "nonlinear_effects",
                      "friction_smooth", "inverse_dynamics_smooth", "IK_SOLUTIONS",
                      "IK_FREE_JOINT", "inverse_kinematics", "inverse_kinematics_branch",
                      "inverse_kinematics_batch"}


def test_import_in_a_fresh_interpreter_loads_neither_derive_nor_sympy():
    """The generated module stands alone (its import time is the benchmark's business)."""
    script = (
        "import sys\n"
        f"import {MODULE}\n"
        "print(sorted({'derive', 'sympy', 'jinja2'} & set(sys.modules)))\n"
    )
    result = subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True,
                            text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


X = sp.Symbol("x", real=True)
Y = sp.Symbol("y", real=True)


@pytest.mark.parametrize(
    "expression",
    [sp.sin(X), sp.cos(X), sp.tan(X), sp.asin(X / 2), sp.acos(X / 2), sp.atan(X), sp.atan2(Y, X),
     sp.sinh(X), sp.cosh(X), sp.tanh(X), sp.asinh(X), sp.acosh(X + 2), sp.atanh(X / 2), sp.exp(X),
     sp.log(X + 2), sp.log(X + 2, 10), sp.sqrt(X + 2), 1 / sp.sqrt(X + 2), 1 / (X + Y),
     X**3, X**-2, sp.Abs(X), sp.sign(X), sp.floor(X * 3), sp.ceiling(X * 3), sp.Min(X, Y, 0.5),
     sp.Max(X, Y, -0.5), sp.pi * X, sp.E * X, sp.Rational(2, 3) * X, sp.erf(X)],
    ids=str,
)
def test_printer_output_evaluates_like_sympy(expression):
    text = CasadiPrinter().doprint(expression)
    for x, y in ((0.3, -0.7), (-0.45, 0.2)):
        value = eval(text, {"casadi": casadi, "x": casadi.DM(x), "y": casadi.DM(y)})  # noqa: S307
        expected = float(expression.subs({X: x, Y: y}).evalf(30))
        assert float(value) == pytest.approx(expected, rel=1e-14, abs=1e-15), text


@pytest.mark.parametrize("expression", [sp.Mod(X, 2), sp.Piecewise((X, X > 0), (Y, True)),
                                        sp.besselj(0, X)], ids=str)
def test_printer_refuses_what_casadi_cannot_express(expression):
    with pytest.raises(sp.printing.codeprinter.PrintMethodNotImplementedError):
        CasadiPrinter().doprint(expression)


def test_printer_writes_floats_as_round_trip_literals():
    text = CasadiPrinter().doprint(sp.Float(math.pi, 17) * X + sp.Integer(3))
    assert text == f"{math.pi!r}*x + 3.0"


@pytest.fixture(scope="module")
def generated_test_robots(tmp_path_factory):
    out = tmp_path_factory.mktemp("generated")
    derive.generate(TEST_ROBOTS, out, targets=["numpy", "casadi"])
    return {
        path.stem: (
            import_file(out / path.stem / "kinematics_numpy.py", f"{path.stem}_numpy"),
            import_file(out / path.stem / "kinematics_casadi.py", f"{path.stem}_casadi"),
        )
        for path in TEST_ROBOTS
    }


@pytest.mark.exhaustive  # its fixture derives every test robot; the HSR's modules are compared above
@pytest.mark.parametrize("name", [path.stem for path in TEST_ROBOTS])
def test_test_robots_casadi_modules_equal_their_numpy_modules(generated_test_robots, name, rng):
    numpy_module, casadi_module = generated_test_robots[name]
    assert casadi_module.JOINT_NAMES == numpy_module.JOINT_NAMES
    for q in rng.uniform(-2, 2, size=(20, numpy_module.DOF)):
        qd = rng.normal(size=numpy_module.DOF)
        frames = zip(casadi_module.transforms(q), numpy_module.transforms(q), strict=True)
        for actual, expected in frames:
            assert_agrees(actual, expected)
        assert_agrees(casadi_module.forward(q), numpy_module.forward(q))
        assert_agrees(casadi_module.jacobian(q), numpy_module.jacobian(q))
        assert_agrees(casadi_module.twist(q, qd), numpy_module.twist(q, qd))
