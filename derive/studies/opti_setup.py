"""What every CasADi study shares: a robot's generated modules, its joint bounds and limits,
IPOPT's options and the failure types."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path
from types import ModuleType

import numpy as np
from numpy.typing import ArrayLike

from derive.output.render import import_targets
from derive.model.robot import Robot, load_robot

IPOPT_QUIET = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False}
SOLVER_OPTIONS = {**IPOPT_QUIET, "expand": True}
"""Options of every Opti solver derive sets up: quiet, and ``expand`` so the MX graph of the
generated SX Functions is evaluated as one SX graph (8–24× cheaper per call; always safe,
since every generated Function is SX)."""


class OptimizationError(RuntimeError):
    """The solver failed, or its answer does not meet the requested tolerance."""


@dataclass(frozen=True)
class GeneratedModules:
    """The NumPy and CasADi modules of one robot, rendered in memory."""

    robot: Robot
    numpy: ModuleType
    casadi: ModuleType


def modules_for(robot: Robot | str | Path) -> GeneratedModules:
    """The generated modules of a robot (a Robot, a built-in name or a robot-file path)."""
    loaded = robot if isinstance(robot, Robot) else load_robot(robot)
    return _modules(loaded)


@cache
def _modules(robot: Robot) -> GeneratedModules:
    modules = import_targets(robot, ["numpy", "casadi"])
    return GeneratedModules(robot, modules["numpy"], modules["casadi"])


def joint_bounds(robot: Robot | str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The joint-position limits as two arrays for ``Opti`` bounds or ``numpy.clip``.

    Args:
        robot: a Robot, built-in name or robot-file path.

    Returns:
        (low, high), each (DOF,) float64 in JOINT_NAMES order: the robot file's limits, as
        the generated module's ``JOINT_LIMITS`` holds them (rad for revolute joints, the
        length unit for prismatic ones); -inf / +inf for a joint without limits. Read from
        the file: nothing is derived.

    Example:
        >>> low, high = joint_bounds("puma560")
        >>> bool(np.isclose(high[0], np.radians(160)))
        True
    """
    loaded = robot if isinstance(robot, Robot) else load_robot(robot)
    limits = [joint.limits for joint in loaded.moving_joints]
    low = np.array([-np.inf if pair is None else float(pair[0]) for pair in limits], dtype=float)
    high = np.array([np.inf if pair is None else float(pair[1]) for pair in limits], dtype=float)
    return low, high


def limits_array(name: str, given: ArrayLike | None, from_file: tuple, dof: int) -> np.ndarray:
    """(DOF,) positive limits, inf where there is none: the given ones (scalar or (DOF,),
    ``name`` in the message) or the file's (``VELOCITY_LIMITS``, ``EFFORT_LIMITS``)."""
    if given is None:
        return np.array([np.inf if value is None else float(value) for value in from_file])
    values = np.broadcast_to(np.asarray(given, dtype=float), (dof,)).copy()
    if not np.all(values > 0):
        raise ValueError(f"{name} must be positive (inf for none), got {values}")
    return values

