"""Long chains without parallel axes, where closed forms grow exponentially with the length:
the bounds that decide what is expanded, the generated modules against roboticstoolbox-python,
the LaTeX write-up's fallback to definitions, byte-stable output under other hash seeds, and
the recursive form that chains beyond the closed forms' threshold get (16 and 32 joints).
"""

from __future__ import annotations

import contextlib
import re
from types import ModuleType

import numpy as np
import pytest
import sympy as sp

import derive
import derive.codegen.routine as routine
import derive.symbolic.kinematics as kinematics
from derive.symbolic.kinematics import expanded_terms_bound, operation_count
from derive.check.oracles import full_configuration, moving_columns, toolbox_dynamics, toolbox_robot
from derive.output.render import import_generated, render_robot
from derive.model.robot import load_robot
from tests.test_generate import run_derive, tree
from tests.test_kinematics import import_file
from tests.test_latex_target import assert_no_overfull_boxes, compile_tex, pdflatex  # noqa: F401

# Seven rows, one prismatic, every twist angle odd: no two joint axes are parallel, so the
# entries of H_0^7 and J are nested products far beyond every expansion and printing bound.
ALPHAS = (37, -61, 23, 71, -47, 53, -29)


def long_chain_text() -> str:
    lines = ['name = "long_chain"', 'title = "Seven rows, no two axes parallel"',
             'convention = "standard"', 'angle_unit = "deg"', 'length_unit = "m"']
    for row, alpha in enumerate(ALPHAS):
        lines += ["[[joints]]", f'name = "j{row + 1}"']
        if row == 4:
            lines += ['type = "prismatic"', "theta = 17"]
        else:
            lines += ['type = "revolute"', f"d = {0.1 + 0.02 * row:.2f}"]
        lines += [f"a = {0.3 - 0.03 * row:.2f}", f"alpha = {alpha}"]
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def chain_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("chain") / "long_chain.toml"
    path.write_text(long_chain_text())
    return path


@pytest.fixture(scope="module")
def generated(chain_file):
    # A relative source path, as users write it: the write-up prints it in its first paragraph.
    with contextlib.chdir(chain_file.parent):
        derive.generate(chain_file.name, "generated")
    return chain_file.parent / "generated"


def test_expanded_terms_bound_is_an_upper_bound():
    x, y, z = sp.symbols("x y z")
    cases = [(x + y) * (x - y), (x + y + 1) ** 3 * (z + 1), sp.cos(x + y) * (x + z),
             ((x + y) * (x + z) + y) * (x + 2)]
    for expression in cases:
        bound = expanded_terms_bound(expression, 10**6)
        assert len(sp.Add.make_args(sp.expand(expression))) <= bound
    assert expanded_terms_bound((x + y) * (x - y), 10**6) == 4
    assert expanded_terms_bound((x + y + z) ** 20, 100) == 101  # saturates above the cap


def test_operation_count_counts_the_written_out_tree():
    x, y = sp.symbols("x y")
    assert operation_count(x) == 0
    assert operation_count(sp.cos(x) * y + 2 * x) == 4
    shared = sp.cos(x) + y  # one subtree used twice counts twice, as in printed text
    assert operation_count(shared * (shared + x)) == 2 * operation_count(shared) + 2
    assert operation_count(sp.cos(x) * y + 2 * x) == sp.count_ops(sp.cos(x) * y + 2 * x)


@pytest.mark.exhaustive
def test_long_chain_modules_agree_with_the_toolbox(chain_file, generated, rng):
    robot = load_robot(chain_file)
    numpy_module = import_file(generated / "long_chain" / "kinematics_numpy.py", "_long_numpy")
    casadi_module = import_file(generated / "long_chain" / "kinematics_casadi.py", "_long_casadi")
    oracle = toolbox_robot(robot)
    columns = moving_columns(robot)
    q = rng.uniform(-np.pi, np.pi, size=(20, robot.dof))
    q[:, 4] = rng.uniform(-0.3, 0.3, size=20)
    frames, jacobians = numpy_module.transforms(q), numpy_module.jacobian(q)
    for value, frame, jacobian in zip(q, frames, jacobians, strict=True):
        full = full_configuration(robot, value)
        np.testing.assert_allclose(frame, np.array(oracle.fkine_all(full).A[1:]), atol=1e-12)
        expected = oracle.jacob0(full)[:, columns]
        np.testing.assert_allclose(jacobian, expected, atol=1e-12)
        np.testing.assert_array_equal(numpy_module.jacobian(value), jacobian)
        np.testing.assert_allclose(np.asarray(casadi_module.jacobian(value)), expected, atol=1e-12)


