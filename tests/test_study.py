"""The seed study: correct twists against finite differences, the seed's own computation
against the toolbox, joint torques against the toolbox's Puma 560, ``derive study`` writing
every promised file (torques only for robots with inertial data) into a folder it owns
(foreign folders refused, stale files removed, atomic), no ``-0`` in its CSVs, a warning for
a sweep outside the joint limits, and its figures (a planar path in its plane, a real-time
animation)."""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest
from PIL import Image

import derive.studies.study
from derive.cli import main
from derive.output.render import import_generated
from derive.model.robot import load_robot
from derive.output.render import UsageError
from derive.studies.study import STUDY_MANIFEST, run_study
import derive.studies.study_figures
from derive.studies.study_figures import animation_frames, path_plane, plot_torques
from derive.studies.study_sweep import (
    SEED_STEP,
    Torques,
    Twists,
    limit_warnings,
    seed_twists,
    step15_report,
    sweep_torques,
    sweep_twists,
    write_twists_csv,
)
from derive.studies.trajectory import SEED_PROFILES, seed_sweep, trapveltraj
from tests.conftest import DATA, committed_module
from tests.oracles import toolbox_robot

STEP = 1e-6  # s, central differences in time


def sweep_q(t: np.ndarray) -> np.ndarray:
    """The seed's sweep evaluated directly from its formulas: (N, 4)."""
    q = np.zeros((np.size(t), 4))
    q[:, 0] = -np.pi / 4 * np.sin(2 * np.pi * t)
    q[:, 1] = np.pi / 2 * np.sin(4 * np.pi * t)
    return q


def test_twists_equal_finite_differences_of_the_tool_pose(hsr):
    sweep = seed_sweep()
    twists = sweep_twists(hsr, sweep)
    before, after = hsr.forward(sweep_q(sweep.t - STEP)), hsr.forward(sweep_q(sweep.t + STEP))
    velocity = (after[:, :3, 3] - before[:, :3, 3]) / (2 * STEP)
    np.testing.assert_allclose(twists.xi[:, :3], velocity, rtol=0, atol=1e-4)  # mm/s, |v| ~ 1e4
    rotation_rate = (after[:, :3, :3] - before[:, :3, :3]) / (2 * STEP)
    omega_hat = rotation_rate @ np.swapaxes(hsr.forward(sweep_q(sweep.t))[:, :3, :3], 1, 2)
    omega = np.stack([omega_hat[:, 2, 1], omega_hat[:, 0, 2], omega_hat[:, 1, 0]], axis=1)
    np.testing.assert_allclose(twists.xi[:, 3:], omega, rtol=0, atol=1e-6)


def test_study_sweep_is_the_seed_formulas():
    sweep = seed_sweep()
    np.testing.assert_allclose(sweep.q, sweep_q(sweep.t), rtol=0, atol=1e-15)
    assert [profile.frequency for profile in SEED_PROFILES] == [1.0, 2.0]


def test_seed_twists_are_the_reports_loop(hsr):
    """The report's loop, redone with the toolbox's Jacobian: trapveltraj N = 102, theta = 0."""
    sweep = seed_sweep()
    oracle = toolbox_robot(load_robot("denso_hsr"))
    _, qd, _, _ = trapveltraj(sweep.q[:, :2].T, 102)
    seed = seed_twists(hsr, sweep)
    for k in range(101):
        jacobian = oracle.jacob0([sweep.q[k, 0], 0.0, 0.0, 0.0])
        expected = jacobian @ np.array([qd[0, k], qd[1, k], 0.0, 0.0])
        np.testing.assert_allclose(seed.xi[k], expected, rtol=1e-12, atol=1e-9)


def test_step15_report_prints_the_seeds_numbers(hsr):
    text = "\n".join(step15_report(load_robot("denso_hsr"), hsr, seed_sweep()))
    for printed in ("168.5943", "-116.6231", "394.7574", "-273.0688", "156.4457", "226.1631"):
        assert printed in text
    assert "geometricJacobian" in text and f"Step {SEED_STEP}" in text


@pytest.fixture(scope="module")
def study_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    assert main(["study", "--out", str(out), "--reproduce-seed"]) == 0
    return out


def test_study_writes_every_file(study_folder, capsys):
    names = {"animation.gif", "endpoint_path.png", "joint_profiles.png", "twists.png",
             "twists.csv", "twists_seed.csv", "twists_seed.png"}
    if load_robot("denso_hsr").has_dynamics:
        names |= {"torques.csv", "torques.png"}
    assert {path.name for path in study_folder.iterdir()} == names | {STUDY_MANIFEST}
    for name in names:
        assert (study_folder / name).stat().st_size > 0, name
    listed = json.loads((study_folder / STUDY_MANIFEST).read_text())["study"]["files"]
    assert set(listed) == names


