"""The compiled Functions carry exact derivatives: ``load_compiled`` Functions (C from
``--targets casadi-c``, built by ``compile_casadi_c``) go into ``Opti`` with IPOPT's exact
Hessian and give the solution of the SX Functions of the committed CasADi module."""

from __future__ import annotations

import casadi
import numpy as np
import pytest

import derive
from derive.compiled.functions import compile_casadi_c, load_compiled
from tests.conftest import committed_module
from tests.test_casadi_c import requires_compiler

IPOPT_EXACT = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
               "ipopt.tol": 1e-12, "ipopt.hessian_approximation": "exact"}


def compiled_library(robot: str, tmp_path_factory) -> str:
    out = tmp_path_factory.mktemp(f"{robot}_c")
    derive.generate([robot], out, targets=["casadi-c"])
    return compile_casadi_c(out / robot / "kinematics_casadi.c", out / "build")


@pytest.fixture(scope="module")
def hsr_library(tmp_path_factory):
    return compiled_library("denso_hsr", tmp_path_factory)


def solve_position_ik(forward: casadi.Function, target: np.ndarray, start: np.ndarray,
                      low: list, high: list) -> tuple[np.ndarray, int]:
    """The joint vector within [low, high] that puts the HSR's tool at ``target``, from
    ``start`` (the tool roll psi, which moves no point, kept at its start)."""
    opti = casadi.Opti()
    q = opti.variable(len(start))
    opti.minimize(casadi.sumsqr(forward(q)[:3, 3] - target) + casadi.sumsqr(q[3] - start[3]))
    opti.subject_to(opti.bounded(low, q, high))
    opti.set_initial(q, start)
    opti.solver("ipopt", IPOPT_EXACT)
    solution = opti.solve()
    return np.asarray(solution.value(q)), solution.stats()["iter_count"]


@requires_compiler
def test_compiled_forward_solves_the_hsr_ik_like_the_sx_function(hsr_library):
    sx = committed_module("denso_hsr", "casadi")
    compiled = load_compiled(hsr_library, "forward")
    target = np.asarray(sx.forward([0.4, -0.9, 60.0, 0.3]))[:3, 3]
    low, high = [-2.2, -2.5, 0.0, -6.2], [2.2, 2.5, 150.0, 6.2]
    start = np.array([0.1, -0.2, 20.0, 0.0])
    expected, _ = solve_position_ik(sx.forward, target, start, low, high)
    actual, iterations = solve_position_ik(compiled, target, start, low, high)
    assert iterations > 2, "a real solve, not a start at the answer"
    np.testing.assert_allclose(actual, expected, rtol=0, atol=1e-8)
    np.testing.assert_allclose(np.asarray(sx.forward(actual))[:3, 3], target, atol=1e-8)


@requires_compiler
@pytest.mark.parametrize("name", ["forward", "jacobian", "twist", "inverse_dynamics",
                                  "forward_dynamics", "jacobian_dot"])
def test_compiled_second_derivatives_equal_those_of_the_sx_function(hsr_library, name, rng):
    """The Hessian of a scalar of every output, through the compiled C, equals CasADi's AD
    of the SX Function (and so is exact, not finite differences)."""
    sx = getattr(committed_module("denso_hsr", "casadi"), name)
    compiled = load_compiled(hsr_library, name)
    inputs = [casadi.MX.sym(f"x{k}", sx.size1_in(k)) for k in range(sx.n_in())]
    weights = [rng.normal(size=sx.sparsity_out(k).shape) for k in range(sx.n_out())]
    point = np.concatenate([rng.uniform(-1, 1, sx.size1_in(k)) for k in range(sx.n_in())])
    stacked = casadi.vertcat(*inputs)
    hessians = []
    for function in (sx, compiled):
        outputs = function.call(inputs)
        scalar = sum(casadi.sum1(casadi.sum2(casadi.DM(w) * o)) for w, o in zip(weights, outputs, strict=True))
        hessian, gradient = casadi.hessian(scalar, stacked)
        hessians.append([np.asarray(value) for value in casadi.Function("h", [stacked], [hessian, gradient])(point)])
    (expected_h, expected_g), (actual_h, actual_g) = hessians
    scale = max(1.0, float(np.max(np.abs(expected_h))))
    np.testing.assert_allclose(np.asarray(actual_h), np.asarray(expected_h), atol=1e-10 * scale)
    np.testing.assert_allclose(np.asarray(actual_g), np.asarray(expected_g),
                               atol=1e-10 * max(1.0, float(np.max(np.abs(expected_g)))))
    assert float(np.max(np.abs(expected_h))) > 0, "a function with curvature"


