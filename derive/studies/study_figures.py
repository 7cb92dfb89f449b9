"""The seed study's figures and animation: twists, torques, joint profiles, the tool's path
in its plane, and the arm moving through the sweep (a GIF in real time)."""

from __future__ import annotations

import io
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import sympy as sp  # noqa: E402
from PIL import Image  # noqa: E402  (matplotlib's own dependency)

from derive.model.robot import Convention, JointType, Robot  # noqa: E402
from derive.studies.study_sweep import SEED_STEP, Torques, Twists  # noqa: E402
from derive.studies.trajectory import JointSweep, trapveltraj  # noqa: E402
from derive.symbolic.kinematics import placement_matrix  # noqa: E402

FIGURE_DPI = 110
ANIMATION_DPI = 75  # the GIF: 7.2 x 6.4 in, 540 x 480 pixels


def link_points(robot: Robot, frames: np.ndarray) -> np.ndarray:
    """Polyline through the arm as it looks: along d, then along a, row by row (a robot of
    the joint form: from frame origin to frame origin, the elbow point doubling the first).

    Args:
        frames: (..., N + 1, 4, 4): the base frame H_0^0, then H_0^1 … H_0^N without the tool.

    Returns:
        (..., 2N + 1, 3) points in the base frame: o_0, then per row the elbow point and o_i.
    """
    values = {parameter.symbol: parameter.value for parameter in robot.parameters}
    points = [frames[..., 0, :3, 3]]
    for index, joint in enumerate(robot.joints, start=1):
        if not robot.convention.is_dh:  # the joint form: straight from origin to origin
            points += [frames[..., index - 1, :3, 3], frames[..., index, :3, 3]]
            continue
        a = float(sp.sympify(joint.a).xreplace(values))
        if robot.convention is Convention.STANDARD:  # Tz(d) then Tx(a): o_i - a x_i
            elbow = frames[..., index, :3, 3] - a * frames[..., index, :3, 0]
        else:  # Tx(a_{i-1}) then Tz(d_i): o_{i-1} + a x_{i-1}
            elbow = frames[..., index - 1, :3, 3] + a * frames[..., index - 1, :3, 0]
        points += [elbow, frames[..., index, :3, 3]]
    return np.stack(points, axis=-2)