def test_animation_plays_the_sweep_in_real_time(study_folder):
    """Every second sample, 20 ms apart: the 1 s sweep (t = 0 … 1 s) lasts 1 s on screen."""
    with Image.open(study_folder / "animation.gif") as gif:
        assert gif.size == (540, 480)  # 7.2 x 6.4 in at 75 dpi
        first = np.asarray(gif.convert("RGB"))
        gif.seek(gif.n_frames - 1)
        assert not np.array_equal(np.asarray(gif.convert("RGB")), first), "the arm moves"
        durations = []
        for frame in range(gif.n_frames):
            gif.seek(frame)
            durations.append(gif.info["duration"])
    assert len(durations) == 51
    assert sum(durations[:-1]) == 1000  # ms from the first frame (t = 0) to the last (t = 1 s)


def test_animation_frames_span_at_least_20_ms_and_end_on_the_last_sample():
    indices, seconds = animation_frames(np.arange(101) / 100)
    assert seconds == pytest.approx(0.02) and indices.tolist() == list(range(0, 101, 2))
    indices, seconds = animation_frames(np.arange(12) * 0.03)  # already slower than 20 ms
    assert seconds == pytest.approx(0.03) and indices.tolist() == list(range(12))
    indices, _ = animation_frames(np.arange(10) / 100)
    assert indices.tolist() == [0, 2, 4, 6, 8, 9]


@pytest.mark.parametrize("name", ["twists.csv", "twists_seed.csv"])
def test_twist_csv_has_the_exact_header_and_101_rows(study_folder, hsr, name):
    with (study_folder / name).open(newline="") as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ["t", "vx", "vy", "vz", "wx", "wy", "wz"]
    values = np.array(rows[1:], dtype=float)
    assert values.shape == (101, 7)
    np.testing.assert_allclose(values[:, 0], np.arange(101) / 100, atol=1e-12)
    if name == "twists.csv":
        expected = hsr.twist(sweep_q(values[:, 0]), np.stack(
            [-np.pi**2 / 2 * np.cos(2 * np.pi * values[:, 0]), 2 * np.pi**2 * np.cos(4 * np.pi * values[:, 0]),
             0 * values[:, 0], 0 * values[:, 0]], axis=1))
        np.testing.assert_allclose(values[:, 1:], expected, rtol=1e-10, atol=1e-8)


