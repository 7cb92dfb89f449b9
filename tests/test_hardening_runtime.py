"""Issue 12, at run time and within the file bounds: ``out`` overlapping an input gives the
numbers of the call without the overlap (NumPy module and compiled path), ``out=np.matrix``
and masked arrays are refused with TypeError (issue 23: a numpy.matrix input too, in both),
hostile expressions are refused in seconds, and long chains finish or stop with the budget's message."""

from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import sympy as sp

from derive.cli import main
from derive.model.expression import parse_expression
from derive.model.robot import RobotFileError, load_robot, parse_robot
from derive.output.render import import_generated
from derive.symbolic import budget
from derive.symbolic.budget import BudgetError
from derive.symbolic.kinematics import derive_kinematics, operation_count
from tests.conftest import DATA, committed_module

ROBOTS = ["denso_hsr", "stanford_arm", "planar_2r"]
HAVE_COMPILER = bool(shutil.which("cc") or shutil.which("gcc"))


@pytest.fixture(scope="module", params=[name if name != "stanford_arm" else
                                        pytest.param(name, marks=pytest.mark.exhaustive) for name in ROBOTS])
def numpy_module(request):
    return committed_module(request.param)


@pytest.fixture(scope="module", params=["denso_hsr", pytest.param("stanford_arm", marks=pytest.mark.exhaustive)])
def compiled(request, compiled_cache):
    if not HAVE_COMPILER and os.environ.get("CI") != "true":
        pytest.skip("no C compiler (cc or gcc) on PATH")
    from derive.compiled.functions import compiled_functions

    return compiled_functions(request.param, compiled_cache)


def output_shape(module, name: str) -> tuple[int, ...]:
    arguments = [np.zeros(module.DOF)] * (2 if name == "twist" else 1)
    return getattr(module, name)(*arguments).shape