@pytest.mark.exhaustive
def test_long_chain_write_up_falls_back_to_definitions_and_compiles(
    generated, pdflatex, tmp_path  # noqa: F811 - the fixture imported above
):
    tex = (generated / "long_chain" / "derivation.tex").read_text()
    # Long frames by their columns from the previous frame's: H_0^7 = H_0^6 A_7, x_7 = … x_6 …
    assert re.search(r"H_\{0\}\^\{7\} &?= H_\{0\}\^\{6\} A_\{7\}", tex)
    assert re.search(r"^o_\{7\} &= o_\{6\}", tex, re.M)
    assert r"J = \begin{bmatrix} J_{v} \\ \hline J_{\omega} \end{bmatrix}" in tex
    assert r"$o_{7}$: columns 3 and 4 of $H_{0}^{i}$." in tex  # the axes and origins, as text
    assert r"H_{0}^{2} = \begin{bmatrix}" in tex, "short frames are still written out"
    equations = (generated / "long_chain" / "equations.tex").read_text()
    assert "derive:long_chain:H_0_7" in equations and "derive:long_chain:J" in equations
    document = tmp_path / "derivation.tex"
    document.write_text(tex)
    assert_no_overfull_boxes(compile_tex(pdflatex, document))


@pytest.mark.exhaustive
def test_long_chain_output_is_identical_under_another_hash_seed(chain_file, generated):
    other = chain_file.parent / "other"  # the same command from another folder: same headers
    other.mkdir()
    (other / chain_file.name).write_bytes(chain_file.read_bytes())
    result = run_derive("generate", chain_file.name, cwd=other, hash_seed="4242")
    assert result.returncode == 0, result.stderr
    assert tree(other / "generated") == tree(generated)


@pytest.mark.exhaustive
def test_subtree_sharing_alone_gives_the_same_numbers(chain_file, generated, rng, monkeypatch):
    """Entries beyond ``OPT_CSE_MAX_OPERATIONS`` skip SymPy's opt_cse pass: same numbers."""
    monkeypatch.setattr(routine, "CANONICAL_MAX_OPERATIONS", 0)
    monkeypatch.setattr(routine, "OPT_CSE_MAX_OPERATIONS", 0)
    robot = load_robot(chain_file)
    shared_only = import_generated(robot, "numpy")
    committed = import_file(generated / "long_chain" / "kinematics_numpy.py", "_long_numpy_2")
    oracle, columns = toolbox_robot(robot), moving_columns(robot)
    q = rng.uniform(-np.pi, np.pi, size=(10, robot.dof))
    np.testing.assert_allclose(shared_only.jacobian(q), committed.jacobian(q), atol=1e-12)
    for value in q:
        expected = oracle.jacob0(full_configuration(robot, value))[:, columns]
        np.testing.assert_allclose(shared_only.jacobian(value), expected, atol=1e-12)
        np.testing.assert_allclose(shared_only.forward(value),
                                   oracle.fkine(full_configuration(robot, value)).A, atol=1e-12)


# -- the recursive form ------------------------------------------------------------------------
# Chains whose closed forms would exceed kinematics.RECURSIVE_MIN_OPERATIONS are written as
# H_0^i = H_0^{i-1} A_i in intermediate symbols; shorter ones keep their closed forms.


