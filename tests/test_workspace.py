"""Workspace maps on Dask: the planar 2R's reachable area against the annulus, per-voxel
statistics against a direct computation from the 2R's closed form, manipulability against
roboticstoolbox-python, equal-area orientation cells, bit-identical maps on the
synchronous, threaded and LocalCluster schedulers; and the hostile requests: schedulers that
never answer or answer HTTP, malformed addresses, runs too large for the task graph or for
any sane time, too many workers, out-of-range voxel, seed and block."""

from __future__ import annotations

import ast
import contextlib
import json
import math
import socket
import socketserver
import threading
from pathlib import Path

import numpy as np
import pytest

from derive.cli import main
from derive.model.robot import load_robot, without_inertial_data
from derive.output.render import import_generated
from derive.studies.workspace import (
    CHUNK_BLOCKS,
    HISTOGRAM_EDGES,
    MAX_BLOCK,
    Sampling,
    VoxelSummary,
    WorkspaceError,
    dense_map,
    manipulability,
    npz_bytes,
    orientation_cells,
    workspace_map,
)
from derive.studies.workspace_dask import MIN_GRAPHS_IN_FLIGHT, local_workers, usable_cores
from tests.conftest import REPO, committed_module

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
    options = {"samples": 60_000, "voxel": 0.1, "seed": 5, "block": 500, "module": module}  # 2 graphs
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
    options = {"samples": 5_000, "voxel": 0.05, "seed": 3, "block": 50, "module": module}  # 2 graphs
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster:
        remote = workspace_map(robot, scheduler=cluster.scheduler_address, **options)
    assert npz_bytes(workspace_map(robot, scheduler="threads", **options).arrays()) == npz_bytes(
        remote.arrays())


@pytest.mark.exhaustive  # starts two worker processes
def test_maps_are_bit_identical_on_a_local_cluster_with_two_workers(puma, two_link):
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        for robot, module, voxel in (*puma, 0.1), (*two_link, 0.05):
            options = {"samples": 40_000, "voxel": voxel, "seed": 2, "block": 500, "module": module}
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


# -- hostile requests (issue 23) ----------------------------------------------------------------

TASKS_PER_GRAPH = 4 * CHUNK_BLOCKS + 8  # samples, evaluation, summary and merges of one graph


class Stop(Exception):
    """Ends a run the test has seen enough of."""


@pytest.fixture
def silent_server():
    """tcp://127.0.0.1:port of a server that accepts connections and never answers."""
    listener = socket.create_server(("127.0.0.1", 0))
    listener.settimeout(0.1)  # the loop below looks at ``stopped`` ten times a second
    accepted, stopped = [], threading.Event()

    def accept() -> None:
        while not stopped.is_set():
            with contextlib.suppress(TimeoutError):
                accepted.append(listener.accept()[0])

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    yield f"tcp://127.0.0.1:{listener.getsockname()[1]}"
    stopped.set()
    thread.join()
    listener.close()
    for connection in accepted:
        connection.close()


class HttpAnswer(socketserver.BaseRequestHandler):
    """What a web server such as nginx answers to bytes that are no HTTP request."""

    def handle(self) -> None:
        self.request.recv(65536)
        self.request.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Type: text/html\r\n"
                             b"Content-Length: 0\r\nConnection: close\r\n\r\n")


@pytest.fixture
def http_server():
    """tcp://127.0.0.1:port of a server that answers HTTP (its "HTTP/1.1" reads as a dask
    frame count of 3.47e18: a 3-EiB message)."""
    server = socketserver.ThreadingTCPServer(("127.0.0.1", 0), HttpAnswer)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"tcp://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()
    thread.join()


def test_a_scheduler_that_never_answers_is_given_up_with_one_line(silent_server):
    with pytest.raises(WorkspaceError) as refused:
        workspace_map("planar_2r", 1000, scheduler=silent_server, timeout=1.0)
    message = str(refused.value)
    assert silent_server in message and "no answer within 1 s" in message and "\n" not in message


