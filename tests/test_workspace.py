"""Workspace maps on Dask: the planar 2R's reachable area against the annulus, per-voxel
statistics against a direct computation from the 2R's closed form, manipulability against
roboticstoolbox-python, equal-area orientation cells, and bit-identical maps on the
synchronous, threaded and LocalCluster schedulers."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from derive.cli import main
from derive.output.render import import_generated
from derive.model.robot import load_robot, without_inertial_data
from derive.studies.workspace import (
    HISTOGRAM_EDGES,
    manipulability,
    npz_bytes,
    orientation_cells,
    workspace_map,
)
from tests.conftest import committed_module

A1, A2 = 1.0, 0.6  # m: an annulus with a hole, r in [0.4, 1.6]
TWO_LINK = f"""
name = "two_link"
title = "planar 2R with unequal links"
convention = "standard"
angle_unit = "deg"
length_unit = "m"

[[joints]]
name = "theta1"
type = "revolute"
d = 0
a = {A1}
alpha = 0

[[joints]]
name = "theta2"
type = "revolute"
d = 0
a = {A2}
alpha = 0
"""


@pytest.fixture(scope="module")
def two_link(tmp_path_factory):
    path = tmp_path_factory.mktemp("robots") / "two_link.toml"
    path.write_text(TWO_LINK)
    robot = load_robot(path)
    return robot, import_generated(robot)


@pytest.fixture(scope="module")
def puma():
    return load_robot("puma560"), committed_module("puma560")


def documented_samples(seed: int, samples: int, block: int, low, high) -> np.ndarray:
    """The sampling rule as the README states it: block b from default_rng([seed, b])."""
    blocks = []
    for index, start in enumerate(range(0, samples, block)):
        size = min(block, samples - start)
        blocks.append(low + (high - low) * np.random.default_rng([seed, index]).random((size, len(low))))
    return np.concatenate(blocks)


def test_reachable_area_of_the_planar_2r_is_the_annulus(two_link):
    robot, module = two_link
    samples, voxel = 200_000, 0.04
    result = workspace_map(robot, samples, voxel=voxel, seed=3, block=50_000, module=module,
                           scheduler="synchronous")
    assert result.counts.sum() == samples
    footprint = result.counts.sum(axis=2) > 0
    area = np.count_nonzero(footprint) * voxel**2
    inner, outer = abs(A1 - A2), A1 + A2
    annulus = math.pi * (outer**2 - inner**2)
    # Only voxels crossing a boundary circle can be wrong; they lie within s·√2 of it.
    band = math.sqrt(2) * voxel * 2 * math.pi * (outer + inner)
    assert annulus - band < area < annulus + band
    assert abs(area - annulus) < 0.05 * annulus  # 7.54 m²; the boundary voxels' net error is small
    # Every voxel wholly inside the annulus is hit, every voxel wholly outside it is empty.
    ix, iy = np.meshgrid(*(np.arange(n) for n in footprint.shape), indexing="ij")
    corners = [np.hypot(result.origin[0] + (ix + dx) * voxel, result.origin[1] + (iy + dy) * voxel)
               for dx in (0, 1) for dy in (0, 1)]
    nearest, farthest = np.min(corners, axis=0), np.max(corners, axis=0)
    inside = (nearest > inner) & (farthest < outer)
    outside = (farthest < inner) | (nearest > outer)
    assert footprint[inside].all() and not footprint[outside].any()
    assert inside.sum() > 3000 and outside.sum() > 100
    np.testing.assert_allclose(result.bounding_box[:, :2], [[-outer, -outer], [outer, outer]], atol=0.01)


def test_voxel_statistics_equal_a_direct_computation_from_the_closed_form(two_link):
    robot, module = two_link
    samples, block, voxel, seed = 30_000, 4_000, 0.1, 11
    result = workspace_map(robot, samples, voxel=voxel, seed=seed, block=block, module=module,
                           scheduler="threads")
    q = documented_samples(seed, samples, block, np.full(2, -math.pi), np.full(2, math.pi))
    x = A1 * np.cos(q[:, 0]) + A2 * np.cos(q[:, 0] + q[:, 1])
    y = A1 * np.sin(q[:, 0]) + A2 * np.sin(q[:, 0] + q[:, 1])
    w = A1 * A2 * np.abs(np.sin(q[:, 1]))  # the planar 2R's manipulability (Yoshikawa)
    index = (np.floor(np.stack([x, y], axis=1) / voxel).astype(int)
             - np.round(result.origin[:2] / voxel).astype(int))
    counts = np.zeros(result.counts.shape[:2], dtype=np.int64)
    total, low, high = np.zeros(counts.shape), np.full(counts.shape, np.inf), np.full(counts.shape, -np.inf)
    np.add.at(counts, tuple(index.T), 1)
    np.add.at(total, tuple(index.T), w)
    np.minimum.at(low, tuple(index.T), w)
    np.maximum.at(high, tuple(index.T), w)
    assert result.counts.shape[2] == 1
    np.testing.assert_array_equal(result.counts[:, :, 0], counts)
    hit = counts > 0
    # w = sqrt(det(Jv^T Jv)): det has an absolute error ~ 1e-16, so w one of ~ 1e-16 / (2 w)
    # (1e-8 as w -> 0).
    tolerance = {"rtol": 1e-9, "atol": 1e-7}
    np.testing.assert_allclose(result.manipulability_mean[:, :, 0][hit], (total / np.maximum(counts, 1))[hit],
                               **tolerance)
    np.testing.assert_allclose(result.manipulability_min[:, :, 0][hit], low[hit], **tolerance)
    np.testing.assert_allclose(result.manipulability_max[:, :, 0][hit], high[hit], **tolerance)
    assert np.isnan(result.manipulability_mean[:, :, 0][~hit]).all()
    # The approach axis of a planar arm is always z: one orientation cell of 128 per voxel.
    np.testing.assert_array_equal(result.reachability_index[:, :, 0], np.where(hit, 1 / 128, 0.0))
    expected = np.bincount(np.searchsorted(HISTOGRAM_EDGES, w, side="right"), minlength=HISTOGRAM_EDGES.size + 1)
    assert np.abs(result.histogram - expected).sum() <= 2  # a value on an edge may fall either side
    assert result.histogram.sum() == samples
    np.testing.assert_allclose(result.bounding_box[:, :2], [[x.min(), y.min()], [x.max(), y.max()]], atol=1e-12)


def test_manipulability_equals_the_toolbox(puma, rng):
    import roboticstoolbox as rtb

    _, module = puma
    q = rng.uniform(-math.pi, math.pi, (20, 6))
    toolbox = rtb.models.DH.Puma560()
    expected = [toolbox.manipulability(row, method="yoshikawa") for row in q]
    np.testing.assert_allclose(manipulability(module.jacobian(q)), expected, rtol=1e-9, atol=1e-12)


def test_orientation_cells_have_equal_areas(rng):
    directions = rng.normal(size=(256_000, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)  # uniform on the sphere
    cells = orientation_cells(directions, 8, 16)
    shares = np.bincount(cells, minlength=128) / len(cells)
    assert cells.min() >= 0 and cells.max() < 128
    # 2000 expected per cell: 6 standard deviations is about 270.
    np.testing.assert_allclose(shares, 1 / 128, atol=6 * math.sqrt(2000) / len(cells))
    assert orientation_cells(np.array([0.0, 0.0, 1.0]), 8, 16) // 16 == 7  # the top band
    assert orientation_cells(np.array([0.0, 0.0, -1.0]), 8, 16) // 16 == 0


def test_maps_are_bit_identical_on_the_synchronous_and_threaded_schedulers(puma):
    robot, module = puma
    options = {"samples": 60_000, "voxel": 0.1, "seed": 5, "block": 4_000, "module": module}
    synchronous = workspace_map(robot, scheduler="synchronous", **options)
    threaded = workspace_map(robot, scheduler="threads", **options)
    assert npz_bytes(synchronous.arrays()) == npz_bytes(threaded.arrays())
    assert synchronous.counts.sum() == 60_000
    assert 0 < synchronous.reachability_index.max() <= 1
    other_seed = workspace_map(robot, scheduler="threads", **{**options, "seed": 6})
    assert not np.array_equal(other_seed.counts, synchronous.counts)


def test_maps_are_bit_identical_on_an_in_process_cluster(two_link):
    """The dask.distributed path by default, on a cluster of threads in this process (worker
    processes, which the functions travel to, with -m exhaustive below)."""
    from distributed import LocalCluster

    robot, module = two_link
    options = {"samples": 5_000, "voxel": 0.05, "seed": 3, "block": 1_000, "module": module}
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster:
        remote = workspace_map(robot, scheduler=cluster.scheduler_address, **options)
    assert npz_bytes(workspace_map(robot, scheduler="threads", **options).arrays()) == npz_bytes(
        remote.arrays())


@pytest.mark.exhaustive  # starts two worker processes
def test_maps_are_bit_identical_on_a_local_cluster_with_two_workers(puma, two_link):
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        for robot, module, voxel in (*puma, 0.1), (*two_link, 0.05):
            options = {"samples": 40_000, "voxel": voxel, "seed": 2, "block": 5_000, "module": module}
            local = workspace_map(robot, scheduler="threads", **options)
            remote = workspace_map(robot, scheduler=cluster.scheduler_address, **options)
            assert npz_bytes(local.arrays()) == npz_bytes(remote.arrays())


@pytest.mark.exhaustive
def test_derive_workspace_on_a_local_cluster_writes_the_same_maps(tmp_path):
    """The issue's check: the command on the local scheduler and on a 2-worker LocalCluster."""
    for robot in ("planar_2r", "puma560"):
        runs = {}
        for name, where in (("local", []), ("cluster", ["--workers", "2"])):
            out = tmp_path / name
            assert main(["workspace", robot, "--samples", "1e5", "--block", "20000", "--out", str(out),
                         *where]) == 0
            runs[name] = (out / robot / "workspace.npz").read_bytes()
        assert runs["local"] == runs["cluster"]