def random_chain_text(joints: int, seed: int) -> str:
    """A seeded chain without parallel axes: twists in ±(10°, 80°), one row in four (after
    the first) prismatic at θ in ±(10°, 80°), lengths 0.05–0.4 m."""
    rng = np.random.default_rng([seed, joints])
    lines = [f'name = "random_{joints}"', 'convention = "standard"', 'angle_unit = "deg"',
             'length_unit = "m"']

    def angle() -> str:
        return f"{rng.choice((-1, 1)) * rng.uniform(10, 80):.1f}"

    for row in range(joints):
        prismatic = row > 0 and rng.random() < 0.25
        lines += ["[[joints]]", f'name = "j{row + 1}"',
                  f'type = "{"prismatic" if prismatic else "revolute"}"',
                  f"theta = {angle()}" if prismatic else f"d = {rng.uniform(0.05, 0.4):.3f}",
                  f"a = {rng.uniform(0.05, 0.4):.3f}", f"alpha = {angle()}"]
    return "\n".join(lines) + "\n"


def generated_modules(robot):
    """The NumPy and CasADi modules of ``robot``, rendered in memory by one derivation."""
    files = render_robot(robot, targets=["numpy", "casadi"]).files
    modules = []
    for target in ("numpy", "casadi"):
        module = ModuleType(f"_{robot.name}_{target}")
        exec(compile(files[f"{robot.name}/kinematics_{target}.py"], module.__name__, "exec"),
             module.__dict__)
        modules.append(module)
    return modules


def assert_modules_agree_with_the_toolbox(robot, numpy_module, casadi_module, rng, samples=5):
    """forward, transforms and jacobian against roboticstoolbox-python's fkine_all / jacob0;
    jacobian_dot against central differences of the module's jacobian along q̇ and between
    the two modules."""
    oracle, columns = toolbox_robot(robot), moving_columns(robot)
    prismatic = [joint.type.value == "prismatic" for joint in robot.moving_joints]
    q = rng.uniform(-np.pi, np.pi, size=(samples, robot.dof))
    q[:, prismatic] = rng.uniform(-0.3, 0.3, size=(samples, sum(prismatic)))
    qd = rng.uniform(-1, 1, size=(samples, robot.dof))
    step = 1e-6
    for value, rate in zip(q, qd, strict=True):
        full = full_configuration(robot, value)
        frames = numpy_module.transforms(value)  # the last one with the tool, as fkine
        np.testing.assert_allclose(frames[:-1], np.array(oracle.fkine_all(full).A[1:-1]),
                                   atol=1e-12)
        np.testing.assert_allclose(frames[-1], oracle.fkine(full).A, atol=1e-12)
        np.testing.assert_allclose(numpy_module.forward(value), oracle.fkine(full).A, atol=1e-12)
        expected = oracle.jacob0(full)[:, columns]
        np.testing.assert_allclose(numpy_module.jacobian(value), expected, atol=1e-12)
        np.testing.assert_allclose(np.asarray(casadi_module.jacobian(value)), expected, atol=1e-12)
        differences = (numpy_module.jacobian(value + step * rate)
                       - numpy_module.jacobian(value - step * rate)) / (2 * step)
        rate_of_jacobian = numpy_module.jacobian_dot(value, rate)
        np.testing.assert_allclose(rate_of_jacobian, differences, atol=1e-7)
        np.testing.assert_allclose(np.asarray(casadi_module.jacobian_dot(value, rate)),
                                   rate_of_jacobian, atol=1e-12)
    # The batched path computes the same as single calls.
    np.testing.assert_allclose(numpy_module.jacobian(q), [numpy_module.jacobian(x) for x in q],
                               atol=1e-15)


@pytest.mark.parametrize("name", ["puma560", *(pytest.param(name, marks=pytest.mark.exhaustive)
                                              for name in ("panda", "long_chain"))])
def test_closed_forms_stay_below_the_threshold(name, chain_file):
    """At the real thresholds: 6- and 7-joint arms keep their closed forms."""
    robot = load_robot(chain_file if name == "long_chain" else name)
    kin = derive.derive_kinematics(robot)
    assert kin.definitions == (), robot.name
    largest = max(operation_count(entry) for entry in (*kin.transforms[-1], *kin.jacobian))
    assert largest <= kinematics.RECURSIVE_MIN_OPERATIONS


