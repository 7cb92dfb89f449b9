"""π ↔ a robot file's dynamics fields, for ``derive identify``: the bodies' known attachments,
and the file rewritten with identified inertial and drive values.

π is the generated modules' ``DYNAMIC_PARAMETERS`` layout (SI): per moving joint k the 10
standard parameters ``[m, m·cx, m·cy, m·cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`` of body k about
the origin of frame k (the frame joint k's row ends in), frame k's axes, body k lumping the
row's own body, the bodies of the fixed rows that follow it and, on the last, the ``[tool]``
payload; then per moving joint ``[Ia, fv, fcp, fcn]`` joint side.

The file's fields are per row: ``mass`` (kg), ``com`` (file length unit, frame k), ``inertia``
about the centre of mass (kg·unit², frame k's axes), and motor side ``motor_inertia`` Jm,
``viscous_friction`` B, ``coulomb_friction`` [Tc⁺, Tc⁻] with ``gear_ratio`` G, as
roboticstoolbox-python's ``Link``: Ia = G²·Jm, fv = G²·B, fcp = |G|·Tc⁺, fcn = |G|·Tc⁻.

Identification writes only the moving rows' own bodies and drives: the fixed rows' bodies and
the payload are kept as the file gives them (they are known parts, e.g. a gripper), and the
row's own body is body k minus them (:func:`attached_parameters`). G is kept (the file's, or
1 where it gives none), so Jm = Ia/G², B = fv/G², Tc± = fc±/|G|. Everything else of the file —
name, geometry, limits, parameters — is copied as its TOML data (comments are not kept; a
header says where the file came from). Only robot files (TOML) are rewritten: a URDF is
refused (:func:`check_rewritable`), since derive has no URDF writer for identified values and
a joint-form TOML copy of a URDF's chain would not keep the URDF's own structure.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from importlib import resources
from typing import Any

import numpy as np
import sympy as sp

from derive.model.robot import (
    MAX_FILE_BYTES,
    Body,
    Convention,
    Joint,
    Placement,
    Robot,
    RobotFileError,
    read_regular_file,
)
from derive.studies.identify_physical import BODY_SIZE, DRIVE_SIZE, INERTIA_ENTRIES, inertia_matrix

METRES_PER_UNIT = {"m": 1.0, "cm": 0.01, "mm": 0.001}


def metres_per_unit(robot: Robot) -> float:
    """The file's length unit in metres (m, cm, mm; other units have no dynamics)."""
    try:
        return METRES_PER_UNIT[robot.length_unit]
    except KeyError:
        raise RobotFileError(f"{robot.source.path}: length unit {robot.length_unit!r} has no SI "
                             "scale for dynamics; expected m, cm or mm") from None


def check_rewritable(robot: Robot) -> None:
    """Raise :class:`RobotFileError` unless ``robot`` came from a robot file (TOML)."""
    if robot.source.path.lower().endswith(".urdf"):
        raise RobotFileError(f"{robot.source.path}: derive identify writes a robot file (TOML) "
                             "with the identified values, and a URDF is not one; describe the "
                             "chain as a robot file (convention = \"joints\") to identify it")


def _number(value: sp.Expr, robot: Robot) -> float:
    defaults = {parameter.symbol: parameter.value for parameter in robot.parameters}
    return float(sp.sympify(value).xreplace(defaults))


def _matrix(matrix: sp.Matrix, robot: Robot) -> np.ndarray:
    return np.array([[_number(entry, robot) for entry in row] for row in matrix.tolist()])


