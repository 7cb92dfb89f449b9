"""Workspace maps on Dask: sampled joint space → voxel reachability, manipulability, volume.

Joint configurations are drawn uniformly within the joint limits, block by block in a
``dask.array`` (block ``b`` draws from ``numpy.random.default_rng([seed, b])``), evaluated
with the robot's generated NumPy module (``forward`` and ``jacobian``) inside the blocks, and
each block is reduced at once to a sparse per-voxel summary. The blocks run as a sequence of
small graphs of CHUNK_BLOCKS blocks each (:func:`chunk_graphs`), a few at a time
(:mod:`derive.studies.workspace_dask`): within a graph ``dask.array.reduction`` merges the
summaries in a fixed tree, and the graphs' summaries are merged in order as they come. So no
step holds more than one block of samples, the task graph does not grow with the number of
samples, and the result is bit for bit the same on every scheduler for a given seed and block
size. The records live in :mod:`derive.studies.workspace_records`, the plots in
:mod:`derive.studies.workspace_plots`.

The voxel grid is anchored at the base frame's origin: voxel (i, j, k) is the cube
[i s, (i+1) s) × [j s, (j+1) s) × [k s, (k+1) s) of the base frame (file length unit, s the
voxel size); the map's ``origin`` is the corner of its voxel [0, 0, 0].

Orientations (the reachability index of Zacharias et al., 2007): the tool frame's approach
axis z, a unit vector in the base frame, falls into one of ``bands × sectors`` equal-area
cells of the unit sphere: ``bands`` slices equal in z (equal in area, Archimedes) times
``sectors`` equal sectors of azimuth atan2(y, x). A voxel's reachability index is the share
of those cells that at least one of its samples reached, in [0, 1].
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import time
import zipfile
from collections.abc import Callable, Iterator, Sequence
from functools import partial
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from derive._version import __version__
from derive.model.robot import Robot, RobotFileError, load_robot, without_inertial_data
from derive.output import render
from derive.output.render import import_generated
from derive.studies.workspace_dask import (
    LOCAL_SCHEDULERS,
    PROGRESS_SECONDS,
    SCHEDULER_TIMEOUT,
    Progress,
    Runner,
    checked_address,
    duration,
    runner,
)
from derive.studies.workspace_records import (
    CHUNK_BLOCKS,
    DEFAULT_BANDS,
    DEFAULT_SECTORS,
    HISTOGRAM_EDGES,
    Sampling,
    VoxelSummary,
    WorkspaceError,
    WorkspaceMap,
    summary_lines,
)

DEFAULT_SAMPLES = 1_000_000
DEFAULT_BLOCK = 1 << 17  # samples per Dask block: ~0.2 s of work per task for a 6-DOF arm
MAX_BLOCK = 1 << 22  # samples per block: about 0.6 GB while a 6-DOF arm's block is evaluated
EVALUATION_BATCH = 4096  # samples evaluated at once inside a block: the intermediates stay in cache
PILOT_SAMPLES = 4096  # configurations that choose the default voxel size and time the work
PILOT_STREAM = 1 << 32  # the pilot's generator: default_rng([seed, PILOT_STREAM]), never a block's
VOXELS_PER_EXTENT = 40  # default voxel: the pilot's largest extent / 40, two significant digits
MAX_VOXELS = 1 << 24  # dense grid limit (0.7 GB of maps)
MAX_VOXEL = 1e12  # largest voxel edge (file length unit): a robot file's lengths are at most 1e12
SEED_LIMIT = 1 << 63  # seeds in [0, 2**63): workspace.npz stores the seed as int64
INDEX_BITS = 21  # per axis in a voxel key: indices in [-2**20, 2**20)
TASK_SECONDS = 1e-3  # Dask's cost per block in the time estimate (about 1 ms per task)
MAX_RUN_SECONDS = 30 * 86400.0  # a run estimated to take longer is refused
WORKSPACE_MANIFEST = "WORKSPACE.json"  # the output folder's manifest (not generate's MANIFEST.json)
_BITS_SET = np.array([byte.bit_count() for byte in range(256)], dtype=np.uint8)  # popcount of a byte


# -- sampling and evaluation (one block) ---------------------------------------------------


def joint_ranges(robot: Robot, module: ModuleType) -> tuple[np.ndarray, np.ndarray]:
    """(low, high), each (DOF,): the generated module's JOINT_LIMITS (rad, length unit).

    A revolute joint without limits is sampled over one turn [-π, π); a prismatic joint
    without limits has no range to sample and is refused.
    """
    low, high = np.empty(module.DOF), np.empty(module.DOF)
    for index, (name, kind, limits) in enumerate(
            zip(module.JOINT_NAMES, module.JOINT_TYPES, module.JOINT_LIMITS, strict=True)):
        if limits is None and kind == "prismatic":
            raise RobotFileError(
                f"{robot.source.path}: joint {index + 1} ({name}): field 'limits': a prismatic "
                "joint needs limits to be sampled; expected [low, high] in the file")
        low[index], high[index] = limits if limits is not None else (-math.pi, math.pi)
    return low, high


def sample_block(sampling: Sampling, first: int, block_id: tuple[int, int] | None = None,
                 block_info: dict | None = None) -> np.ndarray:
    """Block ``b = first + block_id[0]`` of the joint samples: (block size, DOF), uniform in [low, high).

    Drawn from ``numpy.random.default_rng([seed, b])`` alone, so a block is the same
    whichever worker draws it, whenever.
    """
    size = block_info[None]["chunk-shape"][0]
    generator = np.random.default_rng([sampling.seed, first + block_id[0]])
    return sampling.low + (sampling.high - sampling.low) * generator.random((size, sampling.low.size))


def manipulability(jacobian: np.ndarray) -> np.ndarray:
    """Yoshikawa's measure of (..., 6, DOF) Jacobians (rows [v; ω]) → (...).

    For DOF ≥ 6, √det(J Jᵀ) of the whole J (|det J| for DOF = 6; units length unit³ for a
    revolute arm). An arm of fewer joints cannot span the six directions, so for DOF < 6 it
    is the positional measure of the linear rows Jv (3 × DOF): √det(Jv Jvᵀ) for DOF = 3, 4, 5,
    √det(Jvᵀ Jv) for DOF < 3 (a planar 2R arm: a1 a2 |sin θ2|) — in every case the product of
    the min(rows, DOF) singular values of the rows used.
    """
    used = jacobian if jacobian.shape[-1] >= 6 else jacobian[..., :3, :]
    rows, dof = used.shape[-2:]
    if dof == rows:
        return np.abs(np.linalg.det(used))
    transposed = np.swapaxes(used, -1, -2)
    gram = used @ transposed if dof > rows else transposed @ used
    return np.sqrt(np.maximum(np.linalg.det(gram), 0.0))


def orientation_cells(approach: np.ndarray, bands: int, sectors: int) -> np.ndarray:
    """Equal-area cell of unit vectors (..., 3) → (...) int64 in [0, bands·sectors).

    Cell = band · sectors + sector, band = ⌊(z + 1)/2 · bands⌋, sector = ⌊(atan2(y, x) + π)/2π · sectors⌋.
    """
    band = np.clip(np.floor((approach[..., 2] + 1.0) * 0.5 * bands), 0, bands - 1).astype(np.int64)
    azimuth = np.arctan2(approach[..., 1], approach[..., 0])
    sector = np.floor((azimuth + math.pi) / (2 * math.pi) * sectors).astype(np.int64) % sectors
    return band * sectors + sector


def evaluate_block(q: np.ndarray, forward: Callable, jacobian: Callable, sampling: Sampling) -> np.ndarray:
    """Joint samples (K, DOF) → (K, 5) float64: tool position x, y, z, orientation cell, manipulability.

    ``forward`` and ``jacobian`` (the generated module's) run on EVALUATION_BATCH rows at a time.
    """
    features = np.empty((q.shape[0], 5))
    for start in range(0, q.shape[0], EVALUATION_BATCH):
        rows = slice(start, start + EVALUATION_BATCH)
        pose = forward(q[rows])
        features[rows, :3] = pose[:, :3, 3]
        features[rows, 3] = orientation_cells(pose[:, :3, 2], sampling.bands, sampling.sectors)
        features[rows, 4] = manipulability(jacobian(q[rows]))
    return features


# -- reduction ------------------------------------------------------------------------------


def voxel_keys(positions: np.ndarray, voxel: float) -> np.ndarray:
    """Positions (K, 3) → (K,) int64 keys packing the voxel indices ⌊p / voxel⌋ (21 bits each)."""
    indices = np.floor(positions / voxel)
    limit = 1 << (INDEX_BITS - 1)
    if indices.size and (indices.min() < -limit or indices.max() >= limit):
        raise WorkspaceError(f"voxel size {voxel:g} is too small for this workspace: a voxel "
                             f"index passes ±{limit}; expected a larger --voxel")
    shifted = indices.astype(np.int64) + limit
    return (shifted[:, 0] << (2 * INDEX_BITS)) | (shifted[:, 1] << INDEX_BITS) | shifted[:, 2]


def key_indices(keys: np.ndarray) -> np.ndarray:
    """Inverse of :func:`voxel_keys`: (V,) keys → (V, 3) int64 voxel indices (24 bytes a key)."""
    mask, limit = (1 << INDEX_BITS) - 1, 1 << (INDEX_BITS - 1)
    indices = np.empty((keys.size, 3), dtype=np.int64)
    for axis in range(3):
        np.right_shift(keys, (2 - axis) * INDEX_BITS, out=indices[:, axis])
    indices &= mask
    indices -= limit
    return indices


def summarise_block(features: np.ndarray, sampling: Sampling) -> VoxelSummary:
    """One block's (K, 5) features, K ≥ 1 (no block is empty) → its sparse :class:`VoxelSummary`."""
    keys = voxel_keys(features[:, :3], sampling.voxel)
    order = np.argsort(keys, kind="stable")
    keys, features = keys[order], features[order]
    starts = _group_starts(keys)
    unique, counts = keys[starts], np.diff(np.append(starts, keys.size))
    w = features[:, 4]
    words = -(-sampling.orientation_cells // 64)
    cells = features[:, 3].astype(np.int64)
    orientations = np.zeros((unique.size, words), dtype=np.uint64)
    voxel_of = np.repeat(np.arange(unique.size), counts)
    np.bitwise_or.at(orientations, (voxel_of, cells // 64), np.uint64(1) << (cells % 64).astype(np.uint64))
    positions = features[:, :3]
    return VoxelSummary(
        keys=unique,
        counts=counts.astype(np.int64),
        manipulability_sum=np.add.reduceat(w, starts),
        manipulability_min=np.minimum.reduceat(w, starts),
        manipulability_max=np.maximum.reduceat(w, starts),
        orientations=orientations,
        histogram=np.bincount(np.searchsorted(HISTOGRAM_EDGES, w, side="right"),
                              minlength=HISTOGRAM_EDGES.size + 1).astype(np.int64),
        low=positions.min(axis=0),
        high=positions.max(axis=0),
    )


def merge_summaries(parts: Sequence[VoxelSummary]) -> VoxelSummary:
    """Merge summaries in the order given (sums add in that order, so the result is fixed)."""
    keys = np.concatenate([part.keys for part in parts])
    order = np.argsort(keys, kind="stable")  # stable: a voxel's rows stay in part order
    starts = _group_starts(keys[order])
    unique = keys[order][starts]

    def joined(field: str) -> np.ndarray:
        return np.concatenate([getattr(part, field) for part in parts])[order]

    return VoxelSummary(
        keys=unique,
        counts=np.add.reduceat(joined("counts"), starts),
        manipulability_sum=np.add.reduceat(joined("manipulability_sum"), starts),
        manipulability_min=np.minimum.reduceat(joined("manipulability_min"), starts),
        manipulability_max=np.maximum.reduceat(joined("manipulability_max"), starts),
        orientations=np.bitwise_or.reduceat(joined("orientations"), starts, axis=0),
        histogram=np.sum([part.histogram for part in parts], axis=0),
        low=np.min([part.low for part in parts], axis=0),
        high=np.max([part.high for part in parts], axis=0),
    )


def _group_starts(sorted_keys: np.ndarray) -> np.ndarray:
    """Indices where a new key begins in a sorted (K,) array (K ≥ 1)."""
    return np.flatnonzero(np.concatenate([[True], sorted_keys[1:] != sorted_keys[:-1]]))


def _chunk(features: np.ndarray, axis: Any, keepdims: bool, sampling: Sampling,
           computing_meta: bool = False) -> VoxelSummary | np.ndarray:
    return features if computing_meta else summarise_block(features, sampling)


def _combine(parts: VoxelSummary | list, axis: Any, keepdims: bool) -> VoxelSummary:
    return merge_summaries(_flattened(parts))


def _flattened(parts: VoxelSummary | list) -> list[VoxelSummary]:
    if isinstance(parts, VoxelSummary):
        return [parts]
    return [summary for part in parts for summary in _flattened(part)]


def chunk_graph(module: ModuleType, sampling: Sampling, first: int, count: int,
                split_every: int = 8) -> Any:
    """The lazy Dask computation of blocks ``first`` … ``first + count - 1``: a 0-d object
    array whose value is their merged VoxelSummary.

    Samples (K, DOF) in blocks of ``sampling.block`` rows → ``map_blocks(evaluate_block)``
    (K, 5) → ``reduction`` (per block :func:`summarise_block`, then :func:`merge_summaries`
    over at most ``split_every`` parts at a time, in block order). About four tasks per block.
    """
    try:
        import dask.array as da
    except ImportError:
        raise WorkspaceError("derive workspace needs Dask: pip install 'derive[scale]'") from None
    dof = sampling.low.size
    sizes = tuple(sampling.block_size(index) for index in range(first, first + count))
    q = da.map_blocks(partial(sample_block, sampling, first), chunks=(sizes, (dof,)), dtype=np.float64,
                      meta=np.empty((0, dof)), name=f"samples-{_token(sampling)}-{first}")
    # The two functions travel to the workers, not the whole module.
    features = q.map_blocks(evaluate_block, forward=module.forward, jacobian=module.jacobian,
                            sampling=sampling, chunks=(q.chunks[0], (5,)), dtype=np.float64,
                            meta=np.empty((0, 5)))
    return da.reduction(features, partial(_chunk, sampling=sampling), _combine, combine=_combine,
                        axis=(0, 1), keepdims=False, concatenate=False, dtype=object,
                        split_every=split_every, meta=np.empty((), dtype=object), name="voxels")


def chunk_graphs(module: ModuleType, sampling: Sampling) -> Iterator[Any]:
    """The run as a sequence of :func:`chunk_graph` of CHUNK_BLOCKS blocks each (the last one
    shorter), built one at a time as they are asked for: no graph of all blocks ever exists."""
    for first in range(0, sampling.blocks, CHUNK_BLOCKS):
        yield chunk_graph(module, sampling, first, min(CHUNK_BLOCKS, sampling.blocks - first))


def _token(sampling: Sampling) -> str:
    text = repr((sampling.samples, sampling.seed, sampling.block, sampling.voxel,
                 sampling.low.tolist(), sampling.high.tolist(), sampling.bands, sampling.sectors))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# -- running ----------------------------------------------------------------------------------


def workspace_map(
    robot: str | Path | Robot,
    samples: int = DEFAULT_SAMPLES,
    *,
    voxel: float | None = None,
    seed: int = 0,
    block: int = DEFAULT_BLOCK,
    scheduler: str | None = None,
    workers: int = 0,
    progress: bool = False,
    report: Callable[[str], None] = print,
    module: ModuleType | None = None,
    timeout: float = SCHEDULER_TIMEOUT,
    progress_every: float = PROGRESS_SECONDS,
) -> WorkspaceMap:
    """Sample ``samples`` configurations of ``robot`` and reduce them to its workspace maps.

    The blocks run as a sequence of graphs of CHUNK_BLOCKS blocks each, a few at a time, and
    their summaries are merged in block order as they come, so memory does not grow with N.

    Args:
        robot: built-in name, robot-file or URDF path, or a loaded Robot.
        samples: number of joint configurations N.
        voxel: voxel edge in the file's length unit (default: see :func:`default_voxel`).
        seed: block b draws from ``numpy.random.default_rng([seed, b])``; 0 ≤ seed < 2**63.
        block: samples per Dask block, 1 … MAX_BLOCK (memory per task ≈ block · (DOF + 5) · 8
            bytes, twice that while it is sorted).
        scheduler: None or "threads": Dask's threaded scheduler; "synchronous": one thread;
            otherwise the address of a ``dask.distributed`` scheduler (``tcp://host:8786``).
        workers: with no ``scheduler``, > 0 starts a ``LocalCluster`` of that many
            single-threaded worker processes for the run (at most one per core).
        progress: print the time estimate, progress lines and, on a cluster, the dashboard link.
        report: receives those lines, and the note when ``workers`` is capped.
        module: the robot's generated NumPy module, if already imported.
        timeout: seconds to wait for a scheduler at an address to answer, and for its first
            worker (SCHEDULER_TIMEOUT).
        progress_every: seconds between progress lines.

    Raises WorkspaceError (one line) for a request that cannot be met, among them a run
    estimated to take more than MAX_RUN_SECONDS.
    """
    robot = robot if isinstance(robot, Robot) else load_robot(robot)
    _check_request(samples, block, seed, voxel, scheduler, workers)
    module = module or import_generated(without_inertial_data(robot), "numpy")
    low, high = joint_ranges(robot, module)
    pilot = pilot_configurations(low, high, seed)
    voxel = default_voxel(module, pilot) if voxel is None else float(voxel)
    sampling = Sampling(samples=samples, seed=seed, block=block, voxel=voxel, low=low, high=high)
    rate = pilot_rate(module, sampling, pilot)
    lines = Progress(samples, report if progress else None, progress_every)
    with runner(scheduler, workers, timeout, report, progress) as run:
        seconds = run_seconds(sampling, rate, run.parallel)
        where = _where(run)
        if seconds > MAX_RUN_SECONDS:
            raise WorkspaceError(
                f"{samples:.3g} samples would take about {duration(seconds)} {where}, at about "
                f"{rate / 1e6:.2g} million configurations/s per core (timed on {PILOT_SAMPLES} pilot "
                f"samples) and {TASK_SECONDS * 1e3:g} ms per block of {block}; expected at most "
                f"{duration(MAX_RUN_SECONDS)}: fewer --samples, or more cores (--scheduler)")
        lines.start(f"workspace: {samples:,} samples in {sampling.blocks:,} block{'s' * (sampling.blocks > 1)} of {block:,} {where}: "
                    f"about {duration(seconds)} (pilot: {rate / 1e6:.2g} million configurations/s per core)")
        merged = None
        for index, summary in enumerate(run.results(chunk_graphs(module, sampling))):
            merged = summary if merged is None else merge_summaries([merged, summary])
            lines.advance(min(samples, (index + 1) * CHUNK_BLOCKS * block))
    return dense_map(robot, sampling, merged)


def _check_request(samples: int, block: int, seed: int, voxel: float | None, scheduler: str | None,
                   workers: int) -> None:
    """Refuse, before any work, what no run can do (one line each)."""
    if samples < 1:
        raise WorkspaceError(f"expected samples >= 1, got {samples}")
    if not 1 <= block <= MAX_BLOCK:
        raise WorkspaceError(f"block {block}: expected 1 to {MAX_BLOCK} samples per block (a block "
                             "is held in memory whole, about block · (DOF + 5) · 16 bytes)")
    if not 0 <= seed < SEED_LIMIT:
        raise WorkspaceError(f"seed {seed}: expected an integer in [0, 2**63)")
    if voxel is not None and not (math.isfinite(voxel) and 0 < voxel <= MAX_VOXEL):
        raise WorkspaceError(f"voxel size {voxel!r}: expected a number in (0, {MAX_VOXEL:g}]")
    if scheduler is not None and workers:
        raise WorkspaceError("expected either a scheduler or a number of local workers, not both")
    if scheduler is not None and scheduler not in LOCAL_SCHEDULERS:
        checked_address(scheduler)
    if workers < 0:
        raise WorkspaceError(f"expected workers >= 0, got {workers}")


def _where(run: Runner) -> str:
    """Where the run's blocks are evaluated, for a message."""
    if run.scheduler == "threads":
        return "on Dask's threads (about one core: the generated code holds the GIL)"
    if run.scheduler == "synchronous":
        return "in one thread"
    return f"on {run.parallel} worker thread{'s' * (run.parallel > 1)}"


def run_seconds(sampling: Sampling, rate: float, parallel: int) -> float:
    """Estimated wall time (s) of a run: its samples at ``rate`` configurations/s per core and
    TASK_SECONDS per block, spread over ``parallel`` cores."""
    return (sampling.samples / rate + sampling.blocks * TASK_SECONDS) / parallel


def pilot_configurations(low: np.ndarray, high: np.ndarray, seed: int) -> np.ndarray:
    """(PILOT_SAMPLES, DOF) configurations uniform in [low, high), from ``default_rng([seed,
    PILOT_STREAM])``: no block's stream."""
    generator = np.random.default_rng([seed, PILOT_STREAM])
    return low + (high - low) * generator.random((PILOT_SAMPLES, low.size))


def default_voxel(module: ModuleType, pilot: np.ndarray) -> float:
    """1/40 of the largest extent of the pilot configurations' (P, DOF) tool positions, to two
    significant digits (file length unit)."""
    extent = float(np.ptp(module.forward(pilot)[:, :3, 3], axis=0).max())
    if extent == 0.0:
        raise WorkspaceError("the tool point does not move; expected a robot whose joints move it")
    return float(f"{extent / VOXELS_PER_EXTENT:.2g}")


def pilot_rate(module: ModuleType, sampling: Sampling, pilot: np.ndarray) -> float:
    """Configurations per second per core of a block's whole work (evaluation and summary),
    timed on the pilot configurations (P, DOF), the better of two runs.

    Refuses, before any sampling, a voxel too small for the pilot's positions (a voxel index
    beyond ±2**20, or a grid of more than MAX_VOXELS over their bounding box).
    """
    best = math.inf
    for _ in range(2):
        started = time.perf_counter()
        summary = summarise_block(evaluate_block(pilot, module.forward, module.jacobian, sampling), sampling)
        best = min(best, time.perf_counter() - started)
    _check_grid(key_indices(summary.keys), sampling.voxel)
    return pilot.shape[0] / max(best, 1e-9)


def _check_grid(indices: np.ndarray, voxel: float) -> tuple[np.ndarray, tuple[int, ...]]:
    """The first voxel (3,) and the shape of the dense grid over hit voxels' (V, 3) indices; refuses
    more than MAX_VOXELS."""
    first = indices.min(axis=0)
    shape = tuple(int(n) for n in indices.max(axis=0) - first + 1)
    if math.prod(shape) > MAX_VOXELS:
        raise WorkspaceError(f"the map would have at least {math.prod(shape)} voxels ({shape}), more "
                             f"than {MAX_VOXELS}; expected a larger --voxel than {voxel:g}")
    return first, shape


def dense_map(robot: Robot, sampling: Sampling, summary: VoxelSummary) -> WorkspaceMap:
    """The merged sparse summary (V rows) as dense (nx, ny, nz) maps over the hit voxels'
    bounding box.

    Memory beyond the summary: the five grids (40 bytes a voxel) and at most 48 bytes per hit
    voxel while they are filled.
    """
    indices = key_indices(summary.keys)
    first, shape = _check_grid(indices, sampling.voxel)
    indices -= first
    at = tuple(indices.T)
    counts = np.zeros(shape, dtype=np.int64)
    counts[at] = summary.counts
    index = np.zeros(shape)
    index[at] = _BITS_SET[summary.orientations.view(np.uint8)].sum(axis=1) / sampling.orientation_cells

    def statistic(values: np.ndarray) -> np.ndarray:
        grid = np.full(shape, np.nan)
        grid[at] = values
        return grid

    return WorkspaceMap(
        robot=robot.name,
        length_unit=robot.length_unit,
        sampling=sampling,
        origin=first * sampling.voxel,
        counts=counts,
        reachability_index=index,
        manipulability_mean=statistic(summary.manipulability_sum / summary.counts),
        manipulability_min=statistic(summary.manipulability_min),
        manipulability_max=statistic(summary.manipulability_max),
        bounding_box=np.stack([summary.low, summary.high]),
        histogram=summary.histogram,
    )


# -- output -----------------------------------------------------------------------------------


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """An ``.npz`` archive (as ``numpy.load`` reads it) with fixed timestamps: same arrays, same bytes."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, array in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            with archive.open(info, "w") as member:  # streamed into the compressor: no copy of the array
                np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)
    return buffer.getvalue()


def write_workspace(result: WorkspaceMap, robot: Robot, out_dir: str | Path) -> list[Path]:
    """Write ``<out_dir>/<robot>/``: workspace.npz and the figures, replacing that robot's files.

    The folder is owned as ``derive generate`` owns its own (:mod:`derive.output.render`): a
    ``WORKSPACE.json`` lists the files, a foreign folder (also ``derive generate``'s, whose
    manifest is ``MANIFEST.json``) is refused, and the new tree is swapped in whole, so a
    failure leaves the previous maps.
    """
    from derive.studies.workspace_plots import figures

    shown = Path(out_dir)
    out = render.output_folder(shown)
    render.read_manifest(out, shown, WORKSPACE_MANIFEST)
    files = {f"{robot.name}/workspace.npz": npz_bytes(result.arrays()),
             **{f"{robot.name}/{name}": data for name, data in figures(result).items()}}
    out.parent.mkdir(parents=True, exist_ok=True)
    with render.output_lock(out, shown):
        previous = render.read_manifest(out, shown, WORKSPACE_MANIFEST)
        robots = {**previous, robot.name: {
            "source": robot.source.path, "sha256": robot.source.sha256,
            "files": {path: hashlib.sha256(data).hexdigest() for path, data in sorted(files.items())},
        }}
        manifest = {"generator": _versions(), "robots": {name: robots[name] for name in sorted(robots)}}
        listed = {path for entry in previous.values() for path in entry["files"]}
        stale = [path for path in previous.get(robot.name, {}).get("files", {}) if path not in files]
        files[WORKSPACE_MANIFEST] = json.dumps(manifest, indent=2, sort_keys=True) + "\n"
        render.write_tree(files, out, shown, owned={WORKSPACE_MANIFEST, *listed}, removed=stale)
    return [shown / path for path in sorted(files)]


def check_output_folder(out_dir: str | Path) -> None:
    """Refuse, before any work, an output folder that is not derive's (see :func:`write_workspace`)."""
    shown = Path(out_dir)
    render.read_manifest(render.output_folder(shown), shown, WORKSPACE_MANIFEST)


def _versions() -> dict[str, str]:
    import dask

    return {"derive": __version__, "numpy": np.__version__, "dask": dask.__version__}


__all__ = [
    "DEFAULT_BANDS",
    "DEFAULT_SECTORS",
    "HISTOGRAM_EDGES",
    "Sampling",
    "VoxelSummary",
    "WorkspaceError",
    "WorkspaceMap",
    "check_output_folder",
    "summary_lines",
    "workspace_map",
    "write_workspace",
]