@pytest.mark.exhaustive
def test_a_10_joint_chain_in_the_recursive_form_agrees_with_the_toolbox(tmp_path, rng):
    """A 10-joint chain is beyond the closed forms' threshold (its Jacobian's entries would
    have over 10,000 operations): its frames 1–5 keep their closed forms (H_0^5's entries
    have 260 operations), the later ones are named. Frames, J and J̇ of both modules
    against the toolbox and finite differences."""
    path = tmp_path / "random_10.toml"
    path.write_text(random_chain_text(10, seed=7))
    robot = load_robot(path)
    kin = derive.derive_kinematics(robot)
    named = {symbol.name for symbol, _ in kin.definitions}
    assert {"_H6_03", "_H10_23"} <= named and not any(name.startswith("_H5") for name in named)
    assert all(entry.free_symbols <= set(kin.q) for entry in kin.transforms[4])  # closed
    assert max(operation_count(expression) for _, expression in kin.definitions) <= 3_000
    assert max(operation_count(entry) for entry in kin.jacobian) < 1_000
    assert_modules_agree_with_the_toolbox(robot, *generated_modules(robot), rng)


def test_a_tool_and_a_base_in_the_recursive_form(tmp_path, monkeypatch, rng):
    """A 5-joint chain with base and tool placements, the recursive form's thresholds
    lowered so that it starts at the third frame (the default run's representative of the
    recursive form; the 10-, 16- and 32-joint chains run with -m exhaustive)."""
    monkeypatch.setattr(kinematics, "RECURSIVE_MIN_OPERATIONS", 60)
    monkeypatch.setattr(kinematics, "RECURSIVE_FRAME_OPERATIONS", 30)
    path = tmp_path / "random_5.toml"
    path.write_text(random_chain_text(5, seed=3) + "[base]\nxyz = [0.1, -0.2, 0.3]\n"
                    "rpy = [10, 20, 30]\n[tool]\nxyz = [0.05, 0.0, 0.12]\nrpy = [0, 90, 0]\n")
    robot = load_robot(path)
    kin = derive.derive_kinematics(robot)
    named = {symbol.name for symbol, _ in kin.definitions}
    assert {"_H3_00", "_Ht_03"} <= named and not any(name.startswith("_H2") for name in named)
    assert_modules_agree_with_the_toolbox(robot, *generated_modules(robot), rng)


@pytest.fixture(scope="module", params=[16, 32])
def random_generated(request, tmp_path_factory):
    folder = tmp_path_factory.mktemp(f"random_{request.param}")
    path = folder / f"random_{request.param}.toml"
    path.write_text(random_chain_text(request.param, seed=2026))
    with contextlib.chdir(folder):
        derive.generate(path.name, "generated")
    return path, folder / "generated"


@pytest.mark.exhaustive
def test_random_16_and_32_joint_chains_agree_with_the_toolbox(random_generated, rng):
    path, generated = random_generated
    robot = load_robot(path)
    assert derive.derive_kinematics(robot).definitions, "the recursive form"
    folder = generated / robot.name
    assert_modules_agree_with_the_toolbox(
        robot, import_file(folder / "kinematics_numpy.py", f"_{robot.name}_numpy"),
        import_file(folder / "kinematics_casadi.py", f"_{robot.name}_casadi"), rng)


@pytest.mark.exhaustive
def test_random_chain_write_ups_compile_without_overfull_boxes(
    random_generated, pdflatex, tmp_path  # noqa: F811 - the fixture imported above
):
    path, generated = random_generated
    tex = (generated / path.stem / "derivation.tex").read_text()
    assert not re.search(r"_H\d|_Ht_|_omega|_later", tex), "no intermediate symbol is printed"
    last = path.stem.split("_")[1]
    assert re.search(rf"H_\{{0\}}\^\{{{last}\}} &?= H_\{{0\}}\^\{{{int(last) - 1}\}} A_\{{{last}\}}", tex)
    document = tmp_path / "derivation.tex"
    document.write_text(tex)
    assert_no_overfull_boxes(compile_tex(pdflatex, document))