def seed_sweep_rates(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q̇ and q̈ of the seed's sweep from its formulas, differentiated by hand: (N, 4) each."""
    qd, qdd = np.zeros((t.size, 4)), np.zeros((t.size, 4))
    qd[:, 0] = -np.pi**2 / 2 * np.cos(2 * np.pi * t)
    qd[:, 1] = 2 * np.pi**2 * np.cos(4 * np.pi * t)
    qdd[:, 0] = np.pi**3 * np.sin(2 * np.pi * t)
    qdd[:, 1] = -8 * np.pi**3 * np.sin(4 * np.pi * t)
    return qd, qdd


def read_csv(path) -> tuple[list[str], np.ndarray]:
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    return rows[0], np.array(rows[1:], dtype=float)


def test_hsr_torque_csv_is_the_inverse_dynamics_of_the_sweep(study_folder):
    robot = load_robot("denso_hsr")
    if not robot.has_dynamics:
        pytest.skip("denso_hsr has no inertial data")
    header, values = read_csv(study_folder / "torques.csv")
    assert header == ["t", "phi", "theta", "d1", "psi"]
    assert values.shape == (101, 5)
    t = values[:, 0]
    np.testing.assert_allclose(t, np.arange(101) / 100, atol=1e-12)
    expected = import_generated(robot, "numpy").inverse_dynamics(sweep_q(t), *seed_sweep_rates(t))
    np.testing.assert_allclose(values[:, 1:], expected, rtol=1e-10, atol=1e-9)


def fake_animation(robot, module, sweep, path, progress=None):
    path.write_bytes(b"GIF89a")
    return path


def study_without_animation(robot: str, out, **options) -> list:
    """``run_study`` with a stand-in for the GIF (the slowest part, tested on the HSR above)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(derive.studies.study, "animate", fake_animation)
        return run_study(robot, out, report=lambda line: None, **options)


def folder_study(out, **options) -> list:
    """The planar 2R's ``run_study`` with its committed module and stand-ins for the figures:
    what the folder rules see (every file, CSVs real), at a fraction of the time."""
    def fake_figure(robot, *arguments):
        arguments[-1].write_bytes(b"PNG")
        return arguments[-1]

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(derive.studies.study, "import_generated", lambda robot, target: committed_module(robot.name))
        for name in ("plot_twists", "plot_torques", "plot_joint_profiles", "plot_endpoint_path",
                     "plot_seed_comparison"):
            patch.setattr(derive.studies.study, name, fake_figure)
        patch.setattr(derive.studies.study, "animate", fake_animation)
        return run_study("planar_2r", out, report=lambda line: None, **options)


@pytest.fixture(scope="module")
def puma_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("puma")
    written = study_without_animation("puma560", out)
    return out, written


@pytest.mark.exhaustive  # derives the Puma 560 with its dynamics
def test_puma_torques_equal_the_toolbox_rne(puma_study):
    """Row by row against roboticstoolbox-python's own Puma560 model (the file copies its data)."""
    rtb = pytest.importorskip("roboticstoolbox")
    out, written = puma_study
    assert out / "torques.csv" in written and (out / "torques.png").stat().st_size > 0
    header, values = read_csv(out / "torques.csv")
    assert header == ["t", "q1", "q2", "q3", "q4", "q5", "q6"]
    assert values.shape == (101, 7)
    puma = rtb.models.DH.Puma560()
    # puma560.toml replaces two non-physical inertias (see its header); link 1's change
    # moves no torque, link 3's does.
    puma.links[0].I = np.diag([0.175, 0.35, 0.175])
    puma.links[2].I = np.diag([0.0685, 0.0835, 0.015])
    sweep = seed_sweep(6)
    for k in (0, SEED_STEP - 1, 57):
        expected = puma.rne(sweep.q[k], sweep.qd[k], sweep.qdd[k])  # friction and armature included
        np.testing.assert_allclose(values[k, 1:], expected, rtol=1e-9, atol=1e-8)
    assert np.abs(values[:, 2]).max() > 100  # N·m: the sweep is fast, the check is not vacuous


def test_robot_without_dynamics_writes_no_torques(tmp_path):
    robot = DATA / "robots" / "craig_arm.toml"
    assert not load_robot(robot).has_dynamics
    written = study_without_animation(str(robot), tmp_path)
    assert [path.name for path in written] == [
        "twists.csv", "twists.png", "joint_profiles.png", "endpoint_path.png", "animation.gif"]


# -- the study's folder --------------------------------------------------------------------


def entries(folder) -> dict[str, bytes]:
    return {path.name: path.read_bytes() for path in sorted(folder.iterdir())}


def refuse_any_work(monkeypatch):
    """Make deriving fail loudly: a refusal must come before it."""
    def derive_nothing(*arguments, **options):
        raise AssertionError("the study derived the robot before checking its folder")
    monkeypatch.setattr(derive.studies.study, "import_generated", derive_nothing)


def test_a_foreign_folder_is_refused_before_any_work(tmp_path, monkeypatch, capsys):
    (tmp_path / "thesis.txt").write_text("mine")
    refuse_any_work(monkeypatch)
    assert main(["study", "planar_2r", "-o", str(tmp_path), "--quiet"]) == 2
    error = capsys.readouterr().err
    assert "not a derive study folder" in error and f"it has no {STUDY_MANIFEST}" in error
    assert entries(tmp_path) == {"thesis.txt": b"mine"}


def test_a_study_folder_of_an_earlier_derive_without_a_manifest_is_taken_over(tmp_path):
    for name in ("twists.csv", "twists_seed.csv", "animation.gif"):
        (tmp_path / name).write_text("old")
    folder_study(tmp_path)
    assert not (tmp_path / "twists_seed.csv").exists()
    assert (tmp_path / "twists.csv").read_text().startswith("t,vx,vy,vz,wx,wy,wz")
    assert (tmp_path / STUDY_MANIFEST).is_file()


def test_a_malformed_study_manifest_is_refused(tmp_path, monkeypatch):
    (tmp_path / STUDY_MANIFEST).write_text('{"study": {"files": {"../escape": "x"}}}')
    refuse_any_work(monkeypatch)
    with pytest.raises(UsageError, match="not a derive study folder"):
        run_study("planar_2r", tmp_path, report=lambda line: None)


def test_stale_files_go_user_files_stay_and_a_users_file_in_the_way_is_refused(tmp_path, monkeypatch):
    out = tmp_path / "study"
    first = folder_study(out, reproduce_seed=True)
    assert {path.name for path in first} >= {"twists_seed.csv", "twists_seed.png"}
    (out / "notes.txt").write_text("mine")
    second = folder_study(out)
    names = set(entries(out))
    assert {path.name for path in second} | {STUDY_MANIFEST, "notes.txt"} == names
    assert "twists_seed.csv" not in names and "twists_seed.png" not in names
    assert (out / "notes.txt").read_text() == "mine"
    listed = json.loads((out / STUDY_MANIFEST).read_text())["study"]["files"]
    assert set(listed) == {path.name for path in second}
    # A file of the user's where the study writes (not listed by STUDY.json) is refused first.
    (out / "twists_seed.csv").write_text("mine too")
    before = entries(out)
    refuse_any_work(monkeypatch)
    with pytest.raises(UsageError, match="twists_seed.csv: the file exists but"):
        run_study("planar_2r", out, reproduce_seed=True, report=lambda line: None)
    assert entries(out) == before


def test_a_users_file_at_a_study_file_name_is_refused_naming_study_json(tmp_path, monkeypatch):
    """Before the work, and under the lock after it (a file that appeared during the run)."""
    out = tmp_path / "study"
    folder_study(out)
    refusal = f"twists_seed.csv: the file exists but {STUDY_MANIFEST} does not list it"
    (out / "twists_seed.csv").write_text("mine")
    with pytest.raises(UsageError, match=refusal) as refused:
        folder_study(out, reproduce_seed=True)
    assert "MANIFEST.json" not in str(refused.value)
    (out / "twists_seed.csv").unlink()
    before = entries(out)
    original = derive.studies.study.seed_twists

    def seed_twists_and_a_users_file(*arguments):
        (out / "twists_seed.csv").write_text("mine, written during the run")
        return original(*arguments)
    monkeypatch.setattr(derive.studies.study, "seed_twists", seed_twists_and_a_users_file)
    with pytest.raises(UsageError, match=refusal):
        folder_study(out, reproduce_seed=True)
    assert entries(out) == {**before, "twists_seed.csv": b"mine, written during the run"}


def test_a_failure_midway_leaves_the_previous_study_untouched(tmp_path, monkeypatch):
    out = tmp_path / "study"
    folder_study(out)
    before = entries(out)

    def broken(*arguments):
        raise RuntimeError("failed after the first files were produced")
    monkeypatch.setattr(derive.studies.study, "seed_twists", broken)
    with pytest.raises(RuntimeError):
        folder_study(out, reproduce_seed=True)
    assert entries(out) == before
    assert sorted(path.name for path in tmp_path.iterdir()) == ["study"]  # no staging left


# -- CSV numbers, joint limits, figures ------------------------------------------------------


def test_csv_files_hold_no_negative_zero(tmp_path, study_folder):
    xi = np.array([[-0.0, 0.0, -0.0, 1.5, -0.0, -2.0]])
    write_twists_csv(Twists(t=np.array([-0.0]), xi=xi), tmp_path / "twists.csv")
    assert (tmp_path / "twists.csv").read_text().splitlines()[1] == "0,0,0,0,1.5,0,-2"
    negative_zero = re.compile(r"-0(\.0*)?(e[-+]?\d+)?\Z")
    for name in ("twists.csv", "twists_seed.csv", "torques.csv"):
        with (study_folder / name).open(newline="") as handle:
            fields = [field for row in csv.reader(handle) for field in row]
        assert not [field for field in fields if negative_zero.match(field)], name


LIMITED_ARM = """\
name = "limited_arm"
title = "Two links, the first limited to +-30 deg"
convention = "standard"
angle_unit = "deg"
length_unit = "m"

[[joints]]
name = "q1"
type = "revolute"
d = 0
a = 0.5
alpha = 0
limits = [-30, 30]

[[joints]]
name = "q2"
type = "revolute"
d = 0
a = 0.4
alpha = 0
limits = [-170, 170]
"""


def test_a_sweep_outside_the_joint_limits_is_warned_about(tmp_path, capsys):
    robot_file = tmp_path / "limited.toml"
    robot_file.write_text(LIMITED_ARM)  # the sweep's q1 reaches ±45°, its q2 ±90°
    robot = load_robot(robot_file)
    (warning,) = limit_warnings(robot, seed_sweep(robot.dof))
    assert "joint 1" in warning and "[-45, 45] deg" in warning and "[-30, 30] deg" in warning
    assert not [line for line in limit_warnings(load_robot("denso_hsr"), seed_sweep())
                if "leaves the limits" in line]
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(derive.studies.study, "animate", fake_animation)
        assert main(["study", str(robot_file), "-o", str(tmp_path / "out"), "--quiet"]) == 0
    error = capsys.readouterr().err
    assert error.count("derive: warning: the sweep leaves the limits of joint 1") == 1
    assert "..." not in error  # --quiet: no progress lines
    robot_file.write_text(LIMITED_ARM + "velocity_limit = 1\neffort_limit = 0.5\nmass = 1\n"
                          "com = [0, 0, 0]\ninertia = { xx = 0.01, yy = 0.01, zz = 0.01 }\n")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(derive.studies.study, "animate", fake_animation)
        assert main(["study", str(robot_file), "-o", str(tmp_path / "out"), "--quiet"]) == 0
    error = capsys.readouterr().err
    assert "derive: warning: the sweep's rate of joint 2 (q2) reaches 19.74 rad/s, 19.7 times " \
        "its velocity limit 1 rad/s" in error
    assert "derive: warning: the sweep's torque of joint 2 (q2) reaches " in error


def test_the_panda_study_warns_for_every_limit_the_file_has(capsys):
    """Position (q4 rests at 0, outside its limits), velocity (θ2's rate 2π² ≈ 19.7 rad/s
    against 2.175) and effort (τ2 about 700 N·m against 87): one line each it exceeds."""
    robot, sweep = load_robot("panda"), seed_sweep(7)
    module = committed_module("panda")
    lines = limit_warnings(robot, sweep, sweep_torques(module, sweep))
    assert lines[:5] == [
        "the sweep's rate of joint 1 (q1) reaches 4.935 rad/s, 2.27 times its velocity limit "
        "2.175 rad/s; the study drives the sweep as given, beyond the limit",
        "the sweep's torque of joint 1 (q1) reaches 223.3 N·m, 2.57 times its effort limit "
        "87 N·m; the study drives the sweep as given, beyond the limit",
        "the sweep's rate of joint 2 (q2) reaches 19.74 rad/s, 9.08 times its velocity limit "
        "2.175 rad/s; the study drives the sweep as given, beyond the limit",
        "the sweep's torque of joint 2 (q2) reaches 695.3 N·m, 7.99 times its effort limit "
        "87 N·m; the study drives the sweep as given, beyond the limit",
        "the sweep leaves the limits of joint 4 (q4): it holds 0 rad, the limits are "
        "[-3.072, -0.0698] rad; the study drives the sweep as given, outside the limits",
    ]
    assert {line.split(" reaches ")[0].split(" of ")[1] for line in lines[5:]} == {
        "joint 4 (q4)", "joint 5 (q5)", "joint 6 (q6)"}  # their torques only
    assert limit_warnings(robot, sweep) == [line for line in lines if "torque" not in line]


def test_torques_png_says_where_the_file_calls_its_masses_illustrative(tmp_path, monkeypatch):
    titles = {}

    def kept_title(figure, path):
        titles[path.name] = figure.axes[0].get_title()
        return path

    monkeypatch.setattr(derive.studies.study_figures, "_save", kept_title)
    for name in ("denso_hsr", "panda"):
        robot = load_robot(name)
        torques = Torques(t=np.linspace(0, 1, 5), tau=np.zeros((5, robot.dof)))
        plot_torques(robot, torques, tmp_path / f"{name}.png")
    assert load_robot("denso_hsr").illustrative and not load_robot("panda").illustrative
    assert titles["denso_hsr.png"].endswith(
        "\nillustrative masses and inertias (the robot file's), not the robot's")
    assert "illustrative" not in titles["panda.png"]


def test_a_planar_path_is_drawn_in_its_plane():
    circle = np.stack([np.cos(np.linspace(0, 6, 50)), np.sin(np.linspace(0, 6, 50)),
                       np.full(50, 105.0)], axis=1)
    plane = path_plane(circle, "mm")
    assert plane.names == ("x", "y") and plane.where == "z = 105 mm"
    assert path_plane(circle[:, [2, 0, 1]], "mm").names == ("y", "z")
    tilted = circle @ np.array([[1, 0, 0], [0, 0.6, 0.8], [0, -0.8, 0.6]])
    plane = path_plane(tilted, "mm")
    assert plane.names == ("u", "v")
    np.testing.assert_allclose(np.abs(np.cross(*plane.axes)), [0, 0.8, 0.6], atol=1e-9)
    helix = circle + np.stack([np.zeros(50), np.zeros(50), np.linspace(0, 1, 50)], axis=1)
    assert path_plane(helix, "mm") is None