def test_an_http_server_as_scheduler_is_one_line_exit_2(http_server, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["workspace", "planar_2r", "--samples", "1000", "--out", str(out), "-q",
                 "--scheduler", http_server]) == 2
    error = capsys.readouterr().err
    assert http_server in error and "does not answer as a dask.distributed scheduler" in error
    assert error.count("\n") == 1 and not out.exists()


@pytest.mark.parametrize("address", ["tcp://", "[::1", "inproc://", "file://", "file:///etc/passwd",
                                     "tcp://host:0", "tcp://[::g]:8786", "tcp://a b:8786"])
def test_malformed_scheduler_addresses_are_one_line_exit_2(address, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["workspace", "planar_2r", "--samples", "1000", "--out", str(out), "-q",
                 "--scheduler", address]) == 2
    error = capsys.readouterr().err
    assert "the address of a dask.distributed scheduler" in error and error.count("\n") == 1
    assert not out.exists()


def test_the_task_graph_stays_bounded_for_a_huge_run(two_link):
    """10**5 blocks run as graphs of CHUNK_BLOCKS blocks, one at a time on a local scheduler:
    every graph Dask is given has at most TASKS_PER_GRAPH tasks (the run is stopped after three)."""
    from dask.callbacks import Callback

    robot, module = two_link
    sizes = []

    def started(graph) -> None:
        sizes.append(len(graph))
        if len(sizes) == 3 or len(graph) > TASKS_PER_GRAPH:
            raise Stop

    with Callback(start=started), pytest.raises(Stop):
        workspace_map(robot, 10**8, voxel=0.1, block=1000, module=module, scheduler="synchronous")
    assert len(sizes) == 3 and max(sizes) <= TASKS_PER_GRAPH


def test_a_cluster_holds_a_bounded_number_of_tasks_for_a_huge_run(two_link):
    """On dask.distributed at most MIN_GRAPHS_IN_FLIGHT graphs are submitted at once (one
    thread): the scheduler's tasks stay below that many graphs' whatever N is."""
    from distributed import LocalCluster

    robot, module = two_link
    tasks, lines = [], []

    def report(line: str) -> None:
        lines.append(line)
        if "%" in line:
            tasks.append(len(cluster.scheduler.tasks))
            if len(tasks) == 3:
                raise Stop

    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0")
    with cluster, pytest.raises(Stop):
        workspace_map(robot, 10**8, voxel=0.1, block=1000, module=module, progress=True,
                      progress_every=0.0, report=report, scheduler=cluster.scheduler_address)
    assert len(tasks) == 3 and max(tasks) <= MIN_GRAPHS_IN_FLIGHT * TASKS_PER_GRAPH
    assert "100,000 blocks of 1,000" in lines[1] and "about" in lines[1]


def test_the_run_says_how_long_it_will_take_and_how_far_it_is(two_link):
    robot, module = two_link
    lines = []
    workspace_map(robot, 3 * CHUNK_BLOCKS * 100, voxel=0.1, block=100, module=module, progress=True,
                  progress_every=0.0, report=lines.append, scheduler="threads")
    assert lines[0].startswith("workspace: 19,200 samples in 192 blocks of 100 on Dask's threads")
    assert "about" in lines[0] and "million configurations/s per core" in lines[0]
    assert [line.split(" (")[0] for line in lines[1:]] == ["workspace: 33%", "workspace: 67%", "workspace: 100%"]
    assert "left" in lines[1] and lines[-1].startswith("workspace: 100% (19,200 of 19,200 samples) in ")


def test_a_run_that_cannot_finish_in_a_sane_time_is_refused_with_the_reason(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["workspace", "puma560", "--samples", "1e15", "--out", str(out)]) == 2
    error = capsys.readouterr().err
    assert "1e+15 samples would take about" in error and "years" in error
    assert "expected at most 30 days" in error and error.count("\n") == 1 and not out.exists()