def _rotation(axis: str, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    result = np.eye(4)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    result[i, i], result[i, j], result[j, i], result[j, j] = c, -s, s, c
    return result


def _translation(x: float, y: float, z: float) -> np.ndarray:
    result = np.eye(4)
    result[:3, 3] = (x, y, z)
    return result


def _placement(placement: Placement | None, robot: Robot) -> np.ndarray:
    """4×4 of Trans(xyz)·Rz(yaw)·Ry(pitch)·Rx(roll), file length unit; identity for None."""
    if placement is None:
        return np.eye(4)
    roll, pitch, yaw = (_number(value, robot) for value in placement.rpy)
    return (_translation(*(_number(value, robot) for value in placement.xyz))
            @ _rotation("z", yaw) @ _rotation("y", pitch) @ _rotation("x", roll))


def _fixed_transform(joint: Joint, robot: Robot) -> np.ndarray:
    """A fixed row's constant link transform (frame i−1 ← frame i), file length unit."""
    if robot.convention is Convention.JOINTS:
        return _placement(joint.origin, robot)
    theta, d, a, alpha = (_number(value, robot) for value in (joint.theta, joint.d, joint.a, joint.alpha))
    if robot.convention is Convention.STANDARD:
        return _rotation("z", theta) @ _translation(0, 0, d) @ _translation(a, 0, 0) @ _rotation("x", alpha)
    return _rotation("x", alpha) @ _translation(a, 0, 0) @ _rotation("z", theta) @ _translation(0, 0, d)


def standard_parameters(body: Body, pose: np.ndarray, robot: Robot) -> np.ndarray:
    """The 10 standard parameters (SI) of ``body`` placed by ``pose`` (4×4, file length unit:
    the body frame's pose in the frame the parameters are taken in)."""
    scale = metres_per_unit(robot)
    mass = _number(body.mass, robot)
    rotation, origin = pose[:3, :3], pose[:3, 3] * scale
    com = rotation @ np.array([_number(value, robot) for value in body.com]) * scale + origin
    central = rotation @ _matrix(body.inertia_matrix(), robot) @ rotation.T * scale**2
    about_origin = central + mass * (com @ com * np.eye(3) - np.outer(com, com))
    return np.array([mass, *(mass * com), *(about_origin[r, c] for r, c in INERTIA_ENTRIES)])


def attached_parameters(robot: Robot) -> np.ndarray:
    """(DOF, 10) SI: per moving body, the part the file's fixed rows after its row and (on the
    last) the ``[tool]`` payload contribute, in frame k — what identification keeps."""
    result = np.zeros((robot.dof, BODY_SIZE))
    moving = -1
    pose = np.eye(4)  # frame k ← the current row's frame
    for row, joint in enumerate(robot.joints):
        if joint.is_moving:
            moving += 1
            pose = np.eye(4)
            continue
        if moving < 0:
            continue  # rides on the base: not in π
        pose = pose @ _fixed_transform(joint, robot)
        if joint.body is not None:
            result[moving] += standard_parameters(joint.body, pose, robot)
        if row == len(robot.joints) - 1 and robot.payload is not None:
            result[moving] += standard_parameters(robot.payload, pose @ _placement(robot.tool, robot), robot)
    if robot.payload is not None and robot.joints[-1].is_moving:
        result[moving] += standard_parameters(robot.payload, _placement(robot.tool, robot), robot)
    return result


def gear_ratios(robot: Robot) -> np.ndarray:
    """(DOF,) the file's gear ratios G (1 where a joint gives none)."""
    return np.array([_number(joint.drive.gear_ratio, robot) for joint in robot.moving_joints])


def source_bytes(robot: Robot) -> bytes:
    """The robot file's bytes, checked unchanged since loading (its sha256)."""
    if robot.source.builtin:
        return (resources.files("derive") / "robots" / f"{robot.name}.toml").read_bytes()
    data = read_regular_file(robot.source.path, MAX_FILE_BYTES)
    if hashlib.sha256(data).hexdigest() != robot.source.sha256:
        raise RobotFileError(f"{robot.source.path}: the file changed since it was loaded; "
                             "run derive identify again")
    return data


def identified_robot_text(robot: Robot, pi: np.ndarray, header: str) -> str:
    """The robot file with the moving rows' bodies and drives of ``pi`` (P,), as TOML text.

    ``header`` becomes the leading comment (one line per line). Every body of ``pi`` minus
    :func:`attached_parameters` must have a positive mass (it is a physically consistent π).
    """
    check_rewritable(robot)
    document = tomllib.loads(source_bytes(robot).decode("utf-8"))
    scale = metres_per_unit(robot)
    attached = attached_parameters(robot)
    gears = gear_ratios(robot)
    count = robot.dof
    rows = [row for row, joint in zip(document["joints"], robot.joints, strict=True) if joint.is_moving]
    for k, row in enumerate(rows):
        own = pi[BODY_SIZE * k:BODY_SIZE * (k + 1)] - attached[k]
        mass = float(own[0])
        com = own[1:4] / mass
        central = inertia_matrix(own) - mass * (com @ com * np.eye(3) - np.outer(com, com))
        central_file = central / scale**2
        row["mass"] = mass
        row["com"] = [float(value) for value in com / scale]
        row["inertia"] = {key: float(central_file[r, c]) for key, (r, c) in
                          zip(("xx", "yy", "zz", "xy", "xz", "yz"),
                              ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)), strict=True)}
        ia, fv, fcp, fcn = pi[BODY_SIZE * count + DRIVE_SIZE * k:BODY_SIZE * count + DRIVE_SIZE * (k + 1)]
        gear = gears[k]
        row["motor_inertia"] = float(ia / gear**2)
        row["viscous_friction"] = float(fv / gear**2)
        row["coulomb_friction"] = [float(fcp / abs(gear)), float(fcn / abs(gear))]
    comment = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    return comment + toml_text(document)


def toml_text(document: dict[str, Any]) -> str:
    """TOML for a robot file's data: top-level values, then tables, then arrays of tables
    (``[[joints]]``); nested tables are written inline, as robot files write them."""
    lines = []
    tables = {key: value for key, value in document.items() if isinstance(value, dict)}
    arrays = {key: value for key, value in document.items()
              if isinstance(value, list) and value and all(isinstance(item, dict) for item in value)}
    for key, value in document.items():
        if key not in tables and key not in arrays:
            lines.append(f"{_key(key)} = {_value(value)}")
    for key, table in tables.items():
        lines += ["", f"[{_key(key)}]", *(f"{_key(k)} = {_value(v)}" for k, v in table.items())]
    for key, items in arrays.items():
        for item in items:
            lines += ["", f"[[{_key(key)}]]", *(f"{_key(k)} = {_value(v)}" for k, v in item.items())]
    return "\n".join(lines) + "\n"


def _key(key: str) -> str:
    return key if key and all(c.isascii() and (c.isalnum() or c in "_-") for c in key) else json.dumps(key)


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"cannot write the non-finite number {value} to a robot file")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(_value(item) for item in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"no TOML form for {type(value).__name__}")
