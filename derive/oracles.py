"""Independent oracles: roboticstoolbox-python DH models and Pinocchio models of the URDF export.

Only the numbers of the robot file are shared with derive; the kinematics are the tools'
own (the toolbox's ``DHRobot.fkine``, ``fkine_all``, ``jacob0``; Pinocchio's
``framesForwardKinematics`` and ``computeFrameJacobian``). Neither tool is a dependency of
derive: each is imported when an oracle is first built (``ImportError`` when it is missing).
Every oracle answers in derive's terms: transforms H_0^1 … H_0^N (tool applied to the last)
and the 6×DOF Jacobian, rows [v; ω], base frame, at the tool point, lengths in the file's unit.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import sympy as sp

from derive.robot import Convention, JointType, Placement, Robot
from derive.urdf import TOOL_LINK, link_name, metres_per_unit, urdf_from_robot


def full_configuration(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Joint vector (N,) for the toolbox model: derive's q (DOF,) with zeros at fixed rows."""
    full = np.zeros(len(robot.joints))
    full[moving_columns(robot)] = q
    return full


def moving_columns(robot: Robot) -> list[int]:
    """Table positions (0-based) of the moving rows: the toolbox's Jacobian columns to keep."""
    return [i for i, joint in enumerate(robot.joints) if joint.is_moving]


def toolbox_robot(robot: Robot) -> Any:
    """The robot as a roboticstoolbox-python ``DHRobot`` (standard or modified links).

    Fixed rows become revolute links held at q = 0 with their θ as offset; use
    :func:`full_configuration` for the toolbox's joint vector and drop their Jacobian columns.
    """
    import roboticstoolbox as rtb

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
            links.append(prismatic(theta=_number(joint.theta, robot), a=a, alpha=alpha,
                                   offset=offset))
        else:
            links.append(revolute(d=_number(joint.d, robot), a=a, alpha=alpha,
                                  offset=_number(joint.theta, robot)))
    return rtb.DHRobot(links, name=robot.name, base=_placement(robot.base, robot),
                       tool=_placement(robot.tool, robot))


class ToolboxOracle:
    """roboticstoolbox-python's kinematics of a robot, in derive's terms."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.model = toolbox_robot(robot)
        self.columns = moving_columns(robot)

    def transforms(self, q: np.ndarray) -> np.ndarray:
        """(N, 4, 4): ``fkine_all`` frames 1 … N-1, then ``fkine`` (which applies the tool)."""
        full = full_configuration(self.robot, q)
        frames = np.array(self.model.fkine_all(full).A[1:])
        frames[-1] = self.model.fkine(full).A
        return frames

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """(6, DOF): ``jacob0`` without the fixed rows' columns; rows [v; ω], base frame."""
        return self.model.jacob0(full_configuration(self.robot, q))[:, self.columns]


class PinocchioOracle:
    """Pinocchio's kinematics of the robot's URDF export, converted back to derive's terms.

    The URDF is in metres and radians (see :mod:`derive.urdf`): Pinocchio's q holds
    prismatic positions in metres and (cos θ, sin θ) for each continuous joint, and its
    Jacobian (``LOCAL_WORLD_ALIGNED`` at ``tool_link``) is [v; ω] in metres.
    """

    def __init__(self, robot: Robot) -> None:
        import pinocchio

        self.pinocchio = pinocchio
        self.robot = robot
        self.metres = float(metres_per_unit(robot))
        self.model = pinocchio.buildModelFromXML(urdf_from_robot(robot))
        self.data = self.model.createData()
        body = pinocchio.FrameType.BODY  # a file's joint may share a link's name
        self.frames = [self.model.getFrameId(link_name(joint.index), body)
                       for joint in robot.joints]
        self.frames[-1] = self.model.getFrameId(TOOL_LINK, body)
        self.joints = [self.model.joints[self.model.getJointId(joint.name)]
                       for joint in robot.moving_joints]
        self.prismatic = np.array(
            [joint.type is JointType.PRISMATIC for joint in robot.moving_joints])

    def configuration(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio's q (nq,) for derive's q (DOF,)."""
        result = self.pinocchio.neutral(self.model)
        for joint, value, prismatic in zip(self.joints, q, self.prismatic, strict=True):
            if prismatic:
                result[joint.idx_q] = value * self.metres
            elif joint.nq == 2:  # continuous: (cos θ, sin θ)
                result[joint.idx_q:joint.idx_q + 2] = np.cos(value), np.sin(value)
            else:
                result[joint.idx_q] = value
        return result

    def transforms(self, q: np.ndarray) -> np.ndarray:
        """(N, 4, 4): poses of ``link_1`` … ``link_{N-1}`` and ``tool_link``, file units."""
        self.pinocchio.framesForwardKinematics(self.model, self.data, self.configuration(q))
        frames = np.array([self.data.oMf[frame].homogeneous for frame in self.frames])
        frames[:, :3, 3] /= self.metres
        return frames

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """(6, DOF): the frame Jacobian of ``tool_link``, rows [v; ω], file units."""
        pinocchio = self.pinocchio
        full = pinocchio.computeFrameJacobian(
            self.model, self.data, self.configuration(q), self.frames[-1],
            pinocchio.ReferenceFrame.LOCAL_WORLD_ALIGNED,
        )
        columns = [joint.idx_v for joint in self.joints]
        jacobian = np.array(full[:, columns])
        revolute = ~self.prismatic
        jacobian[:3, revolute] /= self.metres  # m/rad → unit/rad; m/m stays
        jacobian[3:, self.prismatic] *= self.metres  # rad/m → rad/unit (zero anyway)
        return jacobian


def _number(value: sp.Expr, robot: Robot) -> float:
    values = {parameter.symbol: parameter.value for parameter in robot.parameters}
    return float(sp.sympify(value).xreplace(values))


def _placement(placement: Placement | None, robot: Robot) -> Any:
    from spatialmath import SE3

    if placement is None:
        return SE3()
    x, y, z = (_number(v, robot) for v in placement.xyz)
    roll, pitch, yaw = (_number(v, robot) for v in placement.rpy)
    return SE3(x, y, z) * SE3.RPY([roll, pitch, yaw], order="zyx")