def test_local_workers_are_capped_at_the_cores_saying_so():
    cores, notes = usable_cores(), []
    assert local_workers(cores, notes.append) == cores and notes == []
    assert local_workers(cores + 14, notes.append) == cores
    assert notes == [(f"--workers {cores + 14}: this machine has {cores} cores; starting {cores} workers "
                      "(one per core: more only share the cores and cost about 120 MB each)")]


@pytest.mark.exhaustive  # starts worker processes
def test_derive_workspace_with_more_workers_than_cores_starts_one_per_core(tmp_path, capsys):
    cores = usable_cores()
    assert main(["workspace", "planar_2r", "--samples", "1e4", "--out", str(tmp_path / "out"),
                 "--workers", str(cores + 1)]) == 0
    assert f"starting {cores} workers" in capsys.readouterr().err


@pytest.mark.parametrize(("options", "expected"), [
    (["--voxel", "1e300"], "voxel size 1e+300: expected a number in (0, 1e+12]"),
    (["--seed", str(2**63)], f"seed {2**63}: expected an integer in [0, 2**63)"),
    (["--block", "1e10"], f"block 10000000000: expected 1 to {MAX_BLOCK} samples per block"),
])
def test_out_of_range_voxel_seed_and_block_are_one_line_exit_2(tmp_path, capsys, options, expected):
    out = tmp_path / "out"
    assert main(["workspace", "planar_2r", "--samples", "1000", "--out", str(out), *options]) == 2
    error = capsys.readouterr().err
    assert expected in error and error.count("\n") == 1 and not out.exists()


def test_the_largest_seed_is_stored_exactly(two_link):
    robot, module = two_link
    result = workspace_map(robot, 100, voxel=0.5, seed=2**63 - 1, module=module, scheduler="synchronous")
    assert int(result.arrays()["seed"]) == 2**63 - 1


def test_the_dense_map_needs_its_grids_and_little_more(two_link):
    """Making a map of V hit voxels dense costs its five grids (40 bytes a voxel) and at most
    48 bytes per hit voxel beyond the summary (tracemalloc): 16M voxels stay within 0.7 GB + 48 V."""
    import tracemalloc

    robot, _ = two_link
    side, rows = 100, 10**6  # a 100³ grid, every voxel hit
    indices = np.stack(np.meshgrid(*(np.arange(side),) * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    keys = (((indices[:, 0] + (1 << 20)) << 42) | ((indices[:, 1] + (1 << 20)) << 21)
            | (indices[:, 2] + (1 << 20)))
    ones = np.ones(rows)
    summary = VoxelSummary(keys=keys, counts=np.ones(rows, dtype=np.int64), manipulability_sum=ones,
                           manipulability_min=ones, manipulability_max=ones,
                           orientations=np.full((rows, 2), 5, dtype=np.uint64),
                           histogram=np.zeros(HISTOGRAM_EDGES.size + 1, dtype=np.int64),
                           low=np.zeros(3), high=np.ones(3))
    sampling = Sampling(samples=rows, seed=0, block=rows, voxel=0.1, low=np.zeros(2), high=np.ones(2))
    tracemalloc.start()
    try:
        result = dense_map(robot, sampling, summary)
        current, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert result.counts.shape == (side,) * 3 and (result.reachability_index == 4 / 128).all()  # 5 = 0b101 in each word
    grids = 5 * 8 * rows
    assert grids <= current and peak <= grids + 48 * rows


def test_the_workspace_modules_have_no_import_circle_and_stay_small():
    """Issue 24: the plots, records and Dask modules never import derive.studies.workspace; no
    workspace module is over 600 lines, no class over 200."""
    for path in sorted((REPO / "derive" / "studies").glob("workspace*.py")):
        tree = ast.parse(path.read_text())
        imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
        imported |= {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
        if path.name != "workspace.py":
            assert "derive.studies.workspace" not in imported, path.name
        assert len(path.read_text().splitlines()) <= 600, path.name
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef):
                assert node.end_lineno - node.lineno < 200, (path.name, node.name)
