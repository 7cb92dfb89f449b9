"""Figures of a workspace map: reachability slices, a 3-D view, the manipulability histogram.

Each figure is rendered to PNG bytes in memory, so ``derive.studies.workspace.write_workspace``
writes the whole folder at once.
"""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator

from derive.studies.workspace_records import WorkspaceMap, coordinate, measure

FIGURE_DPI = 110
MAX_VOXELS_SHOWN = 20_000  # the 3-D view shows at most this many voxels (every k-th hit voxel)
AXES = "xyz"
FLAT_LAYER = 0.3  # a slice lower than this share of its width is drawn in a low figure
THINNEST_SIDE = 0.3  # the 3-D view's shortest box side, as a share of its longest
TICKS_ALONG_LONGEST = 6  # tick intervals on the 3-D view's longest axis; shorter axes get fewer


def figures(result: WorkspaceMap) -> dict[str, bytes]:
    """File name → PNG bytes: reachability_xy.png, reachability_xz.png, workspace_3d.png,
    manipulability_histogram.png."""
    return {
        "reachability_xy.png": _png(plot_slice(result, normal=2)),
        "reachability_xz.png": _png(plot_slice(result, normal=1)),
        "workspace_3d.png": _png(plot_voxels(result)),
        "manipulability_histogram.png": _png(plot_histogram(result)),
    }


def slice_layer(result: WorkspaceMap, normal: int) -> int:
    """Index along axis ``normal`` of the layer shown: the one through the base frame's origin
    when the map has it and it holds hit voxels, else the layer with the most hit voxels."""
    through_origin = int(np.floor(-result.origin[normal] / result.voxel + 1e-9))
    hits = np.count_nonzero(result.counts, axis=tuple(a for a in range(3) if a != normal))
    if 0 <= through_origin < hits.size and hits[through_origin]:
        return through_origin
    return int(np.argmax(hits))


def plot_slice(result: WorkspaceMap, normal: int) -> plt.Figure:
    """The reachability index on one layer of voxels perpendicular to axis ``normal`` (1: y, 2: z)."""
    layer = slice_layer(result, normal)
    index = np.take(result.reachability_index, layer, axis=normal)
    counts = np.take(result.counts, layer, axis=normal)
    across, up = [a for a in range(3) if a != normal]
    low = result.origin
    high = result.origin + np.array(result.counts.shape) * result.voxel
    # A flat layer (a planar map seen edge-on: one voxel high): a low figure, the colour bar below.
    ratio = (high[up] - low[up]) / (high[across] - low[across])
    flat = ratio < FLAT_LAYER
    figure, axes = plt.subplots(figsize=(6.4, 2.3 + 4.4 * ratio if flat else 5.4),
                                layout="constrained")
    image = axes.imshow(np.ma.masked_where(counts == 0, index).T, origin="lower", cmap="viridis",
                        vmin=0, vmax=1, interpolation="nearest",
                        extent=(low[across], high[across], low[up], high[up]))
    figure.colorbar(image, ax=axes, label="reachability index (share of orientation cells reached)",
                    orientation="horizontal" if flat else "vertical")
    unit = result.length_unit
    axes.set_xlabel(f"{AXES[across]} [{unit}]")
    axes.set_ylabel(f"{AXES[up]} [{unit}]")
    start = low[normal] + layer * result.voxel
    planar = ""
    if len(result.flat_axes) == 1:
        plane = result.flat_axes[0]
        planar = f"\nplanar map: every position at {AXES[plane]} = {_coordinate(result, plane)} {unit}"
    axes.set_title(f"{result.robot}: {AXES[normal]} in [{start:.4g}, {start + result.voxel:.4g}) {unit}, "
                   f"N = {result.sampling.samples:,}{planar}", parse_math=False)
    if flat:  # one tick, where the positions are: a layer a few pixels high has room for no more
        axes.set_yticks([result.bounding_box[0, up]], [_coordinate(result, up)])
    axes.set_aspect("equal")
    return figure


