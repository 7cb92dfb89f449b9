"""CasADi optimization studies on a robot's generated functions, the documented import path:
inverse kinematics (:mod:`~derive.studies.ik`), velocity-limited time scaling of a joint path
(:mod:`~derive.studies.path_timing`) and torque-limited point-to-point motion
(:mod:`~derive.studies.motion`), on what :mod:`~derive.studies.opti_setup` shares.

Inverse kinematics and the motions build ``casadi.Opti`` problems from the robot's generated
CasADi module (``forward``, ``inverse_dynamics``) and solve them with IPOPT, expanded to SX
(:data:`SOLVER_OPTIONS`); the time scaling needs no solver (its segments are independent)
and uses the NumPy module's ``jacobian``. Results are checked
against the generated NumPy module before they are returned. Angles are radians, lengths are the
robot file's unit, torques and forces SI (N·m, N).
"""

from derive.studies.ik import UnreachableTargetError, controllable_rotation_axes, inverse_kinematics
from derive.studies.motion import (LIMIT_TOLERANCE, PointToPointMotion, minimum_effort_motion,
                                   time_optimal_motion)
from derive.studies.opti_setup import (IPOPT_QUIET, SOLVER_OPTIONS, GeneratedModules,
                                       OptimizationError, joint_bounds, modules_for)
from derive.studies.path_timing import TimeScaling, time_scaling

__all__ = [
    "IPOPT_QUIET", "LIMIT_TOLERANCE", "SOLVER_OPTIONS", "GeneratedModules", "OptimizationError",
    "PointToPointMotion", "TimeScaling", "UnreachableTargetError", "controllable_rotation_axes",
    "inverse_kinematics", "joint_bounds", "minimum_effort_motion", "modules_for",
    "time_optimal_motion", "time_scaling",
]
