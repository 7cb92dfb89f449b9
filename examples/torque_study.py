"""Torque-limited point-to-point motion of the Puma 560: minimum effort in 2 s, then the
shortest motion under the same limits, both checked with the generated NumPy module.

Run from anywhere after ``pip install -e .``:  python examples/torque_study.py
(the first call derives the Puma's dynamics, about 10 s; each solve takes a few seconds).
"""

from __future__ import annotations

import numpy as np

from derive.studies.optimize import minimum_effort_motion, modules_for, time_optimal_motion

puma = modules_for("puma560")  # .numpy and .casadi: the generated modules, in memory
start = np.array([0.0, np.pi / 4, -np.pi, 0.0, np.pi / 4, 0.0])  # the toolbox's qn, rad
goal = np.array([np.pi / 2, np.pi / 3, -2 * np.pi / 3, np.pi / 4, -np.pi / 4, np.pi / 2])


def with_defaults(from_file: tuple, illustrative: np.ndarray) -> np.ndarray:
    """The file's limit per joint, the illustrative one where the file has none."""
    return np.array([y if x is None else x for x, y in zip(from_file, illustrative, strict=True)])


# puma560.toml has no velocity or effort limits (its sources give none): where it has none,
# use illustrative round numbers, not the robot's ratings (q2's 60 N·m binds in this move).
effort = with_defaults(puma.numpy.EFFORT_LIMITS, np.array([80.0, 60.0, 40.0, 10.0, 10.0, 10.0]))
rate = with_defaults(puma.numpy.VELOCITY_LIMITS, np.full(6, 3.0))  # N·m above, rad/s here
limits = dict(effort_limits=effort, velocity_limits=rate)

gentle = minimum_effort_motion("puma560", start, goal, 2.0, knots=40, **limits)
fastest = time_optimal_motion("puma560", start, goal, knots=40, duration_guess=2.0, **limits)

for label, motion in (("minimum effort, 2 s", gentle),
                      (f"time-optimal, {fastest.cost:.3f} s", fastest)):
    print(f"{label}: {motion.status}; NumPy check passed: {motion.success} (largest limit "
          f"excess {motion.max_violation:.1e}, NumPy τ vs solver τ {motion.dynamics_error:.1e})")
print(f"∫‖τ‖² dt of the 2 s motion: {gentle.cost:.1f} N²·m²·s")
print()
print("joint  limit [N·m]  peak |τ|, 2 s  peak |τ|, fastest  peak |q̇|, fastest / limit [rad/s]")
for j, name in enumerate(puma.numpy.JOINT_NAMES):
    fastest_rate = np.abs(fastest.qd[:, j]).max()
    print(f"{name:>5} {effort[j]:>12.1f} {gentle.peak_effort[j]:>14.2f} "
          f"{fastest.peak_effort[j]:>17.2f} {fastest_rate:>15.2f} / {rate[j]:.1f}")
