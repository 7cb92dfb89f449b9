"""What `derive workspace` prints and draws (issue 28, item 8): a planar arm's map reports an
area in m^2, a spatial arm's a volume in m^3, coordinates rounded to what the voxel justifies;
every figure's titles, labels and tick labels lie inside the figure and no two tick labels of an
axis overlap (the manipulability histogram's title, the planar arm's 3-D view, a thin 3-D map's
z axis); a planar map is drawn face-on."""

from __future__ import annotations

import math
import re

import matplotlib
import numpy as np
import pytest

from derive.cli import main
from derive.model.robot import load_robot
from derive.output.render import import_generated
from derive.studies.workspace import Sampling, WorkspaceMap, summary_lines, workspace_map
from derive.studies.workspace_plots import plot_histogram, plot_slice, plot_voxels
from derive.studies.workspace_records import coordinate, decimals, measure
from tests.conftest import committed_module

THIN = """
name = "thin"
title = "planar 2R on a short prismatic joint: a thin slab"
convention = "standard"
angle_unit = "deg"
length_unit = "m"

[[joints]]
name = "theta1"
type = "revolute"
d = 0
a = 1.0
alpha = 0

[[joints]]
name = "theta2"
type = "revolute"
d = 0
a = 0.6
alpha = 0

[[joints]]
name = "d3"
type = "prismatic"
theta = 0
a = 0
alpha = 0
limits = [0, 0.15]
"""
LONG_DECIMALS = re.compile(r"\d\.\d{4,}")  # 0.8799999999999999, 1.9999921463124548


@pytest.fixture(scope="module")
def planar():
    return workspace_map(load_robot("planar_2r"), 20_000, voxel=0.1,
                         module=committed_module("planar_2r"), scheduler="synchronous")


@pytest.fixture(scope="module")
def puma():
    return workspace_map(load_robot("puma560"), 20_000, module=committed_module("puma560"),
                         scheduler="synchronous")


@pytest.fixture(scope="module")
def thin(tmp_path_factory):
    path = tmp_path_factory.mktemp("robots") / "thin.toml"
    path.write_text(THIN)
    robot = load_robot(path)
    return workspace_map(robot, 20_000, module=import_generated(robot), scheduler="synchronous")


def test_a_planar_arm_reports_an_area_in_square_metres_and_rounded_numbers(tmp_path, capsys):
    assert main(["workspace", "planar_2r", "--samples", "2e4", "--voxel", "0.1",
                 "--out", str(tmp_path), "-q"]) == 0
    printed = capsys.readouterr().out
    summary = printed.split("\nwrote ")[0]
    assert "m^3" not in summary and "volume" not in summary
    assert not LONG_DECIMALS.search(summary), summary
    grid, box, area = summary.splitlines()
    assert grid == ("planar_2r: 20,000 samples, voxel 0.1 m, grid 40 x 40 x 1 voxels "
                    "from corner (-2.00, -2.00, 0.00) m")
    numbers = re.fullmatch(r"bounding box x \[(\S+), (\S+)\], y \[(\S+), (\S+)\], z \[0\.00, 0\.00\] m "
                           r"\(size (\S+) x (\S+) x 0\.00 m\)", box)
    assert numbers, box
    assert all(re.fullmatch(r"-?\d\.\d\d", text) for text in numbers.groups())  # 2 decimals for s = 0.1 m
    with np.load(tmp_path / "planar_2r" / "workspace.npz") as maps:
        hit, low, high = np.count_nonzero(maps["counts"]), *maps["bounding_box"]
        stored_area = float(maps["area"])
    expected = [low[0], high[0], low[1], high[1], high[0] - low[0], high[1] - low[1]]
    np.testing.assert_allclose([float(text) for text in numbers.groups()], expected, atol=0.005)
    assert area == (f"planar map (every position at z = 0.00 m): area of hit voxels {hit * 0.01:.3g} m^2 "
                    f"({hit:,} voxels of 0.1 m)")
    assert stored_area == pytest.approx(hit * 0.01, rel=1e-12)
    # The planar 2R of unit links reaches the disc of radius 2 (π · 2² = 12.6 m²), give or take
    # the voxels within √2 s of its circle.
    assert abs(hit * 0.01 - 4 * math.pi) < math.sqrt(2) * 0.1 * 2 * math.pi * 2


def test_a_spatial_arm_reports_a_volume_to_the_voxels_decimals(puma):
    grid, box, volume = summary_lines(puma)
    assert puma.voxel == 0.044 and puma.flat_axes == () and math.isnan(puma.area)
    assert "(-0.880, -0.880, -0.088) m" in grid  # was [-0.8799999999999999, -0.8799999999999999, -0.088]
    assert not LONG_DECIMALS.search(grid + box)
    assert all(len(text.split(".")[1]) == 3 for text in re.findall(r"-?\d+\.\d+", box))
    hit = np.count_nonzero(puma.counts)
    assert volume == f"volume of hit voxels {hit * 0.044**3:.3g} m^3 ({hit:,} voxels of 0.044 m)"


def test_rounding_follows_the_voxel():
    assert [decimals(s) for s in (0.1, 0.044, 0.04, 1.0, 2.5, 44.0, 1e-3)] == [2, 3, 3, 1, 1, 0, 4]
    assert coordinate(-0.8799999999999999, 0.044) == "-0.880"
    assert coordinate(-1e-17, 0.1) == "0.00" and coordinate(-0.004, 0.1) == "0.00"
    assert coordinate(1.9999921463124548, 0.1) == "2.00" and coordinate(-317.4, 44.0) == "-317"


