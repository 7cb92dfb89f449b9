"""derive: a robot arm's DH table → closed-form kinematics and dynamics, LaTeX and fast code."""

from __future__ import annotations

from derive._version import __version__
from derive.model.robot import Robot, RobotFileError, load_robot
from derive.output.render import generate
from derive.symbolic.dynamics import Dynamics, derive_dynamics
from derive.symbolic.kinematics import Kinematics, derive_kinematics

__all__ = [
    "Dynamics",
    "Kinematics",
    "Robot",
    "RobotFileError",
    "__version__",
    "derive_dynamics",
    "derive_kinematics",
    "generate",
    "load_robot",
]