@requires_compiler
@pytest.mark.exhaustive
def test_compiled_puma_ik_with_orientation_equals_the_sx_solution(tmp_path_factory):
    sx = committed_module("puma560", "casadi")
    library = compiled_library("puma560", tmp_path_factory)
    compiled = load_compiled(library, "forward")
    goal = np.asarray(sx.forward([0.3, 0.5, -0.4, 0.6, 0.7, -0.2]))
    start = np.array([0.1, 0.3, -0.2, 0.3, 0.4, 0.0])
    solutions = []
    for forward in (sx.forward, compiled):
        opti = casadi.Opti()
        q = opti.variable(6)
        pose = forward(q)
        opti.minimize(casadi.sumsqr(pose[:3, 3] - goal[:3, 3]) + casadi.sumsqr(pose[:3, :3] - goal[:3, :3]))
        opti.set_initial(q, start)
        opti.solver("ipopt", IPOPT_EXACT)
        solutions.append(opti.solve().value(q))
    np.testing.assert_allclose(solutions[1], solutions[0], atol=1e-8)
    np.testing.assert_allclose(np.asarray(sx.forward(solutions[1])), goal, atol=1e-8)


@requires_compiler
def test_compiled_functions_give_differentiable_casadi_functions(compiled_cache, monkeypatch):
    """``compiled_functions(...).casadi_function`` (built once, then loaded from the cache
    with no compiler; the loader's temporary link long gone) solves the same IK with exact
    Hessians as the SX Function."""
    import derive.compiled.functions
    from derive.compiled.functions import compiled_functions

    sx = committed_module("denso_hsr", "casadi")
    compiled_functions("denso_hsr", cache_dir=compiled_cache).casadi_function("forward")  # builds what is missing
    monkeypatch.setattr(derive.compiled.functions, "find_compiler", lambda: pytest.fail("rebuilt"))
    compiled = compiled_functions("denso_hsr", cache_dir=compiled_cache).casadi_function("forward")
    assert compiled.name_in() == sx.forward.name_in() and compiled.sparsity_out(0) == sx.forward.sparsity_out(0)
    target = np.asarray(sx.forward([-0.7, 1.1, 30.0, 0.0]))[:3, 3]
    low, high = [-2.2, -2.5, 0.0, -6.2], [2.2, 2.5, 150.0, 6.2]
    start = np.array([0.1, 0.2, 10.0, 0.0])
    expected, _ = solve_position_ik(sx.forward, target, start, low, high)
    actual, iterations = solve_position_ik(compiled, target, start, low, high)
    assert iterations > 2
    np.testing.assert_allclose(actual, expected, rtol=0, atol=1e-8)
    with pytest.raises(KeyError, match="expected one of"):
        compiled_functions("denso_hsr", cache_dir=compiled_cache).casadi_function("nonsense")


@requires_compiler
@pytest.mark.parametrize("name", ["inverse_dynamics", "forward_dynamics"])
def test_compiled_jacobian_and_hessian_keep_the_sx_sparsity(compiled_cache, name):
    """The Jacobian of τ (or q̈) in (q, q̇, q̈ or τ) and the Hessian of λᵀτ through the compiled
    Function have the SX Function's sparsity, and equal values at a random point."""
    from derive.compiled.functions import compiled_functions

    sx = getattr(committed_module("denso_hsr", "casadi"), name)
    compiled = compiled_functions("denso_hsr", cache_dir=compiled_cache).casadi_function(name)
    inputs = [casadi.MX.sym(f"x{i}", 4) for i in range(3)]
    lam = casadi.MX.sym("lam", 4)
    x = casadi.vertcat(*inputs)
    values = np.random.default_rng(26).uniform(-1, 1, 16)
    derivatives = []
    for function in (sx, compiled):
        output = function(*inputs)
        jacobian = casadi.jacobian(output, x)
        hessian, _ = casadi.hessian(casadi.dot(lam, output), x)
        derivatives.append(casadi.Function("d", [x, lam], [jacobian, hessian]))
    for expected, actual in zip(derivatives[0](values[:12], values[12:]),
                                derivatives[1](values[:12], values[12:]), strict=True):
        assert actual.sparsity() == expected.sparsity()
        assert actual.nnz() < actual.numel()  # structurally sparse: not a dense pattern
        np.testing.assert_allclose(np.asarray(actual), np.asarray(expected), rtol=1e-10, atol=1e-10)