def chain_frames(robot: Robot, module: ModuleType, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(frames, tool_points): H_0^0 … H_0^N without the tool (..., N + 1, 4, 4), tool point (..., 3)."""
    values = {parameter.symbol: parameter.value for parameter in robot.parameters}

    def numeric(matrix: sp.Matrix) -> np.ndarray:
        return np.array(matrix.xreplace(values).evalf(), dtype=float)

    transforms = module.transforms(q)
    tool_points = transforms[..., -1, :3, 3]
    untooled = transforms.copy()
    untooled[..., -1, :, :] = transforms[..., -1, :, :] @ np.linalg.inv(numeric(placement_matrix(robot.tool)))
    base = np.broadcast_to(numeric(placement_matrix(robot.base)), transforms.shape[:-3] + (1, 4, 4))
    return np.concatenate([base, untooled], axis=-3), tool_points


# -- figures -----------------------------------------------------------------------------


def plot_twists(robot: Robot, twists: Twists, path: Path) -> Path:
    """Linear and angular velocity of the tool over t (the seed's Figure 10, done right)."""
    figure, (linear, angular) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    _twist_axes(linear, angular, twists, f"{robot.length_unit}/s", "rad/s")
    linear.set_title(f"{robot.title}: tool twist ξ = J(q) q̇ over the sweep", parse_math=False)
    angular.set_xlabel("t [s]")
    return _save(figure, path)


def plot_torques(robot: Robot, torques: Torques, path: Path) -> Path:
    """Joint torques over t, one subplot per joint (N·m for revolute joints, N for prismatic)."""
    joints = robot.moving_joints
    figure, axes = plt.subplots(len(joints), 1, figsize=(8, 1.0 + 1.25 * len(joints)), sharex=True,
                                squeeze=False)
    for column, (joint, axis) in enumerate(zip(joints, axes[:, 0], strict=True)):
        unit = "τ [N·m]" if joint.type is JointType.REVOLUTE else "f [N]"
        axis.plot(torques.t, torques.tau[:, column], color=f"C{column}")
        axis.set_ylabel(unit)
        # The joint's name inside the axes: long URDF names would overrun a y label.
        axis.text(0.01, 0.92, joint.name, transform=axis.transAxes, va="top", fontsize=9,
                  parse_math=False, bbox={"facecolor": "white", "alpha": 0.8, "linewidth": 0})
        axis.grid(True, alpha=0.3)
    title = f"{robot.title}: joint torques τ = inverse_dynamics(q, q̇, q̈) over the sweep"
    if robot.illustrative:  # the file's [dynamics] illustrative = true
        title += "\nillustrative masses and inertias (the robot file's), not the robot's"
    axes[0, 0].set_title(title, parse_math=False)
    axes[-1, 0].set_xlabel("t [s]")
    figure.align_ylabels()
    return _save(figure, path)


COMPONENT_STYLES = ("-", "--", ":")  # x, y, z: lines on top of each other stay distinguishable


def _twist_axes(
    linear: plt.Axes, angular: plt.Axes, twists: Twists, linear_unit: str, angular_unit: str,
) -> None:
    """v (linear) and ω (angular) components, one line style each, a component that is zero
    over the whole sweep named "≡ 0" in the legend, the legends beside the data."""
    scale = max(float(np.abs(twists.xi).max()), 1e-300)
    for column, axis in enumerate("xyz"):
        for axes, offset, symbol in ((linear, 0, "v"), (angular, 3, "ω")):
            values = twists.xi[:, offset + column]
            zero = bool(np.all(np.abs(values) <= 1e-12 * scale))
            axes.plot(twists.t, values, COMPONENT_STYLES[column], color=f"C{column}",
                      linewidth=2.2 if zero else 1.6, label=f"{symbol}{axis} ≡ 0" if zero else f"{symbol}{axis}")
    linear.set_ylabel(f"linear velocity [{linear_unit}]")
    angular.set_ylabel(f"angular velocity [{angular_unit}]")
    for axes in (linear, angular):
        axes.grid(True, alpha=0.3)
        axes.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", handlelength=2.5)


def plot_seed_comparison(robot: Robot, seed: Twists, correct: Twists, path: Path) -> Path:
    """The report's Figure 10 as it computed it, beside the correct twists."""
    figure, axes = plt.subplots(2, 2, figsize=(13, 6.5), sharex=True)
    unit = robot.length_unit
    _twist_axes(axes[0, 0], axes[1, 0], seed, f"{unit} per segment", "rad per segment")
    _twist_axes(axes[0, 1], axes[1, 1], correct, f"{unit}/s", "rad/s")
    axes[0, 0].set_title("seed's computation: trapveltraj(W, 102), J at θ = 0")
    axes[0, 1].set_title("correct: J(q(t)) q̇(t), analytic q̇")
    for column in (0, 1):
        axes[1, column].set_xlabel("t [s] (sweep time)")
    figure.suptitle(
        "Why the report's Figure 10 is off: its q̇ samples are ~1 per 1-s trapezoid segment "
        "(100 s for a 1 s sweep, so 100× too small, at a drifting phase)\n"
        "and its Jacobians were all taken with θ = 0 (the misspelled conifguration(2))",
        fontsize="medium",
    )
    return _save(figure, path)


def plot_joint_profiles(robot: Robot, sweep: JointSweep, path: Path) -> Path:
    """Positions and velocities from ``trapveltraj(W, 501)``, W = the sweep's first two
    joints (those of them that move), on trapveltraj's 100 s time base."""
    moving = [column for column in range(min(2, sweep.q.shape[1])) if np.ptp(sweep.q[:, column]) > 0]
    q, qd, _, t = trapveltraj(sweep.q[:, moving].T, 501)
    joints = [robot.moving_joints[column] for column in moving]
    names = [joint.name for joint in joints]
    units = ["rad" if joint.type is JointType.REVOLUTE else robot.length_unit for joint in joints]
    figure, (positions, velocities) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    for row, (name, unit) in enumerate(zip(names, units, strict=True)):
        positions.plot(t, q[row], label=f"{name} [{unit}]")
        velocities.plot(t, qd[row], label=f"{name} [{unit}/s]")
    positions.set_title("Joint positions, trapveltraj(W, 501): the sweep's 101 samples of the "
                        "moving joints as waypoints")
    positions.set_ylabel("position [rad]" if set(units) == {"rad"} else "position")
    velocities.set_title("Joint velocities (rest-to-rest trapezoids: zero at every waypoint)")
    velocities.set_ylabel("velocity [rad/s]" if set(units) == {"rad"} else "velocity")
    velocities.set_xlabel("t [s] on trapveltraj's time base: 1 s per segment, so 100 s for "
                          "the 1 s sweep (its time × 100)")
    for axes in (positions, velocities):
        axes.grid(True, alpha=0.3)
        axes.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return _save(figure, path)


@dataclass(frozen=True)
class PathPlane:
    """The plane a path lies in: ``axes`` (2, 3) orthonormal in-plane directions (base frame),
    their ``names``, and ``where``, the plane in words (``"z = 105 mm"``)."""

    axes: np.ndarray
    names: tuple[str, str]
    where: str


def path_plane(points: np.ndarray, unit: str) -> PathPlane | None:
    """The plane the (N, 3) ``points`` lie in, or None when they do not (or lie on a line).

    A plane normal to a base axis is drawn on the other two axes (x-y for z = constant);
    any other plane on its principal directions u, v.
    """
    centre = points.mean(axis=0)
    _, singular, directions = np.linalg.svd(points - centre, full_matrices=False)
    size = max(float(singular[0]), 1e-300)
    if singular[2] > 1e-9 * size or singular[1] <= 1e-9 * size:
        return None
    normal = directions[2]
    for axis, name in enumerate("xyz"):
        if abs(abs(normal[axis]) - 1.0) < 1e-9:
            others = [index for index in range(3) if index != axis]
            return PathPlane(axes=np.eye(3)[others], names=("xyz"[others[0]], "xyz"[others[1]]),
                             where=f"{name} = {centre[axis] + 0.0:.4g} {unit}")
    normal_text = ", ".join(f"{value + 0.0:.3g}" for value in normal)
    return PathPlane(axes=directions[:2], names=("u", "v"),
                     where=f"through ({', '.join(f'{value:.4g}' for value in centre)}) {unit}, "
                     f"normal ({normal_text})")


def plot_endpoint_path(robot: Robot, module: ModuleType, sweep: JointSweep, path: Path) -> Path:
    """The tool point's path over the sweep (the seed's Figure 8): drawn in its plane when it
    is planar (e.g. x-y at the SCARA's constant height), in 3-D otherwise."""
    points = module.forward(sweep.q)[:, :3, 3]
    unit = robot.length_unit
    step = SEED_STEP - 1
    marks = ((0, "tab:green", "t = 0 s"), (step, "tab:red", f"step {SEED_STEP} (t = {sweep.t[step]:.2f} s)"))
    plane = path_plane(points, unit)
    title = f"{robot.title}: tool point path over the sweep"
    if plane is None:
        figure = plt.figure(figsize=(8, 6))
        axes = figure.add_subplot(projection="3d")
        drawn, names = points, ("x", "y")
        axes.set_zlabel(f"z [{unit}]")
        spans = np.ptp(points, axis=0)
        axes.set_box_aspect((spans[0], spans[1], max(spans[2], 0.2 * spans[:2].max())))
        axes.view_init(elev=25, azim=-60)  # the animation's view, so z is not foreshortened
    else:
        figure, axes = plt.subplots(figsize=(8, 6))
        drawn, names = points @ plane.axes.T, plane.names
        axes.set_aspect("equal", adjustable="datalim")
        axes.grid(True, alpha=0.3)
        title += f",\nin its plane {plane.where}"
    axes.plot(*drawn.T, ":", linewidth=2.5, label="tool point")
    for index, color, label in marks:
        axes.scatter(*drawn[index], color=color, zorder=3, label=label)
    axes.set_xlabel(f"{names[0]} [{unit}]")
    axes.set_ylabel(f"{names[1]} [{unit}]")
    axes.set_title(title, parse_math=False, fontsize="medium")
    axes.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="small")
    return _save(figure, path)


MIN_FRAME_SECONDS = 0.02  # GIF delays are in 10 ms units, and viewers slow down 10 ms ones


def animation_frames(t: np.ndarray) -> tuple[np.ndarray, float]:
    """The sample indices an animation in real time shows, and its seconds per frame.

    Every ``stride``-th sample (and the last), ``stride`` the fewest samples spanning at
    least :data:`MIN_FRAME_SECONDS`, so the 1 s sweep sampled every 10 ms plays in 1 s.
    """
    step = float(np.median(np.diff(t))) if t.size > 1 else MIN_FRAME_SECONDS
    stride = max(1, int(np.ceil(MIN_FRAME_SECONDS / step - 1e-9)))
    indices = np.arange(0, t.size, stride)
    if indices[-1] != t.size - 1:
        indices = np.append(indices, t.size - 1)
    return indices, stride * step


def animate(
    robot: Robot, module: ModuleType, sweep: JointSweep, path: Path,
    progress: Callable[[str], None] | None = None,
) -> Path:
    """GIF of the arm through the sweep in real time, fixed axes (the seed's Figure 7).

    Shows the samples :func:`animation_frames` picks (every second one of the seed's sweep,
    20 ms apart); the tool point's trace runs through every sample.
    """
    frames, tool_points = chain_frames(robot, module, sweep.q)
    polylines = np.concatenate([link_points(robot, frames), tool_points[:, None, :]], axis=1)
    base = frames[0, 0, :3, 3]
    reach = 1.05 * max(float(np.linalg.norm(polylines[..., :2] - base[:2], axis=-1).max()), 1e-9)
    z_low = min(float(base[2]), float(polylines[..., 2].min()))
    z_high = max(float(polylines[..., 2].max()), z_low + 0.25 * reach) + 0.1 * reach
    figure = plt.figure(figsize=(7.2, 6.4))
    axes = figure.add_subplot(projection="3d")
    axes.set_xlim(base[0] - reach, base[0] + reach)
    axes.set_ylim(base[1] - reach, base[1] + reach)
    axes.set_zlim(z_low, z_high)
    axes.set_box_aspect((1, 1, max(0.5, (z_high - z_low) / (2 * reach))), zoom=1.05)
    axes.view_init(elev=25, azim=-60)
    figure.subplots_adjust(left=0.02, right=0.92, bottom=0.06, top=0.93)
    axes.scatter(*base, marker="s", s=80, color="0.3", label="base")
    unit = robot.length_unit
    axes.set_xlabel(f"x [{unit}]")
    axes.set_ylabel(f"y [{unit}]")
    axes.set_zlabel(f"z [{unit}]")
    (arm,) = axes.plot([], [], [], "-o", color="tab:blue", linewidth=5, markersize=5, label="links (along d, then a)")
    (trace,) = axes.plot([], [], [], ":", color="tab:orange", linewidth=2, label="tool point path")
    axes.legend(loc="upper left", fontsize="small")
    title = axes.set_title("", parse_math=False)  # robot titles are text, not mathtext
    indices, seconds = animation_frames(sweep.t)
    count = indices.size

    def draw(frame: int) -> tuple:
        index = indices[frame]
        arm.set_data_3d(*polylines[index].T)
        trace.set_data_3d(*tool_points[: index + 1].T)
        title.set_text(f"{robot.title}   t = {sweep.t[index]:.2f} s (real time)")
        if progress is not None and (frame % 10 == 0 or frame == count - 1):
            progress(f"{robot.name}: animation.gif, frame {frame + 1}/{count}")
        return arm, trace, title

    # Each frame drawn once, by savefig, and kept as matplotlib's PillowWriter keeps it (which
    # also draws every frame a second time, for an animation nobody sees): opaque frames as
    # RGB, which GIF's palette quantises with more colours than RGBA.
    size = tuple(int(inches * ANIMATION_DPI) for inches in figure.get_size_inches())
    images = []
    for frame in range(count):
        draw(frame)
        pixels = io.BytesIO()
        figure.savefig(pixels, format="rgba", dpi=ANIMATION_DPI)
        image = Image.frombuffer("RGBA", size, pixels.getbuffer(), "raw", "RGBA", 0, 1)
        images.append(image.convert("RGB") if image.getextrema()[3][0] == 255 else image)
    plt.close(figure)
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:],
                   duration=round(1000 * seconds), loop=0)
    return path


def _save(figure: plt.Figure, path: Path) -> Path:
    figure.tight_layout()
    figure.savefig(path, dpi=FIGURE_DPI)
    plt.close(figure)
    return path
