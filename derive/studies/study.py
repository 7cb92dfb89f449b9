"""The seed study: joint sweep, step-15 matrices, trapezoidal profiles, twists, torques, plots,
animation.

Reproduces sections VI-1 and VI-2 of the seed report for any robot, driven by the robot's
generated NumPy module (rendered in memory, exactly what ``derive generate`` writes). The
twists are computed correctly, ξ(t) = J(q(t)) q̇(t) with q̇ the analytic derivative of the
sweep; ``reproduce_seed=True`` also computes the report's own numbers (``trapveltraj`` with
N = 102 and Jacobians taken at θ = 0, see ``seed_twists``) to show how far its Figure 10 is off.
For a robot with inertial data it also gives the joint torques along the sweep,
τ(t) = inverse_dynamics(q(t), q̇(t), q̈(t)) with the analytic q̇ and q̈.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import re
import tempfile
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

from derive.symbolic.kinematics import placement_matrix  # noqa: E402
from derive.output.render import (  # noqa: E402
    UsageError,
    check_destination,
    import_generated,
    output_folder,
    output_lock,
    write_tree,
)
from derive.model.robot import (  # noqa: E402
    AngleUnit,
    Convention,
    FileKindError,
    JointType,
    Robot,
    describe_robot,
    load_robot,
    read_regular_file,
)
from derive.studies.trajectory import JointSweep, seed_sweep, trapveltraj  # noqa: E402

SEED_STEP = 15  # the report's `step = 15` (MATLAB, 1-based): t = 0.14 s
TWIST_HEADER = ("t", "vx", "vy", "vz", "wx", "wy", "wz")
FIGURE_DPI = 110
ANIMATION_DPI = 75  # the GIF: 7.2 x 6.4 in, 540 x 480 pixels
STUDY_MANIFEST = "STUDY.json"
MAX_STUDY_MANIFEST_BYTES = 1 << 20
STUDY_FILE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*\Z")  # plain names in the folder


@dataclass(frozen=True)
class Twists:
    """Tool twists over a sweep: ``t`` (N,) in s, ``xi`` (N, 6) = [v (length unit/s); ω (rad/s)]."""

    t: np.ndarray
    xi: np.ndarray


@dataclass(frozen=True)
class Torques:
    """Joint torques over a sweep: ``t`` (N,) in s, ``tau`` (N, DOF), N·m (revolute) or N."""

    t: np.ndarray
    tau: np.ndarray


def run_study(
    robot_name: str | Robot = "denso_hsr",
    out_dir: str | Path | None = None,
    *,
    reproduce_seed: bool = False,
    report: Callable[[str], None] = print,
    progress: Callable[[str], None] | None = None,
    warn: Callable[[str], None] | None = None,
) -> list[Path]:
    """Run the seed study for a robot and write its figures, CSV files and animation.

    A robot with inertial data also gets ``torques.csv`` and ``torques.png``. The output
    folder is the study's own, as ``derive generate``'s is: it must be new, empty or an
    earlier study's (its ``STUDY.json`` lists the files the study wrote); everything is
    produced first and the folder replaced in one atomic swap, files of an earlier run that
    this one does not produce are removed, and files of the user's are kept (and refused
    where the study writes).

    Args:
        robot_name: built-in robot name, robot-file or URDF path, or a loaded Robot.
        out_dir: output folder (default ``out/<robot>/``).
        reproduce_seed: also write the report's own (mistaken) twists, ``twists_seed.*``.
        report: receives every line of the printed summary.
        progress: receives one line per stage (deriving, each figure, animation frames).
        warn: receives warnings, e.g. a sweep outside the joint limits (default: ``report``).

    Returns:
        The written files (under ``out_dir`` as given), in the order they were produced.

    Raises:
        UsageError: the folder is not empty and not a study's, or a user's file is in the way.
    """
    robot = robot_name if isinstance(robot_name, Robot) else load_robot(robot_name)
    shown = Path(out_dir) if out_dir is not None else Path("out") / robot.name
    out = output_folder(shown)
    names = study_files(robot, reproduce_seed)
    previous = read_study_manifest(out, shown)
    check_destination(out, shown, names, owned=previous)
    say = progress or (lambda line: None)
    say(f"{robot.name}: deriving and rendering the NumPy module")
    module = import_generated(robot, "numpy")
    sweep = seed_sweep(robot.dof)
    report(describe_robot(robot))
    report("")
    for line in step15_report(robot, module, sweep):
        report(line)
    for line in limit_warnings(robot, sweep):
        (warn or report)(line)
    with tempfile.TemporaryDirectory(prefix="derive-study-") as scratch:
        folder = Path(scratch)
        twists = sweep_twists(module, sweep)
        write_twists_csv(twists, folder / "twists.csv")
        say(f"{robot.name}: plotting twists.png")
        plot_twists(robot, twists, folder / "twists.png")
        if robot.has_dynamics:
            torques = sweep_torques(module, sweep)
            write_torques_csv(module.JOINT_NAMES, torques, folder / "torques.csv")
            say(f"{robot.name}: plotting torques.png")
            plot_torques(robot, torques, folder / "torques.png")
        say(f"{robot.name}: plotting joint_profiles.png and endpoint_path.png")
        plot_joint_profiles(robot, sweep, folder / "joint_profiles.png")
        plot_endpoint_path(robot, module, sweep, folder / "endpoint_path.png")
        if reproduce_seed:
            seed = seed_twists(module, sweep)
            write_twists_csv(seed, folder / "twists_seed.csv")
            plot_seed_comparison(robot, seed, twists, folder / "twists_seed.png")
        animate(robot, module, sweep, folder / "animation.gif", say)
        contents = {name: (folder / name).read_bytes() for name in names}
    contents[STUDY_MANIFEST] = study_manifest(robot, contents)
    out.parent.mkdir(parents=True, exist_ok=True)
    with output_lock(out, shown, report=report):
        previous = read_study_manifest(out, shown)
        stale = [name for name in previous if name not in contents]
        write_tree(contents, out, shown, owned={STUDY_MANIFEST, *previous}, removed=stale)
    written = [shown / name for name in names]
    report("")
    report(f"wrote {len(written)} files into {shown}" + (
        f" (removed {', '.join(sorted(stale))}, which this run does not produce)" if stale else "")
        + ":")
    for path in written:
        report(f"  {path}")
    return written


# -- the study's folder -------------------------------------------------------------------


def study_files(robot: Robot, reproduce_seed: bool) -> list[str]:
    """The names of the files the study writes for ``robot``, in the order they are produced."""
    names = ["twists.csv", "twists.png"]
    if robot.has_dynamics:
        names += ["torques.csv", "torques.png"]
    names += ["joint_profiles.png", "endpoint_path.png"]
    if reproduce_seed:
        names += ["twists_seed.csv", "twists_seed.png"]
    return [*names, "animation.gif"]


def study_manifest(robot: Robot, contents: dict[str, bytes]) -> str:
    """``STUDY.json``: the robot (name, source, sha256) and the sha256 of every file written."""
    document = {"study": {"robot": robot.name, "source": robot.source.path,
                          "sha256": robot.source.sha256,
                          "files": {name: hashlib.sha256(data).hexdigest()
                                    for name, data in sorted(contents.items())}}}
    return json.dumps(document, indent=2, sort_keys=True, ensure_ascii=True) + "\n"


def read_study_manifest(out: Path, shown: Path) -> dict[str, str]:
    """File name → sha256 of the study files in ``out``; empty for a new or empty folder.

    Raises:
        UsageError: ``out`` is not empty and has no regular ``STUDY.json`` of the shape
            :func:`study_manifest` writes: it is not a study's folder.
    """
    if not out.is_dir() or not any(out.iterdir()):
        return {}
    try:
        data = read_regular_file(out / STUDY_MANIFEST, MAX_STUDY_MANIFEST_BYTES, follow_symlinks=False)
        if len(data) > MAX_STUDY_MANIFEST_BYTES:
            raise ValueError(f"larger than {MAX_STUDY_MANIFEST_BYTES} bytes")
        document = json.loads(data)
        study = document["study"] if isinstance(document, dict) and set(document) == {"study"} else None
        files = study.get("files") if isinstance(study, dict) else None
        if not isinstance(files, dict) or not all(
                isinstance(name, str) and STUDY_FILE_NAME.match(name) and isinstance(digest, str)
                for name, digest in files.items()):
            raise ValueError("expected {\"study\": {..., \"files\": {name: sha256}}} with plain file names")
        return files
    except FileNotFoundError:
        earlier = _study_written_before_manifests(out)
        if earlier is not None:
            return earlier
        reason = f"it has no {STUDY_MANIFEST}"
    except (OSError, FileKindError) as error:
        reason = f"its {STUDY_MANIFEST} cannot be read ({getattr(error, 'strerror', None) or error})"
    except (ValueError, RecursionError) as error:
        reason = f"its {STUDY_MANIFEST} is not derive's: {str(error)[:80]}"
    raise UsageError(f"{shown}: not a derive study folder ({reason}); nothing was changed. "
                     "Choose an empty or new folder")


STUDY_FILE_NAMES = frozenset(
    "twists.csv twists.png torques.csv torques.png joint_profiles.png endpoint_path.png "
    "twists_seed.csv twists_seed.png animation.gif".split())


def _study_written_before_manifests(out: Path) -> dict[str, str] | None:
    """A folder of an earlier derive's study (before ``STUDY.json``): regular files, each
    with a name the study writes, and ``twists.csv`` among them; None for anything else."""
    entries = list(out.iterdir())
    names = {entry.name for entry in entries}
    if ("twists.csv" in names and names <= STUDY_FILE_NAMES
            and all(entry.is_file() and not entry.is_symlink() for entry in entries)):
        return dict.fromkeys(sorted(names), "")
    return None


def limit_warnings(robot: Robot, sweep: JointSweep) -> list[str]:
    """One line per moving joint whose sweep values leave the file's joint limits.

    The study drives the sweep as the report did, without clipping, so a robot whose limits
    exclude the sweep (or its resting value 0) is warned about, not silently driven outside.
    """
    lines = []
    for column, joint in enumerate(robot.moving_joints):
        if joint.limits is None:
            continue
        low, high = joint.limits
        values = sweep.q[:, column]
        if values.min() >= low and values.max() <= high:
            continue
        unit, scale = robot.length_unit, 1.0
        if joint.type is JointType.REVOLUTE:
            unit = robot.angle_unit.value
            scale = 180 / np.pi if robot.angle_unit is AngleUnit.DEG else 1.0
        span = (f"holds {values[0] * scale + 0.0:.4g}" if np.ptp(values) == 0 else
                f"runs over [{values.min() * scale:.4g}, {values.max() * scale:.4g}]")
        lines.append(f"the sweep leaves the limits of joint {joint.index} ({joint.name}): it {span} "
                     f"{unit}, the limits are [{low * scale:.4g}, {high * scale:.4g}] {unit}; the "
                     "study drives the sweep as given, outside the limits")
    return lines


# -- numbers -----------------------------------------------------------------------------


def step15_configurations(sweep: JointSweep) -> dict[str, np.ndarray]:
    """q at the seed's step 15: as printed (joint 2 left at 0 by the report's typo) and intended."""
    intended = sweep.q[SEED_STEP - 1].copy()
    printed = intended.copy()
    if printed.size > 1:
        printed[1] = 0.0
    return {"as printed in the seed (joint 2 stayed 0)": printed, "intended": intended}


def step15_report(robot: Robot, module: ModuleType, sweep: JointSweep) -> list[str]:
    """Lines printing H_0^i and J at step 15, both configurations, J also in [ω; v] order."""
    lines = []
    with np.printoptions(precision=4, suppress=True, linewidth=120):
        for label, q in step15_configurations(sweep).items():
            values = ", ".join(f"{name} = {value:.10g}" for name, value in zip(module.JOINT_NAMES, q, strict=True))
            lines += [f"Step {SEED_STEP} (t = {sweep.t[SEED_STEP - 1]:.2f} s), {label}: {values}", ""]
            for index, frame in enumerate(module.transforms(q), start=1):
                lines += [f"H_0_{index} =", *str(frame).splitlines(), ""]
            jacobian = module.jacobian(q)
            toolbox = np.vstack([jacobian[3:], jacobian[:3]])
            ours, theirs = str(jacobian).splitlines(), str(toolbox).splitlines()
            width = max(len(line) for line in ours)
            lines.append(f"{'J, rows [v; w] (derive, the report)':<{width}}    "
                         "J, rows [w; v] (MATLAB geometricJacobian)")
            lines += [f"{a:<{width}}    {b}" for a, b in zip(ours, theirs, strict=True)]
            lines.append("")
    return lines


def sweep_twists(module: ModuleType, sweep: JointSweep) -> Twists:
    """ξ(t) = J(q(t)) q̇(t) at every sample, q̇ the analytic derivative of the sweep."""
    return Twists(t=sweep.t.copy(), xi=module.twist(sweep.q, sweep.qd))


def seed_twists(module: ModuleType, sweep: JointSweep) -> Twists:
    """The report's own twist loop, mistakes included.

    It takes q̇ from ``trapveltraj(W, 102)`` (W = the phi and theta rows of the sweep), whose
    samples are 100/101 s apart on a 100 s timeline (1 s per 0.01 s segment), so each is a
    velocity "per segment" at a drifting phase; and its Jacobians are taken with joint 2 at 0
    (the misspelled ``conifguration(2)``). Sample k of the sweep uses column k of that q̇.
    """
    moving = min(2, sweep.q.shape[1])
    _, qd, _, _ = trapveltraj(sweep.q[:, :moving].T, sweep.t.size + 1)
    rates = np.zeros_like(sweep.q)
    rates[:, :moving] = qd[:, : sweep.t.size].T
    q = sweep.q.copy()
    if q.shape[1] > 1:
        q[:, 1] = 0.0
    return Twists(t=sweep.t.copy(), xi=module.twist(q, rates))


def write_twists_csv(twists: Twists, path: Path) -> Path:
    """CSV with header ``t,vx,vy,vz,wx,wy,wz``: t in s, v in length unit/s, ω in rad/s."""
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(TWIST_HEADER)
        for t, xi in zip(twists.t, twists.xi, strict=True):
            writer.writerow([_csv_number(t, 10), *map(_csv_number, xi)])
    return path


def sweep_torques(module: ModuleType, sweep: JointSweep) -> Torques:
    """τ(t) = inverse_dynamics(q(t), q̇(t), q̈(t)) at every sample, q̇ and q̈ analytic (SI)."""
    return Torques(t=sweep.t.copy(), tau=module.inverse_dynamics(sweep.q, sweep.qd, sweep.qdd))


def write_torques_csv(joint_names: tuple[str, ...], torques: Torques, path: Path) -> Path:
    """CSV with header ``t,<joint names>``: t in s, τ in N·m (revolute) or N (prismatic)."""
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(("t", *joint_names))
        for t, tau in zip(torques.t, torques.tau, strict=True):
            writer.writerow([_csv_number(t, 10), *map(_csv_number, tau)])
    return path


def _csv_number(value: float, digits: int = 12) -> str:
    """``digits`` significant digits; ``0`` for a negative zero (adding 0.0 turns -0.0 into 0.0)."""
    return f"{float(value) + 0.0:.{digits}g}"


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
