"""``derive identify``: measured joint data → base parameters → a physically consistent robot file.

The dynamics are linear in the parameters, τ = Y(q, q̇, q̈) π = Y_b(q, q̇, q̈) β, β = K π, and a
*dynamics model* holds them: any object with the generated modules' names (the NumPy module
``kinematics_numpy`` of a robot with inertial data is one) —

- ``DYNAMIC_PARAMETER_NAMES``, ``DYNAMIC_PARAMETERS``: π (P,), SI, per moving body the 10
  standard parameters ``[m, m·cx, m·cy, m·cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`` about frame k's
  origin in frame k's axes, then per moving joint ``[Ia, fv, fcp, fcn]`` (joint side);
- ``regressor(q, qd, qdd)`` → (K, DOF, P) and ``base_regressor(q, qd, qdd)`` → (K, DOF, b),
  q, q̇, q̈ (K, DOF) in the file's units, τ in SI;
- ``BASE_PARAMETER_NAMES`` (b names) and ``base_parameters(pi)`` → (b,), linear: β = K π.

:func:`identify` reads the data (:mod:`derive.studies.identify_data`: the CSV columns, the
filter), stacks W = Y_b over the samples (rows sample by sample, joint by joint), and
estimates β by least squares twice: ordinary, whose residual gives each joint's noise σ_j
(its RMS over K − b/DOF degrees of freedom, at least ``NOISE_FLOOR`` of the joint's RMS
torque: no torque sensor or rigid-body model is better, and the floor keeps the consistent
fit well scaled on noise-free data), then weighted by 1/σ_j, whose covariance (WᵀΣ⁻¹W)⁻¹
gives each β_i's standard deviation. Then it finds a physically consistent π close
to β̂ and, where the data cannot tell, to the file's π (:mod:`derive.studies.identify_physical`),
and :func:`identified_robot_text` writes it as the robot file
(:mod:`derive.studies.identify_file`). :func:`identify_command` is the command.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from derive.model.robot import Robot, RobotFileError, load_robot
from derive.studies.identify_data import IdentificationDataError, Measurements, read_measurements
from derive.studies.identify_file import (
    attached_parameters,
    check_rewritable,
    identified_robot_text,
    metres_per_unit,
)
from derive.studies.identify_physical import BODY_SIZE, DRIVE_SIZE, consistent_parameters

DRIVE_PRIOR_TORQUE = 0.01  # a drive's prior scale where the file has none: this share of τ RMS
DRIVE_PRIOR_SAMPLES = 500  # samples of the full regressor used for those scales
NOISE_FLOOR = 1e-3  # σ_j at least this share of the joint's RMS torque (see identify)

__all__ = ["Identification", "IdentificationDataError", "identified_robot_text", "identify",
           "identify_command", "plot_identification", "report"]


@dataclass(frozen=True)
class Identification:
    """What :func:`identify` found (shapes: K samples, DOF joints, b base parameters, P in π).

    Attributes:
        robot: the robot whose model was identified.
        measurements: the samples used (filtered, edges dropped).
        base_names: (b,) ``BASE_PARAMETER_NAMES``.
        beta: (b,) weighted least-squares β̂, SI.
        beta_std: (b,) its standard deviations.
        condition_number: cond(W) of the stacked base regressor (K·DOF, b), unweighted (over
            the directions it separates, see ``inseparable``).
        noise: (DOF,) σ_j from the ordinary least-squares residual, N·m / N.
        residual_rms: (DOF,) RMS of τ − W β̂ per joint, N·m / N.
        torque_rms: (DOF,) RMS of the measured τ per joint.
        pi_names: (P,) ``DYNAMIC_PARAMETER_NAMES``.
        pi: (P,) the physically consistent π, SI.
        consistent_residual_rms: (DOF,) RMS of τ − W K π per joint.
        predicted: (K, DOF) W K π: the torques the consistent π predicts.
        chi2_increase: the weighted residual's increase from β̂ to K π (units of the noise).
        inseparable: the base parameters that this trajectory cannot separate (a joint that
            never rests: its Coulomb offset against a constant torque), their σ inf; β̂ is
            the file's along that direction, and the prior decides π there.
    """

    robot: Robot
    measurements: Measurements
    tau: np.ndarray
    base_names: tuple[str, ...]
    beta: np.ndarray
    beta_std: np.ndarray
    condition_number: float
    noise: np.ndarray
    residual_rms: np.ndarray
    torque_rms: np.ndarray
    pi_names: tuple[str, ...]
    pi: np.ndarray
    consistent_residual_rms: np.ndarray
    predicted: np.ndarray
    chi2_increase: float
    inseparable: tuple[str, ...] = ()

    @property
    def relative_std_percent(self) -> np.ndarray:
        """(b,) 100 σ(β_i)/|β_i| (inf where β_i = 0)."""
        with np.errstate(divide="ignore"):
            return 100 * self.beta_std / np.abs(self.beta)


def identify(model: Any, robot: Robot, data: str | Path, *, cutoff_hz: float | None = None,
             prior_weight: float = 1.0) -> Identification:
    """Identify ``robot``'s base parameters and a consistent π from the samples in ``data``.

    Args:
        model: a dynamics model of ``robot`` (module docstring), e.g. its generated NumPy module.
        robot: the robot (for the file's units, its bodies' fixed attachments and the prior).
        data: the CSV file (see :mod:`derive.studies.identify_data`).
        cutoff_hz: the low-pass cut-off when q is differentiated (default there).
        prior_weight: λ of the prior towards the file's π (see identify_physical).

    Raises:
        IdentificationDataError: unusable data, too few samples (fewer than b), or a
            trajectory that leaves some base parameters unexcited (W rank-deficient).
        OptimizationError: the consistent fit did not converge.
    """
    names = tuple(model.BASE_PARAMETER_NAMES)
    count = len(names)
    dof = robot.dof
    measured = read_measurements(data, dof, cutoff_hz=cutoff_hz, minimum_samples=count)
    samples = measured.used
    regressor = np.asarray(model.base_regressor(measured.q, measured.qd, measured.qdd), dtype=float)
    stacked = measured.band(regressor).reshape(samples * dof, count)
    tau = measured.band(measured.tau)
    plain = _triangular_factor(stacked, tau.ravel())
    inseparable, separable = _check_excitation(plain[:count, :count], names, measured.path)
    nominal_beta = np.asarray(model.base_parameters(model.DYNAMIC_PARAMETERS), dtype=float)
    ordinary = _solved(plain, nominal_beta)
    residual = tau - (stacked @ ordinary).reshape(samples, dof)
    torque_rms = np.sqrt(np.mean(tau**2, axis=0))
    noise = np.sqrt(np.sum(residual**2, axis=0) / (samples - count / dof))
    noise = np.maximum(noise, NOISE_FLOOR * torque_rms + np.finfo(float).tiny)
    weights = np.tile(1.0 / noise, samples)
    weighted = _triangular_factor(stacked * weights[:, None], tau.ravel() * weights)
    r_factor = weighted[:count, :count]
    beta = _solved(weighted, nominal_beta)
    beta_std = _standard_deviations(r_factor)
    beta_std[list(inseparable)] = np.inf
    residual_rms = np.sqrt(np.mean((tau - (stacked @ beta).reshape(samples, dof)) ** 2, axis=0))

    nominal = np.asarray(model.DYNAMIC_PARAMETERS, dtype=float)
    size = len(nominal)
    base_map = np.column_stack([np.asarray(model.base_parameters(column), dtype=float)
                                for column in np.eye(size)])
    consistent = consistent_parameters(
        base_map=base_map, estimate=beta, information_factor=r_factor, nominal=nominal,
        attached=attached_parameters(robot), drive_scales=_drive_scales(model, measured, nominal),
        reference_mass=_reference_mass(nominal, dof),
        reference_length=_reference_length(nominal, dof), prior_weight=prior_weight)
    predicted = (stacked @ (base_map @ consistent.pi)).reshape(samples, dof)
    return Identification(
        robot=robot, measurements=measured, tau=tau, base_names=names, beta=beta, beta_std=beta_std,
        condition_number=_condition_number(plain[:count, :count], separable), noise=noise, residual_rms=residual_rms,
        torque_rms=torque_rms, pi_names=tuple(model.DYNAMIC_PARAMETER_NAMES), pi=consistent.pi,
        consistent_residual_rms=np.sqrt(np.mean((tau - predicted) ** 2, axis=0)),
        predicted=predicted, chi2_increase=consistent.chi2_increase,
        inseparable=tuple(names[i] for i in inseparable))


def _triangular_factor(matrix: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """(b + 1, b + 1) R of the QR factorisation of [matrix | rhs] ((rows, b) and (rows,)):
    its top-left block is the factor of ``matrix`` (same singular values), and
    R[:b, :b] x = R[:b, b] is the least-squares solution of matrix · x ≈ rhs."""
    return np.linalg.qr(np.column_stack([matrix, rhs]), mode="r")


def _check_excitation(factor: np.ndarray, names: tuple[str, ...], shown: str
                      ) -> tuple[tuple[int, ...], int]:
    """(the base parameters that no trajectory without rests can separate, the rank of W);
    raises unless W has full column rank b but for those, judged on W's triangular factor
    (b, b) with the columns scaled to unit norm (the regressor's columns have different
    units).

    A joint that never stops has [q̇ > 0] + [q̇ < 0] = 1: its Coulomb pair (fcp, fcn) then
    holds a constant torque that W cannot tell from another constant one (the gravity m·g of
    a vertical prismatic joint). That deficiency is accepted: up to one direction per joint,
    provided W without the Coulomb columns has full rank; the prior decides along it."""
    norms = np.linalg.norm(factor, axis=0)
    if np.any(norms == 0):
        missing = ", ".join(name for name, norm in zip(names, norms, strict=True) if norm == 0)
        raise IdentificationDataError(f"{shown}: the trajectory does not excite the base "
                                      f"parameter(s) {missing} (their regressor columns are 0)")
    _, singular, right = np.linalg.svd(factor / norms)
    deficient = singular <= singular[0] * _rank_tolerance(len(names))
    if not np.any(deficient):
        return (), len(names)
    coulomb = [i for i, name in enumerate(names) if name.startswith(("fcp", "fcn"))]
    others = [i for i in range(len(names)) if i not in coulomb]
    rigid = np.linalg.svd(factor[:, others] / norms[others], compute_uv=False)
    if (np.sum(deficient) <= len(coulomb) // 2
            and rigid[-1] > rigid[0] * _rank_tolerance(len(names))):
        null = right[deficient]
        weight = np.max(np.abs(null), axis=0)  # the columns that make up the null directions
        involved = np.flatnonzero(weight > 0.1 * np.max(weight))
        return tuple(int(i) for i in involved), len(names) - int(np.sum(deficient))
    worst = np.argsort(-np.abs(right[-1]))[:3]
    raise IdentificationDataError(
        f"{shown}: the trajectory does not excite the base parameters enough to separate "
        f"{', '.join(names[i] for i in worst)} (W is rank-deficient); use a richer "
        "trajectory (derive excite)")


def _condition_number(factor: np.ndarray, rank: int) -> float:
    """cond(W) from its triangular factor (b, b): σ_max / σ_rank (over what W separates)."""
    singular = np.linalg.svd(factor, compute_uv=False)
    return float(singular[0] / singular[rank - 1])


def _rank_tolerance(count: int) -> float:
    """σ_min / σ_max of the column-scaled W below which a direction counts as unexcited."""
    return count * np.finfo(float).eps * 1e3


def _solved(factor: np.ndarray, nominal: np.ndarray) -> np.ndarray:
    """(b,) the least-squares solution R x = r of a triangular factor [R | r] ((b+1, b+1)),
    and where R is singular the one nearest ``nominal`` (b,) along R's null space; solved
    with R's columns scaled to unit norm (they have different units), with the tolerance
    of the rank check."""
    count = len(nominal)
    r_factor, rhs = factor[:count, :count], factor[:count, count]
    norms = np.linalg.norm(r_factor, axis=0)
    step = np.linalg.lstsq(r_factor / norms, rhs - r_factor @ nominal,
                           rcond=_rank_tolerance(count))[0]
    return nominal + step / norms


def _standard_deviations(r_factor: np.ndarray) -> np.ndarray:
    """(b,) √diag((RᵀR)⁺) of the weighted factor R (b, b), through R's column-scaled
    pseudo-inverse (the rank check's tolerance)."""
    norms = np.linalg.norm(r_factor, axis=0)
    inverse = np.linalg.pinv(r_factor / norms, rcond=_rank_tolerance(len(norms)))
    return np.sqrt(np.sum(inverse**2, axis=1)) / norms


def _drive_scales(model: Any, measured: Measurements, nominal: np.ndarray) -> np.ndarray:
    """(4·DOF,) prior scales: |file value|, at least the value worth DRIVE_PRIOR_TORQUE of the
    joint's RMS torque (from the full regressor's drive columns on a subsample); 1 for a
    drive parameter the data never excite and the file does not give."""
    dof = measured.q.shape[1]
    step = max(1, len(measured.t) // DRIVE_PRIOR_SAMPLES)
    pick = slice(None, None, step)
    full = np.asarray(model.regressor(measured.q[pick], measured.qd[pick], measured.qdd[pick]),
                      dtype=float)
    torque_rms = np.sqrt(np.mean(measured.band(measured.tau) ** 2, axis=0))
    scales = np.abs(nominal[BODY_SIZE * dof:]).copy()
    for j in range(dof):
        for i in range(DRIVE_SIZE):
            column = BODY_SIZE * dof + DRIVE_SIZE * j + i
            rms = math.sqrt(float(np.mean(full[:, j, column] ** 2)))
            floor = DRIVE_PRIOR_TORQUE * torque_rms[j] / rms if rms > 0 and torque_rms[j] > 0 else 1.0
            scales[DRIVE_SIZE * j + i] = max(scales[DRIVE_SIZE * j + i], floor)
    return scales


def _reference_mass(nominal: np.ndarray, dof: int) -> float:
    """kg: the file's mean body mass (1 kg if it gives none)."""
    masses = nominal[:BODY_SIZE * dof:BODY_SIZE]
    return float(np.mean(masses)) if np.sum(masses) > 0 else 1.0


def _reference_length(nominal: np.ndarray, dof: int) -> float:
    """m: the file's bodies' RMS distance of mass from their frames' origins, √(Σ tr Σ / 3 Σ m)
    (tr Σ = ½ tr I); 0.1 m if that is 0."""
    bodies = nominal[:BODY_SIZE * dof].reshape(dof, BODY_SIZE)
    second_moments = 0.5 * np.sum(bodies[:, [4, 6, 9]])
    mass = np.sum(bodies[:, 0])
    return math.sqrt(second_moments / (3 * mass)) if mass > 0 and second_moments > 0 else 0.1


def report(identification: Identification) -> str:
    """The identification as text: β̂ with relative standard deviations, cond(W), the RMS
    torque residuals per joint (of β̂ and of the consistent π) against the torques' RMS."""
    result = identification
    measured = result.measurements
    source = (f", q differentiated (low-pass {measured.cutoff_hz:g} Hz)" if measured.cutoff_hz
              else ", q̇ and q̈ from the file")
    lines = [f"{measured.path}: {measured.used} samples{source}",
             (f"cond(W) = {result.condition_number:.4g}  (W: {measured.used * result.robot.dof}"
              f" × {len(result.beta)} base regressor)"), "",
             f"{'base parameter':<24} {'estimate (SI)':>15} {'std':>8}"]
    for name, value, relative in zip(result.base_names, result.beta,
                                     result.relative_std_percent, strict=True):
        shown = (f"{relative:7.2f}%" if relative < 1000 else "  >1000%" if np.isfinite(relative)
                 else "       —")
        lines.append(f"{name:<24} {value:15.6g} {shown}")
    lines += ["", f"{'joint':<12} {'τ RMS':>10} {'residual β̂':>12} {'consistent π':>13}"]
    for joint, rms, fit, consistent in zip(result.robot.moving_joints, result.torque_rms,
                                           result.residual_rms, result.consistent_residual_rms,
                                           strict=True):
        share = [f" ({100 * value / rms:4.1f}%)" if rms > 0 else "" for value in (fit, consistent)]
        lines.append(f"{joint.name:<12} {rms:10.4g} {fit:10.4g}{share[0]} {consistent:10.4g}{share[1]}")
    lines.append(f"consistent π: the weighted residual grows by χ² = {result.chi2_increase:.3g}")
    if result.inseparable:
        lines.append(f"not separable on this trajectory (no joint rests; σ = inf, the file's values "
                     f"decide): {', '.join(result.inseparable)}")
    return "\n".join(lines)


def plot_identification(identification: Identification, path: str | Path) -> None:
    """A PNG: per joint, measured and predicted (consistent π) torques against time, and the
    residual below them (matplotlib, Agg)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    result = identification
    times = result.measurements.used_t
    dof = result.robot.dof
    columns = min(dof, 3)
    rows = math.ceil(dof / columns)
    figure = Figure(figsize=(5 * columns, 4 * rows), layout="constrained")
    grid = figure.add_gridspec(2 * rows, columns, height_ratios=[3, 1] * rows)
    for j, joint in enumerate(result.robot.moving_joints):
        row, column = divmod(j, columns)
        top = figure.add_subplot(grid[2 * row, column])
        bottom = figure.add_subplot(grid[2 * row + 1, column], sharex=top)
        unit = "N" if joint.type.value == "prismatic" else "N·m"
        top.plot(times, result.tau[:, j], color="0.55", linewidth=1.2, label="measured")
        top.plot(times, result.predicted[:, j], color="tab:blue", linewidth=0.9,
                 label="identified model")
        top.set_title(f"{joint.name}: residual RMS {result.consistent_residual_rms[j]:.3g} {unit}")
        top.set_ylabel(f"τ [{unit}]")
        top.tick_params(labelbottom=False)
        bottom.plot(times, result.tau[:, j] - result.predicted[:, j], color="tab:red",
                    linewidth=0.8)
        bottom.axhline(0, color="0.3", linewidth=0.6)
        bottom.set_ylabel(f"residual [{unit}]")
        bottom.set_xlabel("t [s]")
        if j == 0:
            top.legend(loc="upper right", fontsize="small")
    figure.suptitle(f"{result.robot.title}: measured and predicted joint torques "
                    f"(cond(W) = {result.condition_number:.3g})")
    figure.savefig(path, dpi=110)


def identify_command(robot: str, data: str, out: str, *, plot: str | None = None,
                     cutoff: float | None = None, base: str | None = None,
                     tip: str | None = None) -> int:
    """``derive identify ROBOT DATA.csv -o OUT.toml [--plot FILE.png] [--cutoff HZ]``.

    Loads the robot (a built-in name or a robot file), renders its NumPy module in memory,
    identifies it from ``data``, writes ``out`` (checked to load with :func:`load_robot`),
    prints :func:`report`, and draws ``plot``. Returns 0.

    Raises:
        RobotFileError: the robot cannot be loaded, has no inertial data, is a URDF, or ``out``
            is the robot file itself.
        IdentificationDataError: the data are unusable (see :func:`identify`).
        OptimizationError: the consistent fit did not converge.
    """
    from derive.studies.opti_setup import modules_for

    loaded = load_robot(robot, base=base, tip=tip)
    check_rewritable(loaded)
    if not loaded.has_dynamics:
        raise RobotFileError(f"{loaded.source.path}: derive identify needs a robot file with "
                             "inertial data (mass, com, inertia per row) as its starting point")
    metres_per_unit(loaded)
    if not loaded.source.builtin and Path(out).resolve() == Path(loaded.source.path).resolve():
        raise RobotFileError(f"{out}: expected a new file for the identified robot, not the "
                             "robot file itself")
    read_measurements(data, loaded.dof, cutoff_hz=cutoff)  # bad data refused before the derivation
    result = identify(modules_for(loaded).numpy, loaded, data, cutoff_hz=cutoff)
    header = (f"{loaded.name}, identified by derive identify from {data}\n"
              f"(inertial and drive values; everything else from {loaded.source.path}).")
    text = identified_robot_text(loaded, result.pi, header)
    _write_text(Path(out), text)
    load_robot(out)
    print(report(result))
    print(f"wrote {out}")
    if plot is not None:
        plot_identification(result, plot)
        print(f"wrote {plot}")
    return 0


def _write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in its folder (never half a file)."""
    handle, temporary = tempfile.mkstemp(dir=path.parent or ".", prefix=f".{path.name}.")
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as file:
            file.write(text)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