def test_derive_workspace_writes_the_maps_and_owns_its_folder(tmp_path, capsys):
    out = tmp_path / "maps"
    assert main(["workspace", "planar_2r", "--samples", "2e4", "--voxel", "0.1", "--out", str(out),
                 "--scheduler", "synchronous"]) == 0
    manifest = json.loads((out / "WORKSPACE.json").read_text())
    names = sorted(Path(path).name for path in manifest["robots"]["planar_2r"]["files"])
    assert names == ["manipulability_histogram.png", "reachability_xy.png", "reachability_xz.png",
                     "workspace.npz", "workspace_3d.png"]
    with np.load(out / "planar_2r" / "workspace.npz") as maps:
        assert maps["counts"].sum() == maps["samples"] == 20_000
        assert str(maps["robot"]) == "planar_2r" and maps["voxel_size"] == 0.1 and maps["seed"] == 0
        area = np.count_nonzero(maps["counts"].sum(axis=2)) * 0.01
        assert abs(area - 4 * math.pi) < math.sqrt(2) * 0.1 * 2 * math.pi * 2  # a disk: a1 = a2 = 1 m
    for name in names:
        assert (out / "planar_2r" / name).stat().st_size > 0
    capsys.readouterr()

    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    assert main(["workspace", "planar_2r", "--samples", "100", "--out", str(foreign)]) == 2
    assert "not a derive output folder" in capsys.readouterr().err
    assert sorted(path.name for path in foreign.iterdir()) == ["notes.txt"]


