"""The records of a workspace map, shared by :mod:`derive.studies.workspace` (which computes them),
:mod:`derive.studies.workspace_dask` (which runs them) and :mod:`derive.studies.workspace_plots`
(which draws them): what is sampled, a sparse per-voxel summary, the dense maps of a run, and
the error a request that cannot be met raises."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from derive.output.render import UsageError

CHUNK_BLOCKS = 64  # blocks per Dask graph: fixes the order of the merges, hence the result's bits
DEFAULT_BANDS, DEFAULT_SECTORS = 8, 16  # 128 equal-area orientation cells
HISTOGRAM_EDGES = 10.0 ** np.arange(-12.0, 12.0 + 1e-9, 0.02)  # manipulability, log-spaced


class WorkspaceError(UsageError):
    """The request cannot be met (a voxel too small or too large, a scheduler that does not answer, …)."""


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
    def blocks(self) -> int:
        """Number of blocks: ⌈samples / block⌉ (all full but the last)."""
        return -(-self.samples // self.block)

    def block_size(self, index: int) -> int:
        """Samples in block ``index`` (0 ≤ index < blocks)."""
        return min(self.block, self.samples - index * self.block)

    @property
    def orientation_cells(self) -> int:
        return self.bands * self.sectors


@dataclass(frozen=True)
class VoxelSummary:
    """Per-voxel statistics of some samples, sparse: one row per voxel that was hit.

    ``keys`` (V,) sorted int64 voxel keys (see :func:`derive.studies.workspace.voxel_keys`),
    ``counts`` (V,) samples, ``manipulability_sum``/``_min``/``_max`` (V,), ``orientations``
    (V, words) uint64 bit sets of the orientation cells reached; ``histogram``
    (len(HISTOGRAM_EDGES) + 1,) sample counts of manipulability below the first edge, between
    edges, and above the last; ``low``/``high`` (3,) the positions' bounding box.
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
