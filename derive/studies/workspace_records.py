"""The records of a workspace map, shared by :mod:`derive.studies.workspace` (which computes them),
:mod:`derive.studies.workspace_dask` (which runs them) and :mod:`derive.studies.workspace_plots`
(which draws them): what is sampled, a sparse per-voxel summary, the dense maps of a run with
the lines that summarise them, and the error a request that cannot be met raises."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from derive.output.render import UsageError

CHUNK_BLOCKS = 64  # blocks per Dask graph: fixes the order of the merges, hence the result's bits
DEFAULT_BANDS, DEFAULT_SECTORS = 8, 16  # 128 equal-area orientation cells
HISTOGRAM_EDGES = 10.0 ** np.arange(-12.0, 12.0 + 1e-9, 0.02)  # manipulability, log-spaced
FLAT_TOLERANCE = 1e-9  # an axis is flat where the positions spread less than this share of their size
# What the hit voxels measure, by the number of axes the positions spread along.
MEASURES = {3: ("volume", "^3", ""), 2: ("area", "^2", "planar map"), 1: ("length", "", "a line")}
AXES = "xyz"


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
    (length unit³); ``flat_axes`` the axes along which no position moves (z for a planar arm in
    the xy plane), ``area`` the hit voxels' area in the plane of a planar map (length unit²);
    ``histogram`` sample counts of manipulability over ``histogram_edges`` (first bin: below
    the first edge, last: above the last).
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
    def flat_axes(self) -> tuple[int, ...]:
        """The axes (0: x, 1: y, 2: z) along which the sampled positions do not spread: their
        bounding box is thinner than FLAT_TOLERANCE times its largest coordinate (or the voxel)
        there, rounding noise of a position that does not move. (2,) for a planar arm in xy."""
        low, high = self.bounding_box
        scale = max(float(np.abs(self.bounding_box).max()), self.voxel)
        return tuple(int(axis) for axis in np.flatnonzero(high - low <= FLAT_TOLERANCE * scale))

    @property
    def area(self) -> float:
        """The hit voxels' area in the plane of a planar map (exactly one flat axis): the voxels
        hit in the plane (the grid's layers across it merged) times s² (length unit²); NaN for
        any other map."""
        if len(self.flat_axes) != 1:
            return math.nan
        return float(np.count_nonzero(self.counts.any(axis=self.flat_axes[0]))) * self.voxel**2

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
            "area": np.array(self.area),
        }


def decimals(voxel: float) -> int:
    """Decimals that a voxel edge ``voxel`` justifies for a coordinate: a step of s/10 or finer
    (s/100 at most): 2 for 0.1, 3 for 0.044 (m), 0 for 44 (mm)."""
    return max(0, 1 - math.floor(math.log10(voxel) + 1e-12))


def coordinate(value: float, voxel: float) -> str:
    """A coordinate (length unit) to the :func:`decimals` of ``voxel``, never "-0.00"."""
    text = f"{value:.{decimals(voxel)}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def measure(result: WorkspaceMap, value: float) -> str:
    """A length, area or volume of hit voxels, ``value`` > 0, to one significant digit more than
    the number of voxels across the map's largest extent has (3 digits for 40 voxels across, at
    least 2), without an exponent: the estimate counts the voxels cut by the boundary in full, so
    more digits would be noise. 13.24 → "13.2"."""
    across = max(float(np.ptp(result.bounding_box, axis=0).max()) / result.voxel, 1.0)
    digits = max(2, math.ceil(math.log10(across)) + 1)
    return f"{value:.{max(0, digits - 1 - math.floor(math.log10(value)))}f}"


def summary_lines(result: WorkspaceMap) -> list[str]:
    """The lines ``derive workspace`` prints: the grid, the bounding box and its size, and the
    hit voxels' volume (length unit^3), or for a planar map their area in its plane (unit^2),
    for a line their length. Coordinates to the :func:`decimals` of the voxel, the measure as
    :func:`measure` rounds it."""
    s, unit = result.voxel, result.length_unit

    def number(value: float) -> str:
        return coordinate(value, s)

    low, high = result.bounding_box
    grid = " x ".join(map(str, result.counts.shape))
    lines = [
        f"{result.robot}: {result.sampling.samples:,} samples, voxel {s:g} {unit}, grid {grid} voxels "
        f"from corner ({', '.join(number(value) for value in result.origin)}) {unit}",
        "bounding box " + ", ".join(f"{AXES[axis]} [{number(low[axis])}, {number(high[axis])}]"
                                    for axis in range(3))
        + f" {unit} (size {' x '.join(number(value) for value in high - low)} {unit})",
    ]
    flat = result.flat_axes
    spread = [axis for axis in range(3) if axis not in flat]
    if not spread:
        point = ", ".join(number(value) for value in low)
        return [*lines, f"every position at one point, ({point}) {unit}"]
    hit = np.count_nonzero(result.counts.any(axis=flat) if flat else result.counts)
    name, power, kind = MEASURES[len(spread)]
    where = " and ".join(f"{AXES[axis]} = {number(low[axis])} {unit}" for axis in flat)
    prefix = f"{kind} (every position at {where}): " if flat else ""
    return [*lines, f"{prefix}{name} of hit voxels {measure(result, hit * s ** len(spread))} "
                    f"{unit}{power} ({hit:,} voxels of {s:g} {unit})"]
