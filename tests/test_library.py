"""Every built-in robot's committed NumPy and CasADi modules, and hypothesis-made random
chains, against roboticstoolbox-python's DHRobot and against finite differences.

Agreement is relative to the arm's size: translations and the linear Jacobian rows of
revolute columns are divided by the largest translation the toolbox reports (at least one
length unit), everything else is unitless already.
"""

from __future__ import annotations

from types import ModuleType

import casadi
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from derive.output.render import import_generated
from derive.model.robot import JointType, Robot, builtin_robot_names, load_robot, parse_robot
from tests.conftest import committed_module
from tests.oracles import ToolboxOracle

RTOL = 1e-9  # against the toolbox: the same closed form, evaluated differently
FD_RTOL = 1e-6  # central differences, step 1e-5: truncation and rounding errors ~1e-10
FD_STEP = 1e-5
PRISMATIC_RANGE = {"mm": 300.0, "m": 0.3}  # stroke sampled where a file gives no limits


def configurations(robot: Robot, count: int, rng: np.random.Generator) -> np.ndarray:
    """(count, DOF), uniform within the file's limits; ±π or ±PRISMATIC_RANGE without."""
    bounds = []
    for joint in robot.moving_joints:
        stroke = PRISMATIC_RANGE[robot.length_unit]
        default = (-np.pi, np.pi) if joint.type is JointType.REVOLUTE else (-stroke, stroke)
        bounds.append(joint.limits or default)
    low, high = np.array(bounds).T
    return rng.uniform(low, high, size=(count, robot.dof))


def unitless_transforms(transforms, size: float) -> np.ndarray:
    """(..., 4, 4) transforms with their translations divided by ``size``."""
    transforms = np.array(transforms, dtype=float)
    transforms[..., :3, 3] /= size
    return transforms


def unitless_jacobian(jacobian, robot: Robot, size: float) -> np.ndarray:
    """(..., 6, DOF) Jacobian with the linear rows of revolute columns divided by ``size``."""
    jacobian = np.array(jacobian, dtype=float)
    revolute = [joint.type is JointType.REVOLUTE for joint in robot.moving_joints]
    jacobian[..., :3, revolute] /= size
    return jacobian


def arm_size(oracle_transforms: np.ndarray) -> float:
    """The largest translation of the oracle's frames, at least one length unit."""
    return max(1.0, float(np.abs(oracle_transforms[..., :3, 3]).max()))


def assert_matches(robot: Robot, transforms, forward, jacobian, oracle_transforms,
                   oracle_jacobian) -> None:
    """Module results (N, 4, 4), (4, 4), (6, DOF) equal the oracle's to RTOL of the arm size."""
    size = arm_size(oracle_transforms)
    expected = unitless_transforms(oracle_transforms, size)
    np.testing.assert_allclose(unitless_transforms(transforms, size), expected, rtol=0, atol=RTOL)
    np.testing.assert_allclose(unitless_transforms(forward, size), expected[-1], rtol=0, atol=RTOL)
    np.testing.assert_allclose(unitless_jacobian(jacobian, robot, size),
                               unitless_jacobian(oracle_jacobian, robot, size), rtol=0, atol=RTOL)


def casadi_results(module: ModuleType, q: np.ndarray):
    """(transforms (N, 4, 4), forward (4, 4), jacobian (6, DOF)) of a CasADi module at q."""
    transforms = np.array([casadi.DM(value).full() for value in module.transforms.call([q])])
    (forward,) = module.forward.call([q])
    (jacobian,) = module.jacobian.call([q])
    return transforms, casadi.DM(forward).full(), casadi.DM(jacobian).full()


def finite_difference_jacobian(robot: Robot, forward, q: np.ndarray, size: float) -> np.ndarray:
    """(6, DOF): central differences of forward (q → 4×4), rows [ṗ; ω], ω from Ṙ Rᵀ."""
    rotation = forward(q)[:3, :3]
    columns = []
    for j, joint in enumerate(robot.moving_joints):
        step = FD_STEP if joint.type is JointType.REVOLUTE else FD_STEP * size
        offset = np.zeros_like(q)
        offset[j] = step
        rate = (forward(q + offset) - forward(q - offset)) / (2 * step)
        spin = rate[:3, :3] @ rotation.T
        np.testing.assert_allclose(spin + spin.T, 0, atol=FD_RTOL)  # Ṙ Rᵀ is skew-symmetric
        columns.append([*rate[:3, 3], spin[2, 1], spin[0, 2], spin[1, 0]])
    return np.array(columns).T


