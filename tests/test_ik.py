"""Closed-form inverse kinematics (derive.symbolic.ik): detection, and every solution checked.

Expected values come from outside the solver: the pose a random configuration reaches under
derive's forward kinematics (FK(ik(FK(q))) = FK(q), q among the rows), the solution sets of
ik-geo (pip ik-geo 1.0.3; Elias and Wen's subproblem solver) on the Pieper arms and of
ur-analytic-ik (pip ur-analytic-ik 0.1.0.post3) on the UR5, and the families' textbook
solution counts (8 for a 6R Pieper or UR arm, 2 for a SCARA).
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from derive.model.robot import JointType, load_robot
from derive.symbolic.ik import ClosedFormIk, NoClosedForm, closed_form_ik, numpy_inverse_kinematics
from derive.symbolic.ik_families import Family
from derive.symbolic.kinematics import Kinematics, derive_kinematics

DATA = Path(__file__).parent / "data" / "robots"
EXAMPLES = Path(
    importlib.metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots"
    )
)
UR5_URDF = EXAMPLES / "ur_description/urdf/ur5_robot.urdf"
TOLERANCE = 1e-9
NO_CLOSED_FORM_6R = (
    "no closed form: neither the first nor the last three axes meet and no three "
    "consecutive axes are parallel (with the next two meeting); "
    "use derive.optimize.inverse_kinematics"
)

# (robot, family, IK_SOLUTIONS, free joint, every solution real at a generic pose): the last
# is False where a branch may be out of reach (a shoulder offset a1 turned the other way, a
# UR's wrist, an iiwa's given q3); those counts are checked against ik-geo and ur-analytic-ik.
SOLVED = [
    ("puma560", Family.SPHERICAL_WRIST, 8, None, True),
    ("stanford_arm", Family.SPHERICAL_WRIST, 8, None, True),
    ("ur5", Family.THREE_PARALLEL, 8, None, False),
    ("denso_hsr", Family.PARALLEL_AXES, 2, None, True),
    ("spong_scara", Family.PARALLEL_AXES, 2, None, True),
    ("planar_2r", Family.PARALLEL_AXES, 2, None, True),
    (str(DATA / "puma_like.toml"), Family.SPHERICAL_WRIST, 8, None, True),
    (str(DATA / "kr210_modified.toml"), Family.SPHERICAL_WRIST, 8, None, False),
    (str(DATA / "irb140_dh.toml"), Family.SPHERICAL_WRIST, 8, None, False),
    (str(DATA / "iiwa14_dh.toml"), Family.SPHERICAL_WRIST, 8, "q3", False),
    (str(UR5_URDF), Family.THREE_PARALLEL, 8, None, False),
]


@cache
def kinematics(name: str) -> Kinematics:
    tip = "tool0" if name.endswith(".urdf") else None
    return derive_kinematics(load_robot(name, tip=tip) if tip else load_robot(name))


@cache
def solution(name: str) -> ClosedFormIk:
    ik = closed_form_ik(kinematics(name))
    assert isinstance(ik, ClosedFormIk), ik
    return ik


@cache
def solver(name: str):
    return numpy_inverse_kinematics(solution(name))


@cache
def forward(name: str):
    """NumPy FK of the last frame, (DOF,) → (4, 4), from derive's symbolic chain."""
    kin = kinematics(name)
    function = sp.lambdify(kin.q, kin.transforms[-1].xreplace(kin.parameter_values), "numpy")
    return lambda q: np.array(function(*q), dtype=float)


def random_configurations(name: str, count: int, seed: int = 0) -> np.ndarray:
    """(count, DOF) within the joint limits (revolute joints without limits in (−π, π];
    prismatic ones without limits in [0.1, 0.5] of the length unit)."""
    rng = np.random.default_rng(seed)
    columns = []
    for joint in kinematics(name).robot.moving_joints:
        default = (-math.pi, math.pi) if joint.type is JointType.REVOLUTE else (0.1, 0.5)
        low, high = joint.limits if joint.limits is not None else default
        columns.append(rng.uniform(max(low, -2 * math.pi), min(high, 2 * math.pi), count))
    return np.stack(columns, axis=1)


