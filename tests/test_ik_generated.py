"""Generated closed-form inverse kinematics (issue 27): the NumPy module, the CasADi module and
the compiled library's ``inverse_kinematics``.

The modules are rendered in memory (derive.output.render.import_targets) from the robots
without their inertial data (the same frames, no dynamics to derive), so the tests do not
depend on a regenerated ``generated/``. Expected values come from outside the solver: the
pose a random configuration within the limits reaches under the module's own ``forward``
(every real row reaches it to 1e-9, the configuration is among the rows modulo 2π), the
solution sets of ur-analytic-ik (pip ur-analytic-ik 0.1.0.post3) and ik-geo (pip ik-geo
1.0.3, its three_parallel_two_intersecting solver) for the UR5, and the three
implementations against each other.
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from derive.cli import main
from derive.codegen.ik_routines import ik_summary
from derive.compiled import extension
from derive.compiled.functions import compiled_functions
from derive.model.robot import JointType, load_robot, without_inertial_data
from derive.output.render import import_targets
from derive.symbolic.ik import ClosedFormIk, closed_form_ik
from derive.symbolic.kinematics import derive_kinematics
from tests.test_ik import axes_at, same_sets, wrist_centre

DATA = Path(__file__).parent / "data" / "robots"
CONFIGURATIONS = 300
TOLERANCE = 1e-9  # × max(1, the pose's largest coordinate): FK of a row against the pose
AGREEMENT = 1e-7  # rad or length unit: NumPy, CasADi and compiled rows (near-singular poses
# amplify the last bits of sin and cos: a UR5 with q5 = 3e-4 rad differs by 2e-9)
BUILT_IN = ["puma560", "stanford_arm", "ur5", "denso_hsr", "spong_scara", "planar_2r", "panda"]
UNSEEN = [str(DATA / name) for name in ("iiwa14_dh.toml", "kr210_modified.toml", "irb140_dh.toml")]
ARMS = BUILT_IN + UNSEEN
# The default selection: the 6-joint kinds, a SCARA, a planar arm and a free joint (the
# Panda's q6); every arm with -m exhaustive (rendering and compiling take 5 to 15 s an arm).
DEFAULT_ROUND_TRIP = {"puma560", "stanford_arm", "ur5", "denso_hsr", "planar_2r", "panda",
                      "kr210_modified"}
DEFAULT_AGREEMENT = {"puma560", "ur5", "denso_hsr"}


def arms(default: set[str]) -> list:
    """ARMS as parameters, those not in ``default`` marked exhaustive."""
    return [pytest.param(name, id=Path(name).stem,
                         marks=() if Path(name).stem in default else pytest.mark.exhaustive)
            for name in ARMS]


@cache
def modules(name: str) -> dict[str, ModuleType]:
    return import_targets(without_inertial_data(load_robot(name)), ["numpy", "casadi"])


@cache
def record(name: str) -> ClosedFormIk:
    """The symbolic solution: its windows and what of the pose it controls."""
    ik = closed_form_ik(derive_kinematics(load_robot(name)))
    assert isinstance(ik, ClosedFormIk)
    return ik


@cache
def compiled(name: str, cache_dir: Path):
    return compiled_functions(without_inertial_data(load_robot(name)), cache_dir=cache_dir)


def configurations(name: str, count: int, seed: int = 0) -> np.ndarray:
    """(count, DOF) within the joint limits (unlimited revolute joints in (−π, π],
    unlimited prismatic ones in [0.1, 0.5] of the length unit)."""
    rng = np.random.default_rng(seed)
    columns = []
    for joint in load_robot(name).moving_joints:
        default = (-math.pi, math.pi) if joint.type is JointType.REVOLUTE else (0.1, 0.5)
        low, high = joint.limits if joint.limits is not None else default
        columns.append(rng.uniform(max(low, -2 * math.pi), min(high, 2 * math.pi), count))
    return np.stack(columns, axis=1)


def free_values(module: ModuleType, q: np.ndarray) -> tuple[np.ndarray, ...]:
    """The ``free`` argument for configurations ``q`` (none without a free joint)."""
    if module.IK_FREE_JOINT is None:
        return ()
    return (q[..., module.JOINT_NAMES.index(module.IK_FREE_JOINT)],)


def revolute(module: ModuleType) -> np.ndarray:
    return np.array([kind == "revolute" for kind in module.JOINT_TYPES])


def difference(module: ModuleType, first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """|first − second|, revolute columns modulo 2π; broadcasts."""
    gap = np.asarray(first, dtype=float) - np.asarray(second, dtype=float)
    wrapped = np.abs(np.angle(np.exp(1j * gap)))
    return np.where(revolute(module), wrapped, np.abs(gap))


def same_rows(first: np.ndarray, second: np.ndarray, tolerance: float) -> bool:
    """The same NaN rows and the other entries within ``tolerance``."""
    return np.array_equal(np.isnan(first), np.isnan(second)) and bool(
        np.nan_to_num(np.abs(first - second)).max(initial=0.0) <= tolerance)


@pytest.mark.parametrize("name", arms(DEFAULT_ROUND_TRIP))
def test_every_row_reaches_the_pose_and_q_is_among_them(name):
    numpy_module = modules(name)["numpy"]
    q = configurations(name, CONFIGURATIONS)
    poses = numpy_module.forward(q)
    rows = numpy_module.inverse_kinematics(poses, *free_values(numpy_module, q))
    assert rows.shape == (CONFIGURATIONS, numpy_module.IK_SOLUTIONS, numpy_module.DOF)
    nan = np.isnan(rows)
    assert np.array_equal(nan.any(axis=2), nan.all(axis=2)), "a row is real or all NaN"
    real = ~nan.any(axis=2)
    reached = numpy_module.forward(np.where(real[..., None], rows, 0.0))
    error = reached - poses[:, None]
    if record(name).controls == "position":
        error = error[..., :3, 3]  # a planar 2R arm reaches the position alone
    scale = np.maximum(1.0, np.abs(poses[:, :3, 3]).max(axis=1))
    worst = np.abs(error).reshape(CONFIGURATIONS, numpy_module.IK_SOLUTIONS, -1).max(axis=2)
    assert (worst[real] <= TOLERANCE * np.broadcast_to(scale[:, None], real.shape)[real]).all()
    gaps = np.where(real, difference(numpy_module, rows, q[:, None]).max(axis=2), np.inf)
    assert (gaps.min(axis=1) <= 1e-7).all(), "the configuration that made the pose is a row"
    low = np.array([-math.pi if window is None else window for window in record(name).windows])
    angles = rows[..., revolute(numpy_module)][real]
    assert ((angles > low[revolute(numpy_module)] - 1e-12)
            & (angles <= low[revolute(numpy_module)] + 2 * math.pi + 1e-12)).all()


@pytest.mark.parametrize("name", arms(DEFAULT_AGREEMENT))
def test_batched_single_out_numpy_casadi_and_compiled_agree(name, compiled_cache):
    numpy_module, casadi_module = modules(name)["numpy"], modules(name)["casadi"]
    fast = compiled(name, compiled_cache)
    q = configurations(name, 40, seed=1)
    poses = numpy_module.forward(q)
    free = free_values(numpy_module, q)
    batched = numpy_module.inverse_kinematics(poses, *free)
    for k in range(5):
        single = numpy_module.inverse_kinematics(poses[k], *(float(value[k]) for value in free))
        assert same_rows(single, batched[k], 1e-12)
        casadi_rows = np.asarray(casadi_module.inverse_kinematics(
            casadi_module.forward(q[k]), *(float(value[k]) for value in free)))
        assert same_rows(casadi_rows, batched[k], AGREEMENT)
        branch = casadi_module.inverse_kinematics_branch(
            poses[k], *(float(value[k]) for value in free), 1)
        assert same_rows(np.asarray(branch).ravel(), batched[k, 1], AGREEMENT)
        compiled_single = fast.inverse_kinematics(poses[k], *(float(value[k]) for value in free))
        assert same_rows(compiled_single, batched[k], AGREEMENT)
    out = np.empty_like(batched)
    assert numpy_module.inverse_kinematics(poses, *free, out=out) is out
    assert same_rows(out, batched, 0.0)
    assert same_rows(numpy_module.inverse_kinematics(poses[:, :3], *free), batched, 0.0)
    assert same_rows(casadi_module.inverse_kinematics_batch(poses, *free), batched, AGREEMENT)
    compiled_out = np.empty_like(batched)
    assert fast.inverse_kinematics(poses, *free, out=compiled_out) is compiled_out
    assert same_rows(compiled_out, batched, AGREEMENT)
    grid = poses.reshape(4, 10, 4, 4)
    shaped = [value.reshape(4, 10) for value in free]
    assert numpy_module.inverse_kinematics(grid, *shaped).shape == (4, 10, *batched.shape[1:])
    assert same_rows(fast.inverse_kinematics(grid, *shaped).reshape(batched.shape), batched,
                     AGREEMENT)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_compiled_single_call_in_c_and_every_other_call_passed_on(name, compiled_cache):
    """With the C extension built, a plain (4, 4) float64 pose (and a float free value) is
    solved in C; lists, other layouts, NumPy scalars, batches and a wrong ``out`` go to the
    Python entry point, with the same rows and errors."""
    numpy_module = modules(name)["numpy"]
    fast = compiled(name, compiled_cache)
    q = configurations(name, 1, seed=3)[0]
    pose = numpy_module.forward(q)
    free = tuple(float(value) for value in free_values(numpy_module, q))
    if extension.compile_flags() is not None:  # the headers are there: the C entry point is built
        assert fast.extension is not None
        assert type(fast.inverse_kinematics).__name__ == "builtin_function_or_method"
    rows = fast.inverse_kinematics(pose, *free)
    assert rows.shape == (numpy_module.IK_SOLUTIONS, numpy_module.DOF)
    assert same_rows(rows, numpy_module.inverse_kinematics(pose, *free), AGREEMENT)
    out = np.full_like(rows, 7.0)
    assert fast.inverse_kinematics(pose, *free, out=out) is out
    assert same_rows(out, rows, 0.0)
    assert fast.inverse_kinematics(pose, *free, out=None) is not out
    strided = np.stack([pose, pose], axis=-1)[..., 0]
    for other in (pose.tolist(), np.asfortranarray(pose), strided):
        assert same_rows(fast.inverse_kinematics(other, *free), rows, 0.0)
    assert same_rows(fast.inverse_kinematics(pose[None], *free)[0], rows, AGREEMENT)
    if free:
        assert same_rows(fast.inverse_kinematics(pose, np.float64(free[0])), rows, 0.0)
        assert same_rows(fast.inverse_kinematics(pose, np.array(free[0])), rows, 0.0)
    with pytest.raises(ValueError):
        fast.inverse_kinematics(pose, *free, out=np.empty((1, numpy_module.DOF)))
    with pytest.raises(ValueError, match="pose must have shape"):
        fast.inverse_kinematics(np.zeros((4, 3)), *free)
    with pytest.raises(TypeError):
        fast.inverse_kinematics(pose, *free, result=out)


def test_compiled_atan2_within_2_ulp_of_libm(tmp_path):
    """The compiled library's atan2 (ATAN2_PRELUDE) against Python's (libm's) on random pairs
    over 12 decades and on zeros of both signs, infinities, NaN and subnormals."""
    import ctypes

    from derive.compiled.cache import compile_library
    from derive.compiled.functions import find_compiler
    from derive.compiled.ik import ATAN2_PRELUDE

    source = tmp_path / "atan2.c"
    source.write_text(ATAN2_PRELUDE + "double probe(double y, double x) { return atan2(y, x); }\n")
    compile_library(find_compiler(), source, tmp_path / "atan2.so")
    probe = ctypes.CDLL(str(tmp_path / "atan2.so")).probe
    probe.restype, probe.argtypes = ctypes.c_double, [ctypes.c_double, ctypes.c_double]
    rng = np.random.default_rng(4)
    scale = 10.0 ** rng.uniform(-6, 6, (2, 20_000))
    for y, x in (rng.uniform(-1, 1, (2, 20_000)) * scale).T:
        expected = math.atan2(y, x)
        assert abs(probe(y, x) - expected) <= 2 * math.ulp(expected), (y, x)
    special = [0.0, -0.0, 1.0, -1.0, math.inf, -math.inf, math.nan, 5e-324, -1e-310]
    for y in special:
        for x in special:
            expected, got = math.atan2(y, x), probe(y, x)
            assert (math.isnan(expected) and math.isnan(got)) or (
                abs(got - expected) <= 2 * math.ulp(expected)
                and math.copysign(1, got) == math.copysign(1, expected)), (y, x)


def test_constants_and_free_joint():
    expected = {"puma560": (8, None), "ur5": (8, None), "denso_hsr": (2, None),
                "planar_2r": (2, None), "panda": (8, "q6")}
    for name, (solutions, free) in expected.items():
        for module in modules(name).values():
            assert (module.IK_SOLUTIONS, module.IK_FREE_JOINT) == (solutions, free), name
    with pytest.raises(TypeError):
        modules("panda")["numpy"].inverse_kinematics(np.eye(4))  # q6's value is required
    with pytest.raises(ValueError, match="pose must have shape"):
        modules("ur5")["numpy"].inverse_kinematics(np.zeros(6))


def test_unreachable_pose_is_all_nan():
    numpy_module = modules("puma560")["numpy"]
    pose = numpy_module.forward(np.zeros(6))
    pose[:3, 3] = [5.0, 0.0, 0.0]
    assert np.isnan(numpy_module.inverse_kinematics(pose)).all()
    assert np.isnan(numpy_module.inverse_kinematics(np.stack([pose, pose]))).all()
    assert np.isnan(np.asarray(modules("puma560")["casadi"].inverse_kinematics(pose))).all()


def test_ur5_solution_set_equals_ur_analytic_ik_and_ik_geo():
    """ur-analytic-ik's UR5 has the built-in's DH frames; ik-geo's solver is given the axes
    at q = 0 (h2 ∥ h3 ∥ h4, axes 5 and 6 meeting) and the offsets between points on them."""
    ur_analytic_ik = pytest.importorskip("ur_analytic_ik")
    ik_geo = pytest.importorskip("ik_geo")
    numpy_module = modules("ur5")["numpy"]
    home = numpy_module.forward(np.zeros(6))
    axes, points = axes_at("ur5", np.zeros(6))
    points[4:] = wrist_centre(axes[4:], points[4:])
    offsets = np.vstack([points[0], np.diff(points, axis=0), home[:3, 3] - points[-1]])
    geo = ik_geo.Robot.three_parallel_two_intersecting(axes, offsets)
    for q in configurations("ur5", 50, seed=2):
        pose = numpy_module.forward(q)
        rows = numpy_module.inverse_kinematics(pose)
        ours = rows[~np.isnan(rows).any(axis=1)]
        theirs = np.array(ur_analytic_ik.ur5.inverse_kinematics(np.ascontiguousarray(pose)))
        assert same_sets("ur5", ours, theirs), q
        geo_rows = [s for s, least_squares in geo.get_ik((pose[:3, :3] @ home[:3, :3].T).T,
                                                          pose[:3, 3]) if not least_squares]
        assert same_sets("ur5", ours, np.array(geo_rows)), q


def test_arm_without_closed_form(tmp_path, compiled_cache, capsys):
    """The Craig arm (4 joints, not all parallel): no inverse_kinematics anywhere, the reason
    in one line, and generate writes the other functions (exit 0)."""
    name = str(DATA / "craig_arm.toml")
    line = ik_summary(load_robot(name))
    assert line.startswith("Inverse kinematics: no closed form: a 4-joint arm") and "\n" not in line
    for module in modules(name).values():
        assert not hasattr(module, "inverse_kinematics")
        assert not hasattr(module, "IK_SOLUTIONS")
        assert line.removeprefix("Inverse kinematics: ") in " ".join(module.__doc__.split())
    assert not hasattr(compiled(name, compiled_cache), "inverse_kinematics")
    assert main(["generate", name, "--out", str(tmp_path / "out"), "--targets", "numpy,casadi",
                 "--quiet"]) == 0
    written = (tmp_path / "out" / "craig_arm" / "kinematics_numpy.py").read_text()
    assert "def forward(" in written and "def inverse_kinematics(" not in written
    capsys.readouterr()
    assert main(["show", name]) == 0
    assert line in capsys.readouterr().out.splitlines()
