"""Long chains without parallel axes, where closed forms grow exponentially with the length:
the bounds that decide what is expanded, the generated modules against roboticstoolbox-python,
the LaTeX write-up's fallback to definitions, and byte-stable output under other hash seeds.
"""

from __future__ import annotations

import contextlib
import re

import numpy as np
import pytest
import sympy as sp

import derive
import derive.codegen.routine as routine
from derive.kinematics import expanded_terms_bound, operation_count
from derive.oracles import full_configuration, moving_columns, toolbox_robot
from derive.render import import_generated
from derive.robot import load_robot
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
    assert r"J = \begin{bmatrix} J_{1} & \cdots & J_{7} \end{bmatrix}" in tex
    assert r"\text{columns 3 and 4 of } H_{0}^{i}" in tex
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