def angle_difference(name: str, first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """|first − second| per joint, revolute joints modulo 2π; broadcasts over rows."""
    difference = np.asarray(first, dtype=float) - np.asarray(second, dtype=float)
    for k, joint in enumerate(kinematics(name).robot.moving_joints):
        if joint.type is JointType.REVOLUTE:
            difference[..., k] = np.angle(np.exp(1j * difference[..., k]))
    return np.abs(difference)


def real_rows(name: str, pose: np.ndarray, q: np.ndarray) -> np.ndarray:
    ik = solution(name)
    free = None if ik.free_joint is None else q[ik.joints.index(ik.free_joint)]
    rows = solver(name)(pose) if free is None else solver(name)(pose, free)
    assert rows.shape == (ik.solutions, len(ik.joints))
    nan = np.isnan(rows)
    assert np.array_equal(nan.any(axis=1), nan.all(axis=1)), "a row is either real or all NaN"
    return rows[~nan.any(axis=1)]


def check_solutions(name: str, count: int, seed: int = 0) -> list[int]:
    """Every real row reaches FK(q) (the position alone where the arm controls only that),
    q is among them, and they are distinct; returns the number of real rows per pose."""
    ik = solution(name)
    controls_orientation = ik.controls != "position"
    numbers = []
    for q in random_configurations(name, count, seed):
        pose = forward(name)(q)
        rows = real_rows(name, pose, q)
        for row in rows:
            reached = forward(name)(row)
            error = reached - pose if controls_orientation else reached[:3, 3] - pose[:3, 3]
            assert np.abs(error).max() <= TOLERANCE * max(1.0, np.abs(pose[:3, 3]).max()), (q, row)
        assert angle_difference(name, rows, q).max(axis=1).min() <= 1e-7, (q, rows)
        apart = angle_difference(name, rows[:, None, :], rows[None, :, :]).max(axis=2)
        assert (apart[~np.eye(len(rows), dtype=bool)] > 1e-6).all(), "the real rows are distinct"
        numbers.append(len(rows))
    return numbers


@pytest.mark.parametrize(
    ("name", "family", "count", "free", "all_real"),
    SOLVED,
    ids=[Path(row[0]).stem for row in SOLVED],
)
def test_family_and_solutions(name, family, count, free, all_real):
    ik = solution(name)
    assert (ik.family, ik.solutions, ik.free_joint, ik.reversed) == (family, count, free, False)
    assert (ik.free is None) == (free is None)
    assert len(ik.conditions) == len(ik.branches) == ik.solutions
    assert len({signs for signs in ik.branches}) == ik.solutions  # one row per branch choice
    numbers = check_solutions(name, 12)
    if all_real:
        assert set(numbers) == {count}
    else:
        assert max(numbers) == count and all(number % 2 == 0 for number in numbers)


@pytest.mark.exhaustive
@pytest.mark.parametrize(
    "name", [row[0] for row in SOLVED], ids=[Path(row[0]).stem for row in SOLVED]
)
def test_solutions_many_poses(name):
    check_solutions(name, 300, seed=1)


@pytest.mark.exhaustive
def test_panda_with_q6_given_is_solved_from_the_tip():
    """The Panda is no S-R-S arm, but with q6 given axes 5 and 7 meet (both cross axis 6 in
    one plane), and axes 1–3 do: a spherical wrist at the base, read from the tip."""
    ik = solution("panda")
    assert (ik.family, ik.free_joint, ik.reversed, ik.solutions) == (
        Family.SPHERICAL_WRIST,
        "q6",
        True,
        8,
    )
    check_solutions("panda", 6)


def test_pieper_arms_match_ik_geo():
    """ik-geo's spherical_two_parallel solver (POE form: h the axes at q = 0, p the offsets
    between points on them, the wrist's three at the wrist centre; R given transposed, the
    layout its binding reads) finds the same solution set as the closed form."""
    ik_geo = pytest.importorskip("ik_geo")
    for name in ("puma560", str(DATA / "kr210_modified.toml"), str(DATA / "irb140_dh.toml")):
        home = forward(name)(np.zeros(6))
        axes, points = axes_at(name, np.zeros(6))
        points[3:] = wrist_centre(axes[3:], points[3:])
        offsets = np.vstack([points[0], np.diff(points, axis=0), home[:3, 3] - points[-1]])
        robot = ik_geo.Robot.spherical_two_parallel(axes, offsets)
        for q in random_configurations(name, 10, seed=2):
            pose = forward(name)(q)
            theirs = np.array(
                [
                    s
                    for s, least_squares in robot.get_ik(
                        (pose[:3, :3] @ home[:3, :3].T).T, pose[:3, 3]
                    )
                    if not least_squares
                ]
            )
            ours = real_rows(name, pose, q)
            assert same_sets(name, ours, theirs), (name, q)


def test_iiwa_with_q3_given_matches_ik_geo():
    """With q3 = f the iiwa is a 6R arm whose lines are its axes at (0, 0, f, 0, 0, 0, 0)
    without axis 3: ik-geo's spherical_two_intersecting solves it (axes 1, 2 meeting at the
    shoulder, 5–7 at the wrist), the same set as the closed form with f given."""
    ik_geo = pytest.importorskip("ik_geo")
    name = str(DATA / "iiwa14_dh.toml")
    for q in random_configurations(name, 10, seed=3):
        start = np.zeros(7)
        start[2] = q[2]
        home = forward(name)(start)
        axes, points = axes_at(name, start)
        axes, points = np.delete(axes, 2, axis=0), np.delete(points, 2, axis=0)
        points[:2] = wrist_centre(axes[:2], points[:2])
        points[3:] = wrist_centre(axes[3:], points[3:])
        offsets = np.vstack([points[0], np.diff(points, axis=0), home[:3, 3] - points[-1]])
        robot = ik_geo.Robot.spherical_two_intersecting(axes, offsets)
        pose = forward(name)(q)
        theirs = [
            s
            for s, least_squares in robot.get_ik((pose[:3, :3] @ home[:3, :3].T).T, pose[:3, 3])
            if not least_squares
        ]
        theirs = np.insert(np.array(theirs), 2, q[2], axis=1)
        assert same_sets(name, real_rows(name, pose, q), theirs), q


@pytest.mark.parametrize("name", ["ur5", str(UR5_URDF)], ids=["ur5", "ur5_urdf"])
def test_ur5_matches_ur_analytic_ik(name):
    """ur-analytic-ik's UR5 has the built-in's DH frames (its forward is ours). The URDF's
    base_link and tool0 differ from them by constant transforms, B · H(q) · C, with the same
    joint variables, so a configuration's pose under either has the same solution set."""
    ur_analytic_ik = pytest.importorskip("ur_analytic_ik")
    for q in random_configurations(name, 20, seed=4):
        theirs_pose = np.asarray(ur_analytic_ik.ur5.forward_kinematics(*q))
        if name == "ur5":
            assert np.abs(theirs_pose - forward(name)(q)).max() < 1e-12
        theirs = np.array(ur_analytic_ik.ur5.inverse_kinematics(np.ascontiguousarray(theirs_pose)))
        assert same_sets(name, real_rows(name, forward(name)(q), q), theirs), q


def test_unsupported_arms_give_one_line_reasons(tmp_path):
    generic = tmp_path / "generic6.toml"
    # Axes 1 ∥ 2, 3 ∥ 4, 5 ∥ 6 (cheap to derive), no three parallel, none meeting.
    rows = "".join(
        f'[[joints]]\nname = "q{k}"\ntype = "revolute"\nd = {0.1 * k}\na = {0.05 + 0.1 * k}\n'
        f"alpha = {90 * (k % 2 == 0)}\n\n"
        for k in range(1, 7)
    )
    generic.write_text(
        'name = "generic6"\ntitle = "generic 6R"\nconvention = "standard"\n'
        'angle_unit = "deg"\nlength_unit = "m"\n\n' + rows
    )
    result = closed_form_ik(derive_kinematics(load_robot(generic)))
    assert result == NoClosedForm("generic6", NO_CLOSED_FORM_6R)
    four = closed_form_ik(derive_kinematics(load_robot(DATA / "craig_arm.toml")))
    assert isinstance(four, NoClosedForm) and "\n" not in four.reason
    assert four.reason.startswith(
        "no closed form: a 4-joint arm is solved only when all its axes are parallel"
    )


def test_windows_follow_the_joint_limits():
    """The Puma's q2 ∈ [−45°, 225°] and q3 ∈ [−225°, 45°] leave (−π, π]: their windows are
    centred on the limits; every other joint keeps (−π, π]."""
    ik = solution("puma560")
    assert ik.windows == pytest.approx(
        (-math.pi, -math.pi / 2, -3 * math.pi / 2, -math.pi, -math.pi, -math.pi)
    )
    q = np.radians([30.0, 200.0, -200.0, 10.0, 20.0, 30.0])
    rows = real_rows("puma560", forward("puma560")(q), q)
    assert np.abs(rows - q).max(axis=1).min() < 1e-9  # q itself, not q − 2π
    low = np.array(ik.windows)
    assert ((rows > low) & (rows <= low + 2 * math.pi)).all()


def test_batched_poses_and_unreachable_ones():
    q = random_configurations("puma560", 5)
    poses = np.stack([forward("puma560")(row) for row in q])
    batched = solver("puma560")(poses)
    assert batched.shape == (5, 8, 6)
    for k in range(5):
        assert np.array_equal(batched[k], solver("puma560")(poses[k]), equal_nan=True)
    far = poses[0].copy()
    far[:3, 3] = [5.0, 0.0, 0.0]
    assert np.isnan(solver("puma560")(far)).all()


@pytest.mark.parametrize(
    ("name", "q", "real"),
    [
        ("puma560", [0.3, 0.2, -0.4, 0.5, 0.0, -0.2], 8),  # q5 = 0: axes 4 and 6 aligned
        ("ur5", [0.3, -1.0, 1.2, 0.4, 0.0, 0.5], 8),  # q5 = 0: axes 4 and 6 parallel
        ("ur5", [0.3, -1.0, 1.2, 0.4, math.pi, 0.5], 8),
        ("ur5", [0.3, -1.0, 0.0, 0.4, 0.7, 0.5], 6),  # the elbow straight: a double root
        (str(DATA / "kr210_modified.toml"), [0.2, 0.3, -0.2, 0.5, 0.0, 0.1], 8),
        ("denso_hsr", [0.3, 0.0, 50.0, 0.2], 2),  # the elbow straight
    ],
    ids=["puma_wrist", "ur5_wrist", "ur5_wrist_pi", "ur5_elbow", "kr210_wrist", "scara_elbow"],
)
def test_singular_configurations_still_solved(name, q, real):
    """At a singular configuration the rows are the degenerate family's (atan2(0, 0) = 0 for
    an undetermined angle, the other one taking up the rest) and reach the pose."""
    pose = forward(name)(np.array(q))
    rows = solver(name)(pose)
    rows = rows[~np.isnan(rows).any(axis=1)]
    assert len(rows) == real
    for row in rows:
        assert np.abs(forward(name)(row) - pose).max() < TOLERANCE * max(
            1.0, np.abs(pose[:3, 3]).max()
        )


def test_free_joint_must_be_given():
    name = str(DATA / "iiwa14_dh.toml")
    pose = forward(name)(np.zeros(7))
    with pytest.raises(TypeError, match="q3"):
        solver(name)(pose)
    with pytest.raises(TypeError, match="no joint is given"):
        solver("puma560")(forward("puma560")(np.zeros(6)), 0.1)


def test_record_is_frozen_and_a_straight_line_program():
    ik = solution("ur5")
    with pytest.raises(dataclasses.FrozenInstanceError):
        ik.family = Family.PARALLEL_AXES  # type: ignore[misc]
    defined: set[sp.Symbol] = set(ik.pose)
    for symbol, expression in ik.definitions:
        assert expression.free_symbols <= defined, symbol
        defined.add(symbol)
    for row, conditions in zip(ik.rows, ik.conditions, strict=True):
        for entry in (*row, *conditions):
            assert entry.free_symbols <= defined
    assert ik.seconds < 10


# --- independent geometry for the ik-geo comparisons -------------------------------------------


def axes_at(name: str, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(DOF, 3) axis directions and (DOF, 3) points on them at ``q``, from derive's frames by
    the DH convention (standard: z_{i−1} through o_{i−1}; modified: z_i through o_i)."""
    kin = kinematics(name)
    frames = [
        np.array(sp.lambdify(kin.q, frame.xreplace(kin.parameter_values), "numpy")(*q), dtype=float)
        for frame in kin.frames
    ]
    rows = [k for k, joint in enumerate(kin.robot.joints) if joint.is_moving]
    standard = kin.robot.convention.value == "standard"
    chosen = [frames[k] if standard else frames[k + 1] for k in rows]
    return np.array([f[:3, 2] for f in chosen]), np.array([f[:3, 3] for f in chosen])


def wrist_centre(axes: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The least-squares meeting point of lines (axes, points), one row per line."""
    projectors = [np.eye(3) - np.outer(h, h) for h in axes]
    return np.linalg.solve(sum(projectors), sum(p @ x for p, x in zip(projectors, points)))


def same_sets(name: str, ours: np.ndarray, theirs: np.ndarray) -> bool:
    """Whether two sets of rows are equal modulo 2π (to 1e-6 rad), duplicates in theirs
    (a solver repeating a double root) counted once."""
    theirs = np.asarray(theirs, dtype=float).reshape(-1, ours.shape[1])
    unique: list[np.ndarray] = []
    for row in theirs:
        if not any(angle_difference(name, row, other).max() < 1e-6 for other in unique):
            unique.append(row)
    return len(unique) == len(ours) and all(
        angle_difference(name, ours, row).max(axis=1).min() < 1e-6 for row in unique
    )
