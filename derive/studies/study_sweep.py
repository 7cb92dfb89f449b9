"""The seed study's numbers along the sweep: twists (correct and the report's own), joint
torques, the step-15 matrices, joint-limit warnings and the CSV files."""

from __future__ import annotations

import csv
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

from derive.model.robot import AngleUnit, JointType, Robot
from derive.studies.trajectory import JointSweep, trapveltraj

SEED_STEP = 15  # the report's `step = 15` (MATLAB, 1-based): t = 0.14 s
TWIST_HEADER = ("t", "vx", "vy", "vz", "wx", "wy", "wz")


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


def limit_warnings(robot: Robot, sweep: JointSweep, torques: Torques | None = None) -> list[str]:
    """One line per limit of the file that the sweep exceeds: position (``limits``),
    velocity (``velocity_limit``) and, given the sweep's ``torques``, effort (``effort_limit``).

    The study drives the sweep as the report did, without clipping or slowing it, so a robot
    whose limits exclude the sweep (or its resting value 0), its rates or its torques is
    warned about, not silently driven outside.
    """
    lines = []
    for column, joint in enumerate(robot.moving_joints):
        where = f"joint {joint.index} ({joint.name})"
        revolute = joint.type is JointType.REVOLUTE
        if joint.limits is not None:
            lines += _position_warning(robot, joint.limits, sweep.q[:, column], where, revolute)
        rate_unit = "rad/s" if revolute else f"{robot.length_unit}/s"
        if joint.velocity_limit is not None:
            lines += _rate_warning(f"the sweep's rate of {where}", sweep.qd[:, column],
                                   joint.velocity_limit, rate_unit, "velocity limit")
        if joint.effort_limit is not None and torques is not None:
            lines += _rate_warning(f"the sweep's {'torque' if revolute else 'force'} of {where}",
                                   torques.tau[:, column], joint.effort_limit,
                                   "N·m" if revolute else "N", "effort limit")
    return lines


def _position_warning(robot: Robot, limits: tuple[float, float], values: np.ndarray, where: str,
                      revolute: bool) -> list[str]:
    low, high = limits
    if values.min() >= low and values.max() <= high:
        return []
    unit, scale = robot.length_unit, 1.0
    if revolute:
        unit = robot.angle_unit.value
        scale = 180 / np.pi if robot.angle_unit is AngleUnit.DEG else 1.0
    span = (f"holds {values[0] * scale + 0.0:.4g}" if np.ptp(values) == 0 else
            f"runs over [{values.min() * scale:.4g}, {values.max() * scale:.4g}]")
    return [f"the sweep leaves the limits of {where}: it {span} {unit}, the limits are "
            f"[{low * scale:.4g}, {high * scale:.4g}] {unit}; the study drives the sweep as "
            "given, outside the limits"]


def _rate_warning(what: str, values: np.ndarray, limit: float, unit: str, kind: str) -> list[str]:
    """A line when ``values`` exceed ±``limit`` (a velocity or effort limit), else none."""
    peak = float(np.abs(values).max())
    if peak <= limit:
        return []
    return [f"{what} reaches {peak:.4g} {unit}, {peak / limit:.3g} times its {kind} {limit:.4g} "
            f"{unit}; the study drives the sweep as given, beyond the limit"]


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
    return _write_csv(path, TWIST_HEADER, twists.t, twists.xi)


def sweep_torques(module: ModuleType, sweep: JointSweep) -> Torques:
    """τ(t) = inverse_dynamics(q(t), q̇(t), q̈(t)) at every sample, q̇ and q̈ analytic (SI)."""
    return Torques(t=sweep.t.copy(), tau=module.inverse_dynamics(sweep.q, sweep.qd, sweep.qdd))


def write_torques_csv(joint_names: tuple[str, ...], torques: Torques, path: Path) -> Path:
    """CSV with header ``t,<joint names>``: t in s, τ in N·m (revolute) or N (prismatic)."""
    return _write_csv(path, ("t", *joint_names), torques.t, torques.tau)


def _write_csv(path: Path, header: Iterable[str], t: np.ndarray, rows: np.ndarray) -> Path:
    """One row per sample: t (10 digits), then the row's values (12 digits)."""
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(header)
        for time, row in zip(t, rows, strict=True):
            writer.writerow([_csv_number(time, 10), *map(_csv_number, row)])
    return path


def _csv_number(value: float, digits: int = 12) -> str:
    """``digits`` significant digits; ``0`` for a negative zero (adding 0.0 turns -0.0 into 0.0)."""
    return f"{float(value) + 0.0:.{digits}g}"