@pytest.mark.exhaustive
@pytest.mark.parametrize("random_generated", [16], indirect=True)
def test_recursive_form_output_is_identical_under_another_hash_seed(random_generated):
    path, generated = random_generated
    other = path.parent / "other"
    other.mkdir()
    (other / path.name).write_bytes(path.read_bytes())
    result = run_derive("generate", path.name, cwd=other, hash_seed="4242")
    assert result.returncode == 0, result.stderr
    assert tree(other / "generated") == tree(generated)


@pytest.mark.exhaustive
def test_a_long_chain_with_inertial_data(tmp_path, rng, pdflatex):  # noqa: F811
    """Dynamics over a chain in the recursive form: inverse dynamics and the mass matrix
    against the toolbox; the write-up names M, g and C (their closed forms are not built)
    and compiles."""
    text = random_chain_text(10, seed=7).replace(
        'type = "', 'mass = 1.5\ncom = [0.01, -0.02, 0.03]\n'
        'inertia = { xx = 0.02, yy = 0.03, zz = 0.04 }\ntype = "')
    (tmp_path / "random_10.toml").write_text(text)
    with contextlib.chdir(tmp_path):  # a relative path, as the write-up's first paragraph prints it
        robot = load_robot("random_10.toml")
        files = render_robot(robot, targets=["numpy", "latex"]).files
    assert robot.has_dynamics
    module = ModuleType("_random_10_dynamics")
    exec(compile(files["random_10/kinematics_numpy.py"], module.__name__, "exec"), module.__dict__)
    oracle = toolbox_dynamics(robot)
    for _ in range(3):
        q, qd, qdd = rng.uniform(-1, 1, (3, robot.dof))
        np.testing.assert_allclose(module.inverse_dynamics(q, qd, qdd),
                                   oracle.inverse_dynamics(q, qd, qdd), atol=1e-10)
        np.testing.assert_allclose(module.mass_matrix(q), oracle.mass_matrix(q), atol=1e-10)
    tex = files["random_10/derivation.tex"]
    assert "Not written out (over 60 operations): $M_{1,1}$," in tex  # a note is text
    assert not re.search(r"_H\d|_omega|_later|_M_\d|_C_\d|_g_\d", tex)
    document = tmp_path / "derivation.tex"
    document.write_text(tex)
    assert_no_overfull_boxes(compile_tex(pdflatex, document))


def test_chains_beyond_the_identification_bound_leave_out_the_regressor(tmp_path, monkeypatch):
    """Above IDENTIFICATION_MAX_DOF joints (lowered here to 2) a chain with inertial data gets
    no regressor routines, with one note; the rest of its dynamics is there and runs."""
    import derive.codegen.identification_routines as identification_routines

    monkeypatch.setattr(identification_routines, "IDENTIFICATION_MAX_DOF", 2)
    text = random_chain_text(3, seed=7).replace(
        'type = "', 'mass = 1.5\ncom = [0.01, -0.02, 0.03]\n'
        'inertia = { xx = 0.02, yy = 0.03, zz = 0.04 }\ntype = "')
    (tmp_path / "random_3.toml").write_text(text)
    notes: list[str] = []
    robot = load_robot(tmp_path / "random_3.toml")
    files = render_robot(robot, targets=["numpy", "casadi"], note=notes.append).files
    assert notes == ["random_3: regressor, base_regressor and base_parameters left out "
                     "(3 joints, more than 2)"]
    module = ModuleType("_random_3_dynamics")
    exec(compile(files["random_3/kinematics_numpy.py"], module.__name__, "exec"), module.__dict__)
    assert not hasattr(module, "regressor") and not hasattr(module, "base_parameters")
    assert module.inverse_dynamics(np.zeros(3), np.zeros(3), np.zeros(3)).shape == (3,)
    assert "def regressor" not in files["random_3/kinematics_casadi.py"]
    from derive.compiled import compiled_functions

    arm = compiled_functions(robot)  # the compiled path leaves them out too
    assert not hasattr(arm, "regressor") and not hasattr(arm, "base_regressor")
    np.testing.assert_allclose(arm.inverse_dynamics(np.zeros(3), np.zeros(3), np.zeros(3)),
                               module.inverse_dynamics(np.zeros(3), np.zeros(3), np.zeros(3)),
                               rtol=1e-12, atol=1e-12)
