"""Workspace maps on Dask: sampled joint space → voxel reachability, manipulability, volume.

Joint configurations are drawn uniformly within the joint limits, block by block in a
``dask.array`` (block ``b`` draws from ``numpy.random.default_rng([seed, b])``), evaluated
with the robot's generated NumPy module (``forward`` and ``jacobian``) inside the blocks, and
each block is reduced at once to a sparse per-voxel summary; ``dask.array.reduction`` merges
the summaries in a fixed tree (chunk order), so no step ever holds more than one block of
samples and the result is bit for bit the same on every scheduler for a given seed and block
size. Plots live in :mod:`derive.studies.workspace_plots`.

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

import contextlib
import hashlib
import io
import json
import math
import sys
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from derive._version import __version__

from derive.output import render
from derive.output.render import UsageError, import_generated
from derive.model.robot import Robot, RobotFileError, load_robot, without_inertial_data

DEFAULT_SAMPLES = 1_000_000
DEFAULT_BLOCK = 1 << 17  # samples per Dask block: ~0.2 s of work per task for a 6-DOF arm
EVALUATION_BATCH = 4096  # samples evaluated at once inside a block: the intermediates stay in cache
DEFAULT_BANDS, DEFAULT_SECTORS = 8, 16  # 128 equal-area orientation cells
PILOT_SAMPLES = 4096  # configurations that choose the default voxel size
PILOT_STREAM = 1 << 32  # the pilot's generator: default_rng([seed, PILOT_STREAM]), never a block's
VOXELS_PER_EXTENT = 40  # default voxel: the pilot's largest extent / 40, two significant digits
MAX_VOXELS = 1 << 24  # dense grid limit (about 0.7 GB of maps)
INDEX_BITS = 21  # per axis in a voxel key: indices in [-2**20, 2**20)
HISTOGRAM_EDGES = 10.0 ** np.arange(-12.0, 12.0 + 1e-9, 0.02)  # manipulability, log-spaced
LOCAL_SCHEDULERS = ("synchronous", "threads")
WORKSPACE_MANIFEST = "WORKSPACE.json"  # the output folder's manifest (not generate's MANIFEST.json)


class WorkspaceError(UsageError):
    """The request cannot be met (a voxel too small or too large, a cluster without distributed, …)."""


@dataclass(frozen=True)
class Sampling:
    """What is sampled and how: everything that fixes the result bit for bit.

    ``low`` and ``high`` (DOF,) bound each joint (rad or file length unit); ``block`` is the
    number of samples per Dask block; ``voxel`` the voxel edge (file length unit).
    """

    samples: int
    seed: int
    block: int
    voxel: float
    low: np.ndarray
    high: np.ndarray
    bands: int = DEFAULT_BANDS
    sectors: int = DEFAULT_SECTORS

    @property
    def block_sizes(self) -> tuple[int, ...]:
        full, rest = divmod(self.samples, self.block)
        return (self.block,) * full + ((rest,) if rest else ())

    @property
    def orientation_cells(self) -> int:
        return self.bands * self.sectors


@dataclass(frozen=True)
class VoxelSummary:
    """Per-voxel statistics of some samples, sparse: one row per voxel that was hit.

    ``keys`` (V,) sorted voxel keys (see :func:`voxel_keys`), ``counts`` (V,) samples,
    ``manipulability_sum``/``_min``/``_max`` (V,), ``orientations`` (V, words) bit sets of
    the orientation cells reached; ``histogram`` (len(HISTOGRAM_EDGES) + 1,) sample counts
    of manipulability below the first edge, between edges, and above the last;
    ``low``/``high`` (3,) the positions' bounding box.
    """

    keys: np.ndarray
    counts: np.ndarray
    manipulability_sum: np.ndarray
    manipulability_min: np.ndarray
    manipulability_max: np.ndarray
    orientations: np.ndarray
    histogram: np.ndarray
    low: np.ndarray
    high: np.ndarray


@dataclass(frozen=True)
class WorkspaceMap:
    """The maps of one run. Arrays indexed [ix, iy, iz] over the base frame's x, y, z.

    ``counts`` (nx, ny, nz) int64 samples per voxel (they sum to ``samples``);
    ``reachability_index`` (nx, ny, nz) share of orientation cells reached (0 where empty);
    ``manipulability_mean``/``_min``/``_max`` (nx, ny, nz), NaN where empty; ``origin`` (3,)
    corner of voxel [0, 0, 0] and ``voxel`` its edge (file length unit); ``bounding_box``
    (2, 3) the sampled positions' min and max corners; ``volume`` the hit voxels' volume
    (length unit³); ``histogram`` sample counts of manipulability over ``histogram_edges``
    (first bin: below the first edge, last: above the last).
    """

    robot: str
    length_unit: str
    sampling: Sampling
    origin: np.ndarray
    counts: np.ndarray
    reachability_index: np.ndarray
    manipulability_mean: np.ndarray
    manipulability_min: np.ndarray
    manipulability_max: np.ndarray
    bounding_box: np.ndarray
    histogram: np.ndarray

    @property
    def voxel(self) -> float:
        return self.sampling.voxel

    @property
    def volume(self) -> float:
        return float(np.count_nonzero(self.counts)) * self.voxel**3

    @property
    def histogram_edges(self) -> np.ndarray:
        return HISTOGRAM_EDGES

    def arrays(self) -> dict[str, np.ndarray]:
        """Everything ``workspace.npz`` holds, by name."""
        s = self.sampling
        return {
            "robot": np.array(self.robot),
            "length_unit": np.array(self.length_unit),
            "samples": np.array(s.samples, dtype=np.int64),
            "seed": np.array(s.seed, dtype=np.int64),
            "block": np.array(s.block, dtype=np.int64),
            "joint_low": s.low,
            "joint_high": s.high,
            "voxel_size": np.array(s.voxel),
            "origin": self.origin,
            "counts": self.counts,
            "reachability_index": self.reachability_index,
            "orientation_bands": np.array(s.bands, dtype=np.int64),
            "orientation_sectors": np.array(s.sectors, dtype=np.int64),
            "manipulability_mean": self.manipulability_mean,
            "manipulability_min": self.manipulability_min,
            "manipulability_max": self.manipulability_max,
            "manipulability_histogram": self.histogram,
            "manipulability_edges": HISTOGRAM_EDGES,
            "bounding_box": self.bounding_box,
            "volume": np.array(self.volume),
        }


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


def sample_block(sampling: Sampling, block_id: tuple[int, int] | None = None,
                 block_info: dict | None = None) -> np.ndarray:
    """Block ``b`` of the joint samples: (block size, DOF), uniform in [low, high).

    Drawn from ``numpy.random.default_rng([seed, b])`` alone, so a block is the same
    whichever worker draws it, whenever.
    """
    size = block_info[None]["chunk-shape"][0]
    generator = np.random.default_rng([sampling.seed, block_id[0]])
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
    """Inverse of :func:`voxel_keys`: (V,) keys → (V, 3) int64 voxel indices."""
    mask, limit = (1 << INDEX_BITS) - 1, 1 << (INDEX_BITS - 1)
    return np.stack([(keys >> (2 * INDEX_BITS)) & mask, (keys >> INDEX_BITS) & mask, keys & mask],
                    axis=1) - limit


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


def workspace_graph(module: ModuleType, sampling: Sampling, split_every: int = 8) -> Any:
    """The lazy Dask computation: a 0-d object array whose value is the merged VoxelSummary.

    Samples (N, DOF) in blocks of ``sampling.block`` rows → ``map_blocks(evaluate_block)``
    (N, 5) → ``reduction`` (per block :func:`summarise_block`, then :func:`merge_summaries`
    over at most ``split_every`` parts at a time, in block order).
    """
    try:
        import dask.array as da
    except ImportError:
        raise WorkspaceError("derive workspace needs Dask: pip install 'derive[scale]'") from None
    dof = sampling.low.size
    q = da.map_blocks(partial(sample_block, sampling), chunks=(sampling.block_sizes, (dof,)),
                      dtype=np.float64, meta=np.empty((0, dof)), name=f"samples-{_token(sampling)}")
    # The two functions travel to the workers, not the whole module.
    features = q.map_blocks(evaluate_block, forward=module.forward, jacobian=module.jacobian,
                            sampling=sampling, chunks=(q.chunks[0], (5,)), dtype=np.float64,
                            meta=np.empty((0, 5)))
    return da.reduction(features, partial(_chunk, sampling=sampling), _combine, combine=_combine,
                        axis=(0, 1), keepdims=False, concatenate=False, dtype=object,
                        split_every=split_every, meta=np.empty((), dtype=object), name="voxels")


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
) -> WorkspaceMap:
    """Sample ``samples`` configurations of ``robot`` and reduce them to its workspace maps.

    Args:
        robot: built-in name, robot-file or URDF path, or a loaded Robot.
        samples: number of joint configurations N.
        voxel: voxel edge in the file's length unit (default: see :func:`default_voxel`).
        seed: block b draws from ``numpy.random.default_rng([seed, b])``.
        block: samples per Dask block (memory per task ≈ block · (DOF + 5) · 8 bytes).
        scheduler: None or "threads": Dask's threaded scheduler; "synchronous": one thread;
            otherwise the address of a ``dask.distributed`` scheduler (``tcp://host:8786``).
        workers: with no ``scheduler``, > 0 starts a ``LocalCluster`` of that many
            single-threaded worker processes for the run.
        progress: show Dask's progress bar (and, on a cluster, print the dashboard link).
        report: receives the progress lines that are not the bar itself.
        module: the robot's generated NumPy module, if already imported.
    """
    robot = robot if isinstance(robot, Robot) else load_robot(robot)
    if samples < 1 or block < 1:
        raise WorkspaceError(f"expected samples >= 1 and block >= 1, got {samples} and {block}")
    if scheduler is not None and workers:
        raise WorkspaceError("expected either a scheduler or a number of local workers, not both")
    module = module or import_generated(without_inertial_data(robot), "numpy")
    low, high = joint_ranges(robot, module)
    voxel = default_voxel(module, low, high, seed) if voxel is None else float(voxel)
    if not (math.isfinite(voxel) and voxel > 0):
        raise WorkspaceError(f"expected a voxel size > 0, got {voxel!r}")
    sampling = Sampling(samples=samples, seed=seed, block=block, voxel=voxel, low=low, high=high)
    summary = _compute(workspace_graph(module, sampling), scheduler, workers, progress, report)
    return _dense_map(robot, sampling, summary)


def default_voxel(module: ModuleType, low: np.ndarray, high: np.ndarray, seed: int) -> float:
    """1/40 of the largest extent of PILOT_SAMPLES tool positions, to two significant digits."""
    generator = np.random.default_rng([seed, PILOT_STREAM])
    positions = module.forward(low + (high - low) * generator.random((PILOT_SAMPLES, low.size)))[:, :3, 3]
    extent = float(np.ptp(positions, axis=0).max())
    if extent == 0.0:
        raise WorkspaceError("the tool point does not move; expected a robot whose joints move it")
    return float(f"{extent / VOXELS_PER_EXTENT:.2g}")


def _compute(graph: Any, scheduler: str | None, workers: int, progress: bool,
             report: Callable[[str], None]) -> VoxelSummary:
    """Run the graph on the scheduler asked for; returns its value."""
    if scheduler is None and workers == 0:
        scheduler = "threads"
    if scheduler in LOCAL_SCHEDULERS:
        from dask.diagnostics import ProgressBar

        if not progress:
            return graph.compute(scheduler=scheduler)
        with ProgressBar(out=sys.stderr):  # progress on stderr, results on stdout
            return graph.compute(scheduler=scheduler)
    if scheduler is not None and ":" not in scheduler:
        raise WorkspaceError(f"scheduler {scheduler!r}: expected 'threads', 'synchronous' or the "
                             "address of a dask.distributed scheduler, such as tcp://host:8786")
    try:
        from distributed import Client, LocalCluster
        from distributed import progress as progress_bar
    except ImportError:
        raise WorkspaceError("a cluster needs dask.distributed: pip install 'derive[scale]'") from None
    with contextlib.ExitStack() as stack:
        if scheduler is None:
            cluster = stack.enter_context(LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0"))
            client = stack.enter_context(Client(cluster))
        else:
            client = stack.enter_context(Client(scheduler))
        if progress:
            report(f"dashboard: {client.dashboard_link}")
        future = client.compute(graph)
        if progress:
            with contextlib.redirect_stdout(sys.stderr):  # its text bar writes to stdout
                progress_bar(future)
        return future.result()


def _dense_map(robot: Robot, sampling: Sampling, summary: VoxelSummary) -> WorkspaceMap:
    """The merged sparse summary as dense (nx, ny, nz) maps over the hit voxels' bounding box."""
    indices = key_indices(summary.keys)
    first = indices.min(axis=0)
    shape = tuple(int(n) for n in indices.max(axis=0) - first + 1)
    if math.prod(shape) > MAX_VOXELS:
        raise WorkspaceError(f"the map would have {math.prod(shape)} voxels ({shape}), more than "
                             f"{MAX_VOXELS}; expected a larger --voxel than {sampling.voxel:g}")
    at = tuple((indices - first).T)
    counts = np.zeros(shape, dtype=np.int64)
    counts[at] = summary.counts
    reached = np.unpackbits(summary.orientations.view(np.uint8), axis=1, bitorder="little")
    index = np.zeros(shape)
    index[at] = reached[:, : sampling.orientation_cells].sum(axis=1) / sampling.orientation_cells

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
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            archive.writestr(info, member.getvalue())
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
    "Sampling",
    "WorkspaceError",
    "WorkspaceMap",
    "check_output_folder",
    "workspace_map",
    "write_workspace",
]