def test_measure_has_the_digits_the_voxels_across_justify(planar):
    across = 4.0 / planar.voxel  # 40 voxels across: 3 significant digits
    assert across == pytest.approx(40, abs=0.01)
    assert measure(planar, 13.24) == "13.2" and measure(planar, 0.012345) == "0.0123"
    assert measure(planar, 1324.0) == "1324"  # no exponent: 1.32e+03 is not a number to read


def test_a_planar_map_is_found_when_rounding_noise_crosses_a_layer():
    """An arm in the xz plane whose y is ±1e-17 of rounding: two layers of the grid, one plane."""
    counts = np.zeros((3, 2, 4), dtype=np.int64)
    counts[0, 0, 0] = counts[0, 1, 0] = counts[2, 1, 3] = counts[1, 0, 2] = 5
    sampling = Sampling(samples=int(counts.sum()), seed=0, block=100, voxel=0.5,
                        low=np.zeros(2), high=np.ones(2))
    nan = np.full(counts.shape, np.nan)
    result = WorkspaceMap(robot="xz", length_unit="m", sampling=sampling, origin=np.array([0.0, -0.5, 0.0]),
                          counts=counts, reachability_index=np.zeros(counts.shape), manipulability_mean=nan,
                          manipulability_min=nan, manipulability_max=nan,
                          bounding_box=np.array([[0.1, -1e-17, 0.1], [1.4, 1e-17, 1.9]]),
                          histogram=np.zeros(3, dtype=np.int64))
    assert result.flat_axes == (1,)
    assert result.area == 3 * 0.25  # voxels (0, ·, 0), (2, ·, 3), (1, ·, 2) of the plane
    assert summary_lines(result)[-1] == ("planar map (every position at y = 0.00 m): area of hit voxels "
                                         "0.75 m^2 (3 voxels of 0.5 m)")


def text_problems(figure: matplotlib.figure.Figure) -> list[str]:
    """Titles, axis labels and drawn tick labels outside the figure, and tick labels of one axis
    that overlap, after a draw (with the figure's layout engine)."""
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()
    inside = figure.bbox.padded(1.0)  # one pixel of rounding
    problems = []

    def check(text, what: str) -> None:
        if text.get_visible() and text.get_text():
            extent = text.get_window_extent(renderer)
            if not (inside.x0 <= extent.x0 and extent.x1 <= inside.x1 and inside.y0 <= extent.y0
                    and extent.y1 <= inside.y1):
                problems.append(f"{what} {text.get_text()!r} at {extent.bounds} outside {figure.bbox.bounds}")

    for axes in figure.axes:
        check(axes.title, "title")
        for axis in axes._axis_map.values():
            check(axis.label, "label")
            low, high = sorted(axis.get_view_interval())
            labels = [label for tick in axis.get_major_ticks() if low - 1e-9 <= tick.get_loc() <= high + 1e-9
                      for label in (tick.label1, tick.label2) if label.get_visible() and label.get_text()]
            for label in labels:
                check(label, "tick label")
            extents = [label.get_window_extent(renderer) for label in labels]
            problems += [f"tick labels {labels[i].get_text()!r} and {labels[j].get_text()!r} overlap"
                         for i in range(len(extents)) for j in range(i + 1, len(extents))
                         if extents[i].overlaps(extents[j])]
    return problems


@pytest.mark.parametrize("name", ["planar", "puma", "thin"])
@pytest.mark.parametrize("plot", [plot_histogram, plot_voxels, lambda result: plot_slice(result, 2),
                                  lambda result: plot_slice(result, 1)],
                         ids=["histogram", "3d", "slice_xy", "slice_xz"])
def test_every_text_of_every_figure_fits_and_no_tick_labels_collide(request, name, plot):
    figure = plot(request.getfixturevalue(name))
    try:
        assert text_problems(figure) == []
    finally:
        matplotlib.pyplot.close(figure)


def test_the_histogram_title_names_the_samples_and_fits(planar):
    figure = plot_histogram(planar)
    try:
        title = figure.axes[0].get_title()
        assert "N = 20,000 samples" in title and "below 1e-12" in title
        figure.canvas.draw()
        extent = figure.axes[0].title.get_window_extent(figure.canvas.get_renderer())
        assert figure.bbox.x0 <= extent.x0 and extent.x1 <= figure.bbox.x1 and extent.y1 <= figure.bbox.y1
    finally:
        matplotlib.pyplot.close(figure)


def test_a_planar_map_is_drawn_face_on_with_its_area(planar, puma):
    figure = plot_voxels(planar)
    try:
        # The map and its colour bar, no 3-D axes.
        assert [axes.name for axes in figure.axes] == ["rectilinear", "rectilinear"]
        title = figure.axes[0].get_title()
        assert "every position at z = 0.00 m" in title and f"area ≈ {planar.area:.3g} m²" in title
        assert (figure.axes[0].get_xlabel(), figure.axes[0].get_ylabel()) == ("x [m]", "y [m]")
    finally:
        matplotlib.pyplot.close(figure)
    figure = plot_voxels(puma)
    try:
        assert figure.axes[0].name == "3d" and "volume of hit voxels ≈" in figure.axes[0].get_title()
    finally:
        matplotlib.pyplot.close(figure)
