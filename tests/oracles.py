"""Independent oracles: roboticstoolbox-python models built from a derive Robot's numbers.

Only the numbers of the robot file are shared with derive; the kinematics are the toolbox's
own (``DHRobot.fkine``, ``fkine_all``, ``jacob0``). Fixed rows become revolute links held at
q = 0 with their θ as offset, and their Jacobian columns are dropped.
"""

from __future__ import annotations

import numpy as np
import roboticstoolbox as rtb
import sympy as sp
from spatialmath import SE3

from derive.robot import Convention, JointType, Placement, Robot


def _number(value: sp.Expr, robot: Robot) -> float:
    values = {parameter.symbol: parameter.value for parameter in robot.parameters}
    return float(sp.sympify(value).xreplace(values))


def _placement(placement: Placement | None, robot: Robot) -> SE3:
    if placement is None:
        return SE3()
    x, y, z = (_number(v, robot) for v in placement.xyz)
    roll, pitch, yaw = (_number(v, robot) for v in placement.rpy)
    return SE3(x, y, z) * SE3.RPY([roll, pitch, yaw], order="zyx")


def toolbox_robot(robot: Robot) -> rtb.DHRobot:
    """The robot as a roboticstoolbox-python ``DHRobot`` (standard or modified links)."""
    modified = robot.convention is Convention.MODIFIED
    revolute = rtb.RevoluteMDH if modified else rtb.RevoluteDH
    prismatic = rtb.PrismaticMDH if modified else rtb.PrismaticDH
    links = []
    for joint in robot.joints:
        a, alpha = _number(joint.a, robot), _number(joint.alpha, robot)
        offset = _number(joint.offset, robot)
        if joint.type is JointType.REVOLUTE:
            links.append(revolute(d=_number(joint.d, robot), a=a, alpha=alpha, offset=offset))
        elif joint.type is JointType.PRISMATIC:
            links.append(prismatic(theta=_number(joint.theta, robot), a=a, alpha=alpha, offset=offset))
        else:
            links.append(revolute(d=_number(joint.d, robot), a=a, alpha=alpha,
                                  offset=_number(joint.theta, robot)))
    return rtb.DHRobot(links, name=robot.name, base=_placement(robot.base, robot),
                       tool=_placement(robot.tool, robot))


def full_configuration(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Joint vector for the toolbox model: derive's q with zeros at fixed rows."""
    full = np.zeros(len(robot.joints))
    full[[i for i, joint in enumerate(robot.joints) if joint.is_moving]] = q
    return full


def moving_columns(robot: Robot) -> list[int]:
    return [i for i, joint in enumerate(robot.joints) if joint.is_moving]
