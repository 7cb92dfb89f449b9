"""Identification against its peers, in one run: the compiled ``regressor`` beside Pinocchio's
``computeJointTorqueRegressor``, ``derive identify`` on 10,000 samples, and cond(W) of
``derive excite`` against random trajectories of the same bounds.

``python benchmarks/identification.py > benchmarks/IDENTIFICATION.md`` (about three minutes on
2 cores; the compiled libraries are built first if they are not cached). Single calls are medians over interleaved rounds
(:func:`benchmarks.timing.per_call`); ratios are to Pinocchio's call measured in the same run
(< 1: faster than Pinocchio). Pinocchio's regressor is the rigid body's only (10 columns per
body, in the joint frames); derive's has the drives' four columns per joint as well, and
its bodies about the DH frames — the two are checked to give the same torques with the file's
parameters first. A benchmark, not a test: nothing here asserts a time.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchmarks.timing import QUICK, machine, per_call, table  # noqa: E402
from derive.check.oracles import pinocchio_dynamics  # noqa: E402
from derive.check.verify import random_configurations  # noqa: E402
from derive.compiled import compiled_functions  # noqa: E402
from derive.model.robot import load_robot  # noqa: E402
from derive.studies.excite import excite  # noqa: E402
from derive.studies.identify import identify  # noqa: E402
from derive.studies.opti_setup import modules_for  # noqa: E402

ROBOTS = ("puma560", "panda")


def regressor_rows(name: str) -> list[str]:
    """One table row: µs per single call, derive compiled and NumPy against Pinocchio."""
    robot = load_robot(name)
    modules = modules_for(robot)
    arm = compiled_functions(robot)
    oracle = pinocchio_dynamics(robot)
    rng = np.random.default_rng(1)
    q = random_configurations(robot, 1, rng)[0]
    qd, qdd = rng.uniform(-1, 1, (2, robot.dof))
    tau = arm.regressor(q, qd, qdd) @ np.asarray(modules.numpy.DYNAMIC_PARAMETERS)
    expected = oracle.inverse_dynamics(q, qd, qdd)
    if not np.allclose(tau, expected, rtol=1e-9, atol=1e-9 * np.max(np.abs(expected))):
        raise SystemExit(f"{name}: derive's regressor and Pinocchio's rnea disagree")
    model, data = oracle.model, oracle.data
    args = (oracle.configuration(q), oracle.tangent(qd), oracle.tangent(qdd))
    times = per_call({
        "pinocchio": lambda: pinocchio.computeJointTorqueRegressor(model, data, *args),
        "compiled": lambda: arm.regressor(q, qd, qdd),
        "numpy": lambda: modules.numpy.regressor(q, qd, qdd),
    }, QUICK)
    base = times["pinocchio"]
    return [robot.title, f"{1e6 * base:.2f}",
            f"{1e6 * times['compiled']:.2f} ({times['compiled'] / base:.2f}×)",
            f"{1e6 * times['numpy']:.1f} ({times['numpy'] / base:.1f}×)"]


def identify_seconds(name: str = "puma560", samples: int = 10_000) -> tuple[float, float]:
    """(s) of :func:`identify` on ``samples`` rows of noisy Pinocchio torques (positions only,
    100 Hz) from the CSV to π, and the worst joint's residual over its RMS torque."""
    robot = load_robot(name)
    model = modules_for(robot).numpy
    oracle = pinocchio_dynamics(robot)
    rate = 100.0
    t = np.arange(samples) / rate
    rng = np.random.default_rng(3)
    omega = 2 * np.pi / 10.0
    coefficients = rng.uniform(-0.4, 0.4, (2, robot.dof, 5))
    k = np.arange(1, 6)
    q = (np.sin(np.outer(t, omega * k)) @ (coefficients[0] / k).T
         - np.cos(np.outer(t, omega * k)) @ (coefficients[1] / k).T)
    qd = np.gradient(q, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)
    tau = np.array([oracle.inverse_dynamics(*row) for row in zip(q, qd, qdd, strict=True)])
    tau += rng.normal(size=tau.shape) * 0.02 * np.sqrt(np.mean(tau**2, axis=0))
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "data.csv"
        header = ",".join(["t", *(f"q{i}" for i in range(1, robot.dof + 1)),
                           *(f"tau{i}" for i in range(1, robot.dof + 1))])
        np.savetxt(path, np.column_stack([t, q, tau]), delimiter=",", header=header,
                   comments="", fmt="%.17g")
        started = time.perf_counter()
        result = identify(model, robot, path)
        seconds = time.perf_counter() - started
    return seconds, float(np.max(result.consistent_residual_rms / result.torque_rms))


def excitation_rows() -> list[list[str]]:
    rows = []
    for name, velocity in (("planar_2r", 2.0), ("puma560", 1.0)):
        robot = load_robot(name)
        started = time.perf_counter()
        result = excite(modules_for(robot).casadi.base_regressor, robot, period=10.0,
                        harmonics=4, velocity_limit=velocity)
        seconds = time.perf_counter() - started
        rows.append([robot.title, f"{result.condition_number:.4g}",
                     f"{result.random_condition_number:.4g}",
                     f"{result.condition_number / result.random_condition_number:.2f}",
                     f"{seconds:.1f}"])
    return rows


def main() -> None:
    lines = ["# Identification benchmark", "", *machine(), ""]
    lines += ["Single call of the regressor Y(q, q̇, q̈), µs (ratio to Pinocchio's "
              "computeJointTorqueRegressor):", ""]
    lines += table(["robot", "Pinocchio", "derive compiled", "derive NumPy"],
                   [regressor_rows(name) for name in ROBOTS])
    seconds, worst = identify_seconds()
    lines += ["", f"derive identify, Puma 560, 10,000 samples (positions only, 2 % noise): "
              f"{seconds:.1f} s from the CSV to a consistent π (worst joint's residual "
              f"{100 * worst:.1f} % of its RMS torque)", ""]
    lines += ["derive excite (T = 10 s, H = 4, 100 Hz): cond(W) against the median of 5 "
              "random trajectories of the same bounds:", ""]
    lines += table(["robot", "cond(W) excite", "cond(W) random", "ratio", "s"], excitation_rows())
    print("\n".join(lines))


if __name__ == "__main__":
    main()