def check_against_oracles(robot: Robot, numpy_module: ModuleType, casadi_module: ModuleType,
                          q: np.ndarray) -> None:
    oracle = ToolboxOracle(robot)
    assert numpy_module.DOF == casadi_module.DOF == robot.dof
    for x in q:
        expected_transforms, expected_jacobian = oracle.transforms(x), oracle.jacobian(x)
        assert_matches(robot, numpy_module.transforms(x), numpy_module.forward(x),
                       numpy_module.jacobian(x), expected_transforms, expected_jacobian)
        assert_matches(robot, *casadi_results(casadi_module, x), expected_transforms,
                       expected_jacobian)
        size = arm_size(expected_transforms)
        for forward, jacobian in (
            (numpy_module.forward, numpy_module.jacobian(x)),
            (lambda y: casadi.DM(casadi_module.forward(y)).full(),
             casadi.DM(casadi_module.jacobian(x)).full()),
        ):
            differences = finite_difference_jacobian(robot, forward, x, size)
            np.testing.assert_allclose(unitless_jacobian(jacobian, robot, size),
                                       unitless_jacobian(differences, robot, size),
                                       rtol=0, atol=FD_RTOL)


@pytest.mark.parametrize("name", builtin_robot_names())
def test_committed_modules_match_the_toolbox_and_finite_differences(name):
    robot = load_robot(name)
    q = configurations(robot, 20, np.random.default_rng(sum(map(ord, name))))
    modules = committed_module(name, "numpy"), committed_module(name, "casadi")
    check_against_oracles(robot, *modules, q)


def test_configurations_cover_the_limits():
    robot = load_robot("panda")
    q = configurations(robot, 2000, np.random.default_rng(0))
    low, high = np.array([joint.limits for joint in robot.moving_joints]).T
    assert np.all(q >= low) and np.all(q <= high)
    margin = 0.01 * (high - low)
    assert np.all(q.min(axis=0) < low + margin) and np.all(q.max(axis=0) > high - margin)


# -- random chains ---------------------------------------------------------------------------
# Constant angles are multiples of 90°, with at most GENERIC_ANGLES rows (and the base and
# tool) at other multiples of 15°: odd angles make every product of sines and cosines a sum
# SymPy must expand and fold, and with all rows at them an 8-row chain takes minutes to derive
# (see the report). Lengths are short decimals, so every example derives in about a second.

GENERIC_ANGLES = 2
RIGHT_ANGLES = st.sampled_from([0, 6, -6, 12])  # in units of 15°
ODD_ANGLES = st.sampled_from([1, -1, 2, -3, 3, 4, -5, 7, 8, -9, 10, -11])
LENGTHS = st.integers(-10, 10)  # in units of 0.05


def angle_text(steps: int, unit: str) -> str:
    """``steps`` × 15° as the file writes it: degrees, or a multiple of pi in a radian file."""
    return str(15 * steps) if unit == "deg" else f'"{steps} * pi / 12"'


def length_text(steps: int) -> str:
    return f"{steps * 0.05:.2f}"


@st.composite
def chains(draw) -> str:
    """The TOML text of a random chain: 1–8 rows, both conventions, base and tool."""
    unit = draw(st.sampled_from(["deg", "rad"]))
    rows = draw(st.integers(1, 8))
    kinds = st.sampled_from(["revolute", "prismatic", "fixed"])
    types = draw(st.lists(kinds, min_size=rows, max_size=rows))
    if all(kind == "fixed" for kind in types):
        types[draw(st.integers(0, rows - 1))] = draw(st.sampled_from(["revolute", "prismatic"]))
    odd_rows = set(draw(st.lists(st.integers(0, rows - 1), max_size=GENERIC_ANGLES)))

    def angle(row: int | None) -> str:
        odd = row is None or row in odd_rows
        return angle_text(draw(ODD_ANGLES if odd else RIGHT_ANGLES), unit)

    def length() -> str:
        return length_text(draw(LENGTHS))

    lines = [
        'name = "chain"',
        f'convention = "{draw(st.sampled_from(["standard", "modified"]))}"',
        f'angle_unit = "{unit}"',
        'length_unit = "m"',
    ]
    for table in ("base", "tool"):
        if draw(st.booleans()):
            lines += [f"[{table}]", f"xyz = [{length()}, {length()}, {length()}]",
                      f"rpy = [{angle(None)}, {angle(None)}, {angle(None)}]"]
    for row, kind in enumerate(types):
        lines += ["[[joints]]", f'name = "j{row + 1}"', f'type = "{kind}"',
                  f"a = {length()}", f"alpha = {angle(row)}"]
        if kind != "revolute":
            lines.append(f"theta = {angle(row)}")
        if kind != "prismatic":
            lines.append(f"d = {length()}")
        if kind == "revolute" and draw(st.booleans()):
            lines.append(f"offset = {angle(row)}")
        if kind == "prismatic" and draw(st.booleans()):
            lines.append(f"offset = {length()}")
    return "\n".join(lines) + "\n"


@pytest.mark.exhaustive  # 20 random chains derived; the committed modules are checked above
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=chains(), seed=st.integers(0, 2**32 - 1))
def test_random_chains_match_the_toolbox_and_finite_differences(text, seed):
    robot = parse_robot(text.encode(), "chain.toml")
    q = configurations(robot, 3, np.random.default_rng(seed))
    modules = import_generated(robot, "numpy"), import_generated(robot, "casadi")
    check_against_oracles(robot, *modules, q)