def plot_voxels(result: WorkspaceMap) -> plt.Figure:
    """Hit voxels' centres in 3-D, coloured by reachability index; cut away at y > 0 (base
    frame) where that leaves voxels, to show the inside. A planar map (one flat axis) has no
    inside and no depth: it is drawn face-on instead (:func:`plot_plane`)."""
    if len(result.flat_axes) == 1:
        return plot_plane(result, result.flat_axes[0])
    hit = np.argwhere(result.counts > 0)
    cut = hit[result.origin[1] + (hit[:, 1] + 0.5) * result.voxel <= 0]
    shown = "hit voxels, y ≤ 0" if len(cut) else "hit voxels"
    hit = cut if len(cut) else hit
    hit = hit[:: max(1, -(-len(hit) // MAX_VOXELS_SHOWN))]
    centres = result.origin + (hit + 0.5) * result.voxel
    figure = plt.figure(figsize=(7, 6), layout="constrained")
    axes = figure.add_subplot(projection="3d")
    points = axes.scatter(*centres.T, c=result.reachability_index[tuple(hit.T)], cmap="viridis",
                          vmin=0, vmax=1, s=2, alpha=0.5)
    figure.colorbar(points, ax=axes, shrink=0.7, label="reachability index")
    unit = result.length_unit
    spans = np.maximum(np.ptp(centres, axis=0), result.voxel)
    # True proportions, except that no side of the box is drawn shorter than THINNEST_SIDE of
    # the longest (a thin map would be a sliver without room for its ticks' labels).
    box = np.maximum(spans, THINNEST_SIDE * spans.max())
    axes.set_box_aspect(box, zoom=0.85)  # at the default zoom a wide box's corners leave the figure
    for name, axis, side in zip(AXES, (axes.xaxis, axes.yaxis, axes.zaxis), box, strict=True):
        axis.set_label_text(f"{name} [{unit}]")
        axis.labelpad = 8  # clear of the tick labels
        # As many ticks as the side holds apart: the longest TICKS_ALONG_LONGEST, a short one two.
        ticks = max(2, round(TICKS_ALONG_LONGEST * side / box.max()))
        axis.set_major_locator(MaxNLocator(nbins=ticks))
    axes.set_title(f"{result.robot}: {shown} (edge {result.voxel:g} {unit})\n"
                   f"volume of hit voxels ≈ {measure(result, result.volume)} {unit}³",
                   parse_math=False)
    return figure


def plot_plane(result: WorkspaceMap, flat: int) -> plt.Figure:
    """A planar map face-on: every voxel hit in its plane (the layers across it merged),
    coloured by the reachability index, with the area of hit voxels."""
    across, up = [a for a in range(3) if a != flat]
    hit = result.counts.any(axis=flat)
    index = np.max(result.reachability_index, axis=flat)
    low = result.origin
    high = result.origin + np.array(result.counts.shape) * result.voxel
    figure, axes = plt.subplots(figsize=(6.4, 5.6), layout="constrained")
    image = axes.imshow(np.ma.masked_where(~hit, index).T, origin="lower", cmap="viridis", vmin=0,
                        vmax=1, interpolation="nearest",
                        extent=(low[across], high[across], low[up], high[up]))
    figure.colorbar(image, ax=axes, shrink=0.8, label="reachability index")
    unit = result.length_unit
    axes.set_xlabel(f"{AXES[across]} [{unit}]")
    axes.set_ylabel(f"{AXES[up]} [{unit}]")
    at = _coordinate(result, flat)
    axes.set_title(f"{result.robot}: planar map, every position at {AXES[flat]} = {at} {unit}\n"
                   f"hit voxels (edge {result.voxel:g} {unit}): "
                   f"area ≈ {measure(result, result.area)} {unit}²", parse_math=False)
    axes.set_aspect("equal")
    axes.grid(True, alpha=0.3)
    return figure


def _coordinate(result: WorkspaceMap, axis: int) -> str:
    """The sampled positions' lowest coordinate along ``axis`` to the voxel's decimals."""
    return coordinate(result.bounding_box[0, axis], result.voxel)


def plot_histogram(result: WorkspaceMap) -> plt.Figure:
    """Samples per manipulability bin (log-spaced bins; the samples below the first edge noted)."""
    edges, counts = result.histogram_edges, result.histogram
    inner = counts[1:-1]
    used = np.flatnonzero(inner)
    figure, axes = plt.subplots(figsize=(7, 4.5), layout="constrained")
    if used.size:
        first, last = used[0], used[-1] + 1
        axes.stairs(inner[first:last], edges[first:last + 1], fill=True, alpha=0.8)
        axes.set_xscale("log")
    rows = "J" if result.sampling.low.size >= 6 else "Jv"
    axes.set_xlabel(f"manipulability: product of the singular values of {rows} (log-spaced bins)")
    axes.set_ylabel("samples per bin")
    axes.set_title(f"{result.robot}: manipulability of N = {result.sampling.samples:,} samples\n"
                   f"{counts[0]:,} below {edges[0]:.0e}, {counts[-1]:,} above {edges[-1]:.0e} "
                   "(not drawn)",
                   parse_math=False)
    axes.grid(True, alpha=0.3)
    return figure


def _png(figure: plt.Figure) -> bytes:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=FIGURE_DPI)
    plt.close(figure)
    return buffer.getvalue()