def test_workspace_and_generate_refuse_each_others_folders(tmp_path, capsys):
    """Each command owns its folder by its own manifest: neither takes the other's files for
    stale ones of its own (derive workspace into generated/ would delete the modules)."""
    modules = tmp_path / "generated"
    assert main(["generate", "planar_2r", "--out", str(modules), "--targets", "numpy", "-q"]) == 0
    before = sorted(path.relative_to(modules) for path in modules.rglob("*"))
    assert main(["workspace", "planar_2r", "--samples", "100", "--out", str(modules), "-q"]) == 2
    assert "WORKSPACE.json" in capsys.readouterr().err
    assert sorted(path.relative_to(modules) for path in modules.rglob("*")) == before

    maps = tmp_path / "maps"
    assert main(["workspace", "planar_2r", "--samples", "100", "--out", str(maps),
                 "--scheduler", "synchronous", "-q"]) == 0
    before = sorted(path.relative_to(maps) for path in maps.rglob("*"))
    capsys.readouterr()
    assert main(["generate", "planar_2r", "--out", str(maps), "-q"]) == 2
    assert "MANIFEST.json" in capsys.readouterr().err
    assert sorted(path.relative_to(maps) for path in maps.rglob("*")) == before


def test_progress_goes_to_stderr_and_the_results_to_stdout(tmp_path, capsys):
    out = tmp_path / "maps"
    assert main(["workspace", "planar_2r", "--samples", "1000", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "samples" in captured.out and "%" not in captured.out  # Dask's bar: [####] | 100%
    assert "100%" in captured.err


def test_a_prismatic_joint_without_limits_is_refused(tmp_path, capsys):
    path = tmp_path / "slider.toml"
    path.write_text(TWO_LINK.replace('name = "theta2"\ntype = "revolute"\nd = 0', 'name = "reach"\ntype = "prismatic"\ntheta = 0'))
    assert main(["workspace", str(path), "--samples", "100", "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert "joint 2 (reach)" in error and "'limits'" in error and "prismatic" in error
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(("options", "expected"), [
    (["--voxel", "1e-7"], "a voxel index passes"),
    (["--voxel", "1e-4"], "more than 16777216"),
    (["--scheduler", "processes"], "expected 'threads', 'synchronous' or the address"),
])
def test_impossible_requests_are_one_line_errors(tmp_path, capsys, options, expected):
    out = tmp_path / "out"
    assert main(["workspace", "planar_2r", "--samples", "1000", "--out", str(out), "-q",
                 *options]) == 2
    error = capsys.readouterr().err
    assert expected in error and error.count("\n") == 1
    assert not out.exists()


def test_robots_share_an_output_folder_and_the_users_files_survive(tmp_path, two_link, capsys):
    out = tmp_path / "maps"
    common = ["--samples", "5000", "--voxel", "0.2", "--out", str(out), "--scheduler", "synchronous"]
    assert main(["workspace", "planar_2r", *common]) == 0
    (out / "planar_2r" / "my_notes.txt").write_text("mine")
    robot, _ = two_link
    assert main(["workspace", robot.source.path, *common]) == 0
    assert main(["workspace", "planar_2r", *common, "--seed", "1"]) == 0
    manifest = json.loads((out / "WORKSPACE.json").read_text())
    assert sorted(manifest["robots"]) == ["planar_2r", "two_link"]
    assert (out / "planar_2r" / "my_notes.txt").read_text() == "mine"
    for name in ("planar_2r", "two_link"):
        with np.load(out / name / "workspace.npz") as maps:
            assert maps["counts"].sum() == 5000 and str(maps["robot"]) == name
            assert int(maps["seed"]) == (1 if name == "planar_2r" else 0)
    capsys.readouterr()


def test_the_workspace_module_has_the_kinematics_and_no_dynamics():
    """``without_inertial_data``: the same frames, Jacobian and limits, nothing of the dynamics."""
    robot = load_robot("denso_hsr")
    stripped = without_inertial_data(robot)
    assert robot.has_dynamics and not stripped.has_dynamics
    module, committed = import_generated(stripped), committed_module("denso_hsr")
    assert not hasattr(module, "inverse_dynamics") and module.JOINT_LIMITS == committed.JOINT_LIMITS
    q = np.random.default_rng(4).uniform(-1, 1, (20, robot.dof)) * [3, 3, 100, 3]
    np.testing.assert_array_equal(module.forward(q), committed.forward(q))
    np.testing.assert_array_equal(module.jacobian(q), committed.jacobian(q))