def aliased_cases(module, name: str, count: int, rng: np.random.Generator):
    """(label, arguments, out): out of ``count`` results and arguments that are views of it
    (or of the array it is the start of), in several layouts."""
    dof = module.DOF
    shape = output_shape(module, name)
    size = int(np.prod(shape))
    arity = 2 if name == "twist" else 1
    rows = max(count, -(-2 * arity * count * dof // size)) + 1  # room for a stride of 2

    def fresh() -> tuple[np.ndarray, np.ndarray]:
        whole = rng.uniform(-2, 2, size=(rows, *shape))
        return whole.reshape(-1), whole[:count]

    def block(flat: np.ndarray, k: int, start: int = 0, step: int = 1) -> np.ndarray:
        return flat[start + k * step * count * dof:][::step][:count * dof].reshape(count, dof)

    flat, out = fresh()
    yield "whole: the arguments are the start of out", [block(flat, k) for k in range(arity)], out
    flat, out = fresh()
    yield "strided: every other entry", [block(flat, k, step=2) for k in range(arity)], out
    flat, out = fresh()
    yield "shifted by one result", [block(flat, k, start=size) for k in range(arity)], out
    flat, out = fresh()
    yield "columns of a 2-D view", [flat[:rows * size].reshape(rows, size)[:count, :dof]
                                    for _ in range(arity)], out


def check_aliasing(functions, module, name: str, count: int) -> None:
    rng = np.random.default_rng(12)
    function = getattr(functions, name)
    for label, arguments, out in aliased_cases(module, name, count, rng):
        assert out.flags.c_contiguous and any(np.shares_memory(a, out) for a in arguments)
        expected = function(*(argument.copy() for argument in arguments))
        result = function(*arguments, out=out)
        assert result is out
        np.testing.assert_array_equal(result, expected, err_msg=f"{name}, {label}")


@pytest.mark.parametrize("name", ["transforms", "forward", "jacobian", "twist"])
def test_numpy_out_overlapping_an_input_gives_the_unaliased_numbers(numpy_module, name):
    check_aliasing(numpy_module, numpy_module, name, count=50)
    check_aliasing(numpy_module, numpy_module, name, count=5000)  # more than one block


@pytest.mark.parametrize("name", ["transforms", "forward", "jacobian", "twist"])
def test_compiled_out_overlapping_an_input_gives_the_unaliased_numbers(compiled, name):
    module = committed_module(compiled.robot.name)
    check_aliasing(compiled, module, name, count=1024 + 2 * 32 + 5)  # every mapped size


def test_the_issue_reproduction_gives_the_same_numbers(numpy_module):
    n, dof = 200, numpy_module.DOF
    out = np.random.default_rng(3).uniform(-3, 3, size=(n, 4, 4))
    q = out.reshape(-1)[:n * dof].reshape(n, dof)
    expected = numpy_module.forward(q.copy())
    np.testing.assert_array_equal(numpy_module.forward(q, out=out), expected)


def test_parametric_out_overlapping_params_gives_the_unaliased_numbers():
    module = import_generated(load_robot("planar_2r"), "numpy")
    n, dof, count = 64, module.DOF, len(module.PARAMETER_NAMES)
    out = np.random.default_rng(5).uniform(0.5, 2, size=(n, 6, dof))
    flat = out.reshape(n, -1)
    q, params = flat[:, :dof], flat[:, dof:dof + count]
    assert params.shape == (n, count)
    expected = module.jacobian_parametric(q.copy(), params.copy())
    np.testing.assert_array_equal(module.jacobian_parametric(q, params, out=out), expected)


pytestmark = pytest.mark.filterwarnings("ignore::PendingDeprecationWarning")  # np.matrix


def matrix_and_masked_cases(dof: int):
    return [
        ("forward", (np.zeros(dof),), np.matrix(np.zeros((4, 4)))),
        ("jacobian", (np.zeros(dof),), np.matrix(np.zeros((6, dof)))),
        ("forward", (np.zeros((1, dof)),), np.ma.masked_array(np.zeros((1, 4, 4)))),
    ]


def test_numpy_out_matrix_or_masked_is_a_clear_type_error(numpy_module):
    for name, arguments, out in matrix_and_masked_cases(numpy_module.DOF):
        with pytest.raises(TypeError, match="out must be a float64 numpy.ndarray, not a numpy"):
            getattr(numpy_module, name)(*arguments, out=out)


def test_compiled_out_matrix_or_masked_is_a_clear_type_error(compiled):
    for name, arguments, out in matrix_and_masked_cases(compiled.DOF):
        with pytest.raises(TypeError, match="out must be a float64 numpy.ndarray, not a numpy"):
            getattr(compiled, name)(*arguments, out=out)


@pytest.mark.parametrize("batch", [(), (3,)])
def test_masked_input_is_refused_not_silently_unmasked(numpy_module, batch):
    dof = numpy_module.DOF
    q = np.ma.masked_array(np.zeros((*batch, dof)), mask=np.zeros((*batch, dof), dtype=bool))
    q.mask[..., 0] = True
    for name in ("forward", "jacobian", "transforms"):
        with pytest.raises(TypeError, match="q is a masked array"):
            getattr(numpy_module, name)(q)
    with pytest.raises(TypeError, match="qd is a masked array"):
        numpy_module.twist(np.zeros(dof), q)
    assert numpy_module.forward(q.filled(np.nan)).shape == (*batch, 4, 4)


def matrix_inputs(dof: int) -> list[np.matrix]:
    """A row (which np.asarray made a batch of one) and a column (which it made one
    configuration): both were taken silently before issue 23."""
    return [np.matrix(np.zeros(dof)), np.matrix(np.zeros(dof)).T]


def test_numpy_matrix_input_is_a_one_line_type_error(numpy_module):
    zeros = np.zeros(numpy_module.DOF)
    for q in matrix_inputs(numpy_module.DOF):
        with pytest.raises(TypeError, match=r"^q is a numpy.matrix, .*numpy.asarray\(q\)$"):
            numpy_module.jacobian(q)
        with pytest.raises(TypeError, match=r"^qd is a numpy.matrix, .*numpy.asarray\(qd\)$"):
            numpy_module.twist(zeros, q)


def test_compiled_matrix_input_is_the_same_type_error(compiled):
    module, zeros = committed_module(compiled.robot.name), np.zeros(compiled.DOF)
    for q in matrix_inputs(compiled.DOF):
        for name, arguments in (("jacobian", (q,)), ("twist", (zeros, q))):
            with pytest.raises(TypeError, match="is a numpy.matrix") as error:
                getattr(compiled, name)(*arguments)
            with pytest.raises(TypeError) as expected:
                getattr(module, name)(*arguments)
            assert str(error.value) == str(expected.value) and "\n" not in str(error.value)


def test_compiled_masked_input_is_refused(compiled):
    q = np.ma.masked_array(np.zeros(compiled.DOF), mask=[True] + [False] * (compiled.DOF - 1))
    with pytest.raises(TypeError, match="q is a masked array"):
        compiled.forward(q)
    with pytest.raises(TypeError, match="qd is a masked array"):
        compiled.twist(np.zeros(compiled.DOF), q)


# -- hostile expressions within the file bounds -------------------------------------------------

HEADER = 'name = "arm"\nangle_unit = "rad"\n'
JOINT = '[[joints]]\nname = "q1"\ntype = "revolute"\nd = {d}\na = 1\nalpha = 0\n'


def robot_text(d: str, parameters: dict[str, str] | None = None) -> str:
    table = "".join(f"{name} = {value}\n" for name, value in (parameters or {}).items())
    return HEADER + ("[parameters]\n" + table if table else "") + JOINT.format(d=d)


def radical_parameters(count: int) -> dict[str, str]:
    """p_k = sqrt(p_{k-1} + sqrt(p_{k-1} + 1)): written out, p_k's default doubles per k."""
    parameters = {"p0": "1.5"}
    for k in range(1, count + 1):
        parameters[f"p{k}"] = f'"sqrt(p{k - 1} + sqrt(p{k - 1} + 1))"'
    return parameters


def fixed_point_sequence(count: int) -> list[float]:
    values = [1.5]
    for _ in range(count):
        values.append(math.sqrt(values[-1] + math.sqrt(values[-1] + 1)))
    return values


HOSTILE = [
    ('"((((1.000000000001**64)**64)**64)**64)**64"', None, "at most 400 digits"),
    ('"(1.000000000001**64)**64"', None, "at most 400 digits"),
    ('"((((p)**64)**64)**64)**64"', {"p": "1.5"}, "nested powers multiply, giving 4096"),
    ('"(((p+1)**64)**64)**64"', {"p": "1.5"}, "nested powers multiply, giving 4096"),
    ('"(p**8)**9"', {"p": "1.5"}, "nested powers multiply, giving 72"),
    ('"(p**-8)**9"', {"p": "1.5"}, "nested powers multiply, giving 72"),
    ('"((9 ** 64) ** 64) ** 64"', None, "overflows"),
    ('"2**sqrt(0-1)"', None, "expected a real numeric exponent"),
    ('"1e-300 * 1e-300"', None, "at most 400 digits"),
    ('"r"', {"p": '"1.000000000001**30"', "r": '"p**64"'}, "parameter 'r': expected exact numbers"),
    ('"s"', {"p": "1.5", "r": '"p**64"', "s": '"r**64"'}, "parameter 's': expected exact numbers"),
    ('"p**64"', {"p": '"1.000000000001**30"'}, "with the parameters' values put in"),
]


@pytest.mark.parametrize("d, parameters, fragment", HOSTILE)
def test_hostile_expressions_are_refused_in_seconds(d, parameters, fragment):
    started = time.perf_counter()
    with pytest.raises(RobotFileError) as error:
        parse_robot(robot_text(d, parameters).encode(), "hostile.toml")
    assert time.perf_counter() - started < 10
    message = str(error.value)
    assert message.startswith("hostile.toml: ") and fragment in message and "\n" not in message


@pytest.mark.parametrize("text, expected", [
    ("(p**8)**8", "p**64"), ("(p**0.5)**64", "p**32"), ("(p**-8)**-8", "p**64"),
    ("(p + 1)**64", "(p + 1)**64"), ("1.5**64", str(sp.Rational(3, 2)**64)),
    ("sqrt(2)**64", "4294967296"), ("1e300 / 1e299", "10"),
])
def test_bounded_powers_and_numbers_are_still_accepted(text, expected):
    p = sp.Symbol("p")
    assert str(parse_expression(text, {"p": p}, allow_pi=False)) == expected


@pytest.mark.parametrize("count", [18, 39])
def test_nested_radicals_over_parameters_stay_fast_and_right(count):
    started = time.perf_counter()
    robot = parse_robot(robot_text(f'"p{count}"', radical_parameters(count)).encode(), "radicals.toml")
    assert time.perf_counter() - started < 15, "parameters doubling in size were walked in full"
    expected = fixed_point_sequence(count)
    for parameter, value in zip(robot.parameters, expected, strict=True):
        assert float(parameter.value) == pytest.approx(value, rel=1e-14)
    module = import_generated(robot, "numpy")
    assert time.perf_counter() - started < 30
    assert module.forward(np.zeros(1))[2, 3] == pytest.approx(expected[-1], rel=1e-14)
    assert module.PARAMETER_DEFAULTS[-1] == pytest.approx(expected[-1], rel=1e-14)


def test_small_parameter_defaults_stay_exact():
    robot = parse_robot(robot_text('"b"', {"a": "90", "b": '"a / 4 + sqrt(2)"'}).encode(), "x.toml")
    assert robot.parameters[1].value == sp.Rational(45, 2) + sp.sqrt(2)


HOSTILE_FILE = DATA / "bad" / "hardening_power_complex_exponent.toml"


@pytest.mark.parametrize("command", [["generate", "--out", "out"], *(
    pytest.param(command, marks=pytest.mark.exhaustive)
    for command in (["show"], ["verify"], ["export-urdf", "-o", "arm.urdf"]))])
def test_a_complex_exponent_is_one_clear_line_in_every_command(command, tmp_path):
    arguments = [command[0], str(HOSTILE_FILE), *command[1:]]
    result = subprocess.run([sys.executable, "-m", "derive", *arguments], cwd=tmp_path,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "expected a real numeric exponent" in lines[0], result.stderr
    assert "Traceback" not in result.stderr and list(tmp_path.iterdir()) == []


# -- the derivation's budget ------------------------------------------------------------------

def chain_text(count: int, alphas: list[int], *, symbolic: bool = False, planar: bool = False) -> str:
    lines = ['name = "chain"', 'angle_unit = "deg"', 'length_unit = "m"']
    if symbolic:
        lines.append("[parameters]")
        for i in range(count):
            lines += [f"a{i + 1} = {0.3 + 0.01 * i:.2f}", f"d{i + 1} = {0.1 + 0.01 * i:.2f}"]
    for i in range(count):
        d = f'"d{i + 1}"' if symbolic else f"{0 if planar else 0.1 + 0.01 * i:.2f}"
        a = f'"a{i + 1}"' if symbolic else f"{0.3 + 0.01 * i:.2f}"
        lines += ["[[joints]]", f'name = "j{i + 1}"', 'type = "revolute"', f"d = {d}",
                  f"a = {a}", f"alpha = {alphas[i % len(alphas)]}"]
    return "\n".join(lines) + "\n"


ODD_TWISTS = [37, -61, 23, 71, -47, 53, -29, 41, -17, 67, -43, 31, 59, -73, 19, -13]


@pytest.mark.exhaustive
def test_a_chain_beyond_the_operation_budget_stops_with_the_message(monkeypatch):
    # Below the recursive form's threshold (10,000), so the closed forms reach it first: at
    # about 7 joints.
    monkeypatch.setattr(budget, "MAX_OPERATIONS", 2_000)
    robot = parse_robot(chain_text(16, ODD_TWISTS).encode(), "odd.toml")
    started = time.perf_counter()
    with pytest.raises(BudgetError) as error:
        derive_kinematics(robot)
    assert time.perf_counter() - started < 60
    message = str(error.value)
    assert message.startswith("odd.toml: this chain needs more than 2,000 operations (H_0^")
    assert "\n" not in message and isinstance(error.value, RobotFileError)


def test_the_budget_error_is_one_line_and_exit_2_from_the_command_line(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(budget, "MAX_OPERATIONS", 300)  # passed within a second
    path = tmp_path / "odd.toml"
    path.write_text(chain_text(16, ODD_TWISTS))
    assert main(["generate", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"derive: error: {path}: this chain needs more than")
    assert not (tmp_path / "out").exists()


def test_the_wall_time_budget_stops_a_derivation(monkeypatch):
    monkeypatch.setattr(budget, "MAX_SECONDS", 0.0)
    robot = parse_robot(chain_text(4, ODD_TWISTS).encode(), "odd.toml")
    with pytest.raises(BudgetError, match=r"odd.toml: the derivation needs more than 0 s"):
        derive_kinematics(robot)


def test_the_wall_time_budget_is_checked_inside_the_common_subexpressions(monkeypatch):
    """SymPy's cse takes its symbols from a generator that checks the budget (derive/codegen/
    routine.py), so one routine's CSE stops near the limit instead of after it."""
    import sympy as sp

    import derive.codegen.routine as routine

    robot = parse_robot(chain_text(2, ODD_TWISTS).encode(), "odd.toml")
    x, y = sp.symbols("x y")
    intermediates = [(sp.Symbol(f"_d{k}"), (sp.cos(x) + k) * (sp.sin(y) + 1)) for k in range(3)]
    with budget.derivation(robot) as active:
        active.max_seconds = -1.0  # run out after the derivation started
        with pytest.raises(BudgetError, match=r"odd.toml: .* \(stopped at sharing the terms of "
                           r"coriolis after"):
            routine._shared_terms(intermediates, [x * y], "coriolis")


def test_the_wall_time_budget_is_checked_while_a_recorded_routine_is_read(monkeypatch):
    """The recursions' routines become programs (derive/codegen/program.py), which check the
    budget every CHECK_EVERY definitions: a long routine stops inside, not after."""
    import sympy as sp

    import derive.codegen.program as program

    monkeypatch.setattr(program, "CHECK_EVERY", 2)
    robot = parse_robot(chain_text(2, ODD_TWISTS).encode(), "odd.toml")
    x = sp.Symbol("x")
    definitions = [(sp.Symbol(f"_d{k}"), sp.cos(x) + k) for k in range(6)]
    with budget.derivation(robot) as active:
        active.max_seconds = -1.0
        with pytest.raises(BudgetError, match=r"odd.toml: .* \(stopped at preparing coriolis after"):
            program.program_of(definitions, [[definitions[-1][0]]], {}, "preparing coriolis")


@pytest.mark.exhaustive
def test_a_64_joint_odd_chain_derives_in_the_recursive_form_in_bounded_time():
    """64 joints (the file limit), odd twists, symbolic lengths: the closed forms would grow
    exponentially (this chain was stopped by the operation budget at H_0^13); its recursive
    form is linear (about 4 s on a quiet machine; the limit leaves room for a loaded one),
    and its tool point is right."""
    robot = parse_robot(chain_text(64, ODD_TWISTS, symbolic=True).encode(), "long.toml")
    started = time.perf_counter()
    kin = derive_kinematics(robot)
    assert time.perf_counter() - started < 60
    assert kin.definitions and max(operation_count(entry) for entry in kin.jacobian) < 10_000
    q = np.random.default_rng(3).uniform(-1, 1, 64)
    values = {symbol: value for symbol, value in zip(kin.q, q, strict=True)}
    values.update({p.symbol: p.value for p in robot.parameters})
    for symbol, expression in kin.definitions:
        values[symbol] = sp.Float(expression.xreplace(values))
    point = np.array([float(entry.xreplace(values)) for entry in kin.transforms[-1][:3, 3]])
    frame = np.eye(4)  # standard DH, numerically
    for i, angle in enumerate(q):
        alpha = np.radians(ODD_TWISTS[i % len(ODD_TWISTS)])
        a, d = 0.3 + 0.01 * i, 0.1 + 0.01 * i
        c, s, ca, sa = np.cos(angle), np.sin(angle), np.cos(alpha), np.sin(alpha)
        frame = frame @ np.array([[c, -s * ca, s * sa, a * c], [s, c * ca, -c * sa, a * s],
                                  [0, sa, ca, d], [0, 0, 0, 1]])
    np.testing.assert_allclose(point, frame[:3, 3], atol=1e-9)


@pytest.mark.exhaustive
def test_a_planar_64_joint_arm_is_derived_quickly_and_right():
    robot = parse_robot(chain_text(64, [0], planar=True).encode(), "planar.toml")
    started = time.perf_counter()
    kin = derive_kinematics(robot)
    assert time.perf_counter() - started < 90
    assert max(operation_count(entry) for entry in kin.jacobian) < 10_000, "folded, not nested"
    q = np.random.default_rng(2).uniform(-1, 1, 64)
    angles = np.cumsum(q)
    lengths = 0.3 + 0.01 * np.arange(64)
    values = dict(zip(kin.q, q, strict=True))
    x = float(kin.transforms[-1][0, 3].xreplace(values))
    assert x == pytest.approx(float(np.sum(lengths * np.cos(angles))), rel=1e-12)


def test_budget_checks_do_nothing_outside_a_derivation():
    budget.check("anything", 10**12)
    assert budget.may_fold(10**6)


@pytest.mark.exhaustive
def test_ctrl_c_stops_a_long_derivation_promptly(tmp_path):
    path = tmp_path / "long.toml"
    path.write_text(chain_text(64, ODD_TWISTS, symbolic=True))
    # 64 joints in the recursive form: generating takes far longer than the 6 s waited.
    # Ctrl-C as from a terminal: a run started in the background (``cmd &`` in a script, as
    # CI may start this suite) inherits SIGINT ignored, and derive rightly keeps it so.
    script = ("import signal, sys, derive.symbolic.budget as b\n"
              "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
              "b.MAX_OPERATIONS = 10**300\n"  # no operation limit: only Ctrl-C stops it
              "from derive.cli import main\n"
              "sys.exit(main(sys.argv[1:]))\n")
    process = subprocess.Popen([sys.executable, "-c", script, "generate", str(path), "--out",
                                str(tmp_path / "out")], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    time.sleep(6)  # well inside the derivation (imports take about 2 s)
    assert process.poll() is None, process.communicate()
    process.send_signal(signal.SIGINT)
    started = time.perf_counter()
    try:
        process.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        process.kill()
        pytest.fail("Ctrl-C did not stop derive within 15 s")
    assert time.perf_counter() - started < 15
    assert process.returncode in (130, -signal.SIGINT)
    assert not (tmp_path / "out").exists()
