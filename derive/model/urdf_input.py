"""URDF files → the joint form of a robot file (a TOML document), read like any robot file.

A URDF is untrusted input like a TOML file. Its bytes are first parsed by ``defusedxml``,
which refuses document type declarations (so no entity expansion — "billion laughs" — and no
external entities); the element tree must stay within ``MAX_DEPTH`` levels and
``MAX_ELEMENTS`` elements. Only then does the maintained ROS parser ``urdf_parser_py`` read
the model. The serial chain from ``base`` (default: the root link) to ``tip`` (default: the
only leaf) becomes rows of the joint form (``convention = "joints"``): each URDF joint's
origin and axis, its limits (position, velocity, effort) and its child link's inertial
(centre of mass and tensor turned into the link frame). Fixed joints stay fixed rows;
``continuous`` is revolute without limits; ``floating``, ``planar`` and ``mimic`` joints are
refused (a ``<mimic>`` on a fixed joint, meaningless, is ignored with a note). Meshes, visuals and collisions are ignored. The links and joints must form one tree
(one root, each link the child of at most one joint, every link reached from the root, unique
names). Joint names become robot-file names: characters other than letters, digits and ``_``
become ``_``, a name is cut to 32 characters, and a Python keyword or builtin, one of derive's
own names or a name taken already gets a trailing ``_`` (or ``_2``, ``_3``, ...); every rename
is noted. Each link's mass must be >= 0 and its inertia physical (positive semi-definite, the
principal moments satisfying the triangle inequality), as in a robot file. Names with control
characters, a NaN, reversed or negative limit and numbers that only Python reads ("1_000")
are refused.

Angles written as decimals (1.5707963, 3.14159) near a multiple of π/12 are snapped to it
(:mod:`derive.model.snapping`), so closed forms stay exact (cos(π/2) is 0); every snap that
changes the written value by more than rounding is reported in the robot's notes. The document then
goes through the same validation as a TOML file (:func:`derive.model.toml_reader.read_document`).
"""

from __future__ import annotations

import contextlib
import io
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any
from xml.etree import ElementTree

import defusedxml.ElementTree as SafeElementTree
import numpy as np
from defusedxml import DefusedXmlException

from derive.model.bodies import inertia_problem
from derive.model.names import MAX_NAME, name_problem
from derive.model.snapping import snap, snapped_double
from derive.model.text import code_point, control_character, escaped, listed, one_line, shown

MAX_DEPTH = 64
MAX_ELEMENTS = 100_000
_MOVING_TYPES = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic"}
# The number attributes derive reads, by element; each must be written as a decimal number.
_NUMBER_ATTRIBUTES = {"origin": ("xyz", "rpy"), "axis": ("xyz",),
                      "limit": ("lower", "upper", "effort", "velocity"), "mass": ("value",),
                      "inertia": ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
_DECIMAL = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:inf|infinity|nan)",
                      re.ASCII | re.IGNORECASE)


class UrdfInputError(ValueError):
    """The URDF is unsafe, malformed or not a serial chain derive can read."""


def urdf_document(data: bytes, path: str, *, base: str | None = None,
                  tip: str | None = None) -> tuple[dict[str, Any], list[str], list[str]]:
    """The joint-form robot document of a URDF's chain from ``base`` to ``tip``, notes, and
    the chain's links (row i's child link, which carries frame i).

    Args:
        data: the URDF's bytes (already bounded in size by the caller).
        path: the file's display path, for messages.
        base, tip: link names; default the root link and the single leaf.

    Returns:
        (document, notes, links): a TOML-like dict for
        :func:`derive.model.toml_reader.read_document` (lengths in m, angles in rad), the lines
        describing what was snapped, renamed or merged, and the URDF name of each row's link.

    Raises:
        UrdfInputError: with one line saying what is wrong and where.
    """
    path = escaped(path, None)
    model = _model(data, path)
    chain = _chain(model, path, base, tip)
    notes: list[str] = []
    names = _joint_names([joint.name for joint in chain], path, notes)
    following = [joint.child for joint in chain[1:]] + [None]
    rows = [_row(model, joint, name, after, path, notes)
            for joint, name, after in zip(chain, names, following, strict=True)]
    if not any(row["type"] != "fixed" for row in rows):
        raise UrdfInputError(f"{path}: the chain {escaped(chain[0].parent)} -> "
                             f"{escaped(chain[-1].child)} has no revolute, continuous or "
                             "prismatic joint")
    document = {
        "name": _robot_name(model.name),
        "title": (model.name or "URDF robot")[:200],
        "convention": "joints",
        "angle_unit": "rad",
        "length_unit": "m",
        "joints": rows,
    }
    return (document, [note.removeprefix(f"{path}: ") for note in notes],
            [joint.child for joint in chain])


@dataclass(frozen=True)
class UrdfChain:
    """A URDF's chain as written in the file: row i of the robot is URDF joint
    ``joints[i]``, whose child link ``links[i]`` carries frame i; ``base`` is frame 0.
    ``snapped`` counts the chain's origin angles that derive reads as another double."""

    base: str
    joints: tuple[str, ...]
    links: tuple[str, ...]
    snapped: int


def urdf_chain(data: bytes, path: str, *, base: str | None = None,
               tip: str | None = None) -> UrdfChain:
    """The URDF names of the chain :func:`urdf_document` reads (same checks, same errors)."""
    path = escaped(path, None)
    chain = _chain(_model(data, path), path, base, tip)
    angles = [float(value) for joint in chain
              if joint.origin is not None and joint.origin.rpy is not None
              for value in joint.origin.rpy]
    snapped = sum(snapped_double(angle) != angle for angle in angles)
    return UrdfChain(base=chain[0].parent, joints=tuple(joint.name for joint in chain),
                     links=tuple(joint.child for joint in chain), snapped=snapped)


def snapped_text(data: bytes, path: str, chain: UrdfChain) -> str:
    """The URDF as text with the origin angles of the chain's joints written as derive reads
    them (a snapped k·π/12 as its double); everything else as in the file (comments dropped).
    For an oracle that must read the chain exactly as derive does."""
    path = escaped(path, None)
    root = SafeElementTree.fromstring(_safe_text(data, path))
    names = set(chain.joints)
    for joint in root.findall("joint"):
        origin = joint.find("origin")
        if joint.get("name") in names and origin is not None and origin.get("rpy"):
            angles = [float(value) for value in origin.get("rpy", "").split()]
            origin.set("rpy", " ".join(repr(snapped_double(angle)) for angle in angles))
    return ElementTree.tostring(root, encoding="unicode")


def _model(data: bytes, path: str) -> Any:
    """urdf_parser_py's model of a URDF that passed :func:`_safe_text` and :func:`_tree`."""
    text = _safe_text(data, path)
    from urdf_parser_py.urdf import URDF  # imported here: only URDF users need it

    try:
        model = _quietly(lambda: URDF.from_xml_string(text))
    except Exception as error:  # the parser raises bare Exceptions and ParseErrors
        raise UrdfInputError(f"{path}: not a valid URDF ({one_line(error)})") from None
    _tree(model, path)
    return model


def _safe_text(data: bytes, path: str) -> str:
    """The URDF as text once defusedxml has accepted it within the size bounds."""
    try:
        text = data.decode("utf-8-sig")  # XML allows a byte-order mark
    except UnicodeDecodeError:
        raise UrdfInputError(f"{path}: expected UTF-8 text") from None
    try:
        root = SafeElementTree.fromstring(text, forbid_dtd=True, forbid_entities=True,
                                          forbid_external=True)
    except DefusedXmlException as error:
        raise UrdfInputError(f"{path}: refused unsafe XML ({type(error).__name__}: a document "
                             "type declaration, entity or external reference)") from None
    except SafeElementTree.ParseError as error:
        raise UrdfInputError(f"{path}: not well-formed XML ({one_line(error)})") from None
    count = 0
    stack = [(root, 1)]
    while stack:
        element, depth = stack.pop()
        count += 1
        if depth > MAX_DEPTH or count > MAX_ELEMENTS:
            raise UrdfInputError(f"{path}: expected at most {MAX_DEPTH} levels and "
                                 f"{MAX_ELEMENTS} elements of XML")
        stack.extend((child, depth + 1) for child in element)
    if root.tag != "robot":
        raise UrdfInputError(f"{path}: expected a <robot> element at the top, got "
                             f"<{escaped(root.tag)}>")
    _refuse_python_numbers(root, path)
    return text


def _refuse_python_numbers(root: Any, path: str) -> None:
    """Refuse a number attribute that Python's float() reads but is no decimal number
    ("1_000", "١٢"): urdf_parser_py would take it, the ROS parsers do not."""
    for element in root:
        owner = f"{element.tag} {shown(element.get('name', ''))}"
        for part in element.iter():
            for attribute in _NUMBER_ATTRIBUTES.get(part.tag, ()):
                for token in part.get(attribute, "").split():
                    if not _DECIMAL.fullmatch(token):
                        raise UrdfInputError(f"{path}: {owner}: <{part.tag}> {attribute}: "
                                             f"expected decimal numbers, got {shown(token)}")


def _tree(model: Any, path: str) -> None:
    """Refuse links and joints that are not one tree with unique names, and control
    characters in the robot's, links' and joints' names (they reach headers and messages)."""
    _refuse_control_characters("robot", model.name or "", path)
    for kind, items in (("link", model.links), ("joint", model.joints)):
        seen: set[str] = set()
        for item in items:
            _refuse_control_characters(kind, item.name, path)
            if item.name in seen:
                raise UrdfInputError(f"{path}: expected unique {kind} names, {shown(item.name)} "
                                     "appears twice")
            seen.add(item.name)
    links = {link.name for link in model.links}
    parents: dict[str, str] = {}
    for joint in model.joints:
        for role, link in (("parent", joint.parent), ("child", joint.child)):
            if link not in links:
                raise UrdfInputError(f"{path}: joint {shown(joint.name)}: {role} link {shown(link)} is "
                                     "not a link of the URDF")
        if joint.child in parents:
            raise UrdfInputError(f"{path}: link {shown(joint.child)} is the child of two joints "
                                 f"({shown(parents[joint.child])}, {shown(joint.name)}); expected a tree")
        parents[joint.child] = joint.name
    roots = sorted(links - set(parents))
    if len(roots) != 1:
        raise UrdfInputError(f"{path}: expected one root link, found "
                             f"{listed(roots) if roots else 'none (the joints form a cycle)'}")
    children: dict[str, list[str]] = {}
    for joint in model.joints:
        children.setdefault(joint.parent, []).append(joint.child)
    reached, stack = set(), [roots[0]]
    while stack:
        link = stack.pop()
        reached.add(link)
        stack.extend(children.get(link, []))
    if reached != links:
        raise UrdfInputError(f"{path}: links {listed(sorted(links - reached))} are not "
                             f"connected to the root link {shown(roots[0])} (the joints form a cycle)")


def _refuse_control_characters(kind: str, name: str, path: str) -> None:
    char = control_character(name)
    if char is not None:
        raise UrdfInputError(f"{path}: {kind} {shown(name)}: expected a name without control "
                             f"characters, got {code_point(char)}")


def _chain(model: Any, path: str, base: str | None, tip: str | None) -> list[Any]:
    """The URDF joints from ``base`` to ``tip``, in order (``model`` is a tree)."""
    links = {link.name for link in model.links}
    parent_joint = {joint.child: joint for joint in model.joints}
    children = {joint.parent for joint in model.joints}
    for name, role in ((base, "--base"), (tip, "--tip")):
        if name is not None and (not name or control_character(name)):
            raise UrdfInputError(f"{path}: {role} {shown(name)}: expected a link name (not empty, "
                                 "without control characters)")
    base = model.get_root() if base is None else base
    leaves = sorted(links - children)
    for name, role in ((base, "--base"), (tip, "--tip")):
        if name is not None and name not in links:
            raise UrdfInputError(f"{path}: {role} {shown(name)} is not a link of the URDF; links: "
                                 + listed(sorted(links)))
    if tip is None:
        if len(leaves) != 1:
            raise UrdfInputError(f"{path}: the URDF has {len(leaves)} leaf links "
                                 f"({listed(leaves)}); choose the chain's end with --tip")
        tip = leaves[0]
    chain = []
    link = tip
    while link != base:
        if link not in parent_joint:
            raise UrdfInputError(f"{path}: link {shown(tip)} is not below link {shown(base)}")
        joint = parent_joint[link]
        chain.append(joint)
        link = joint.parent
    chain.reverse()
    if not chain:
        raise UrdfInputError(f"{path}: --base and --tip name the same link {shown(base)}")
    return chain


def _row(model: Any, joint: Any, name: str, chain_child: str | None, path: str,
         notes: list[str]) -> dict[str, Any]:
    """One row of the joint form, called ``name``, for a URDF joint and the body of its child
    link (``chain_child``: the link after it on the chain, None for the last row)."""
    where = f"{path}: joint {shown(joint.name)}"
    if joint.type not in (*_MOVING_TYPES, "fixed"):
        raise UrdfInputError(f"{where}: a {escaped(joint.type)} joint cannot be part of a serial chain; "
                             "expected revolute, continuous, prismatic or fixed")
    if joint.mimic is not None and joint.type == "fixed":
        notes.append(f"{where}: a fixed joint, so its <mimic> of joint {shown(joint.mimic.joint)} "
                     "is ignored")
    elif joint.mimic is not None:
        raise UrdfInputError(f"{where}: mimics joint {shown(joint.mimic.joint)}; mimic joints "
                             "are not supported (end the chain before it with --tip)")
    kind = _MOVING_TYPES.get(joint.type, "fixed")
    xyz, rpy = _origin(joint.origin, f"{where}: origin", notes)
    row: dict[str, Any] = {"name": name, "type": kind,
                           "origin": {"xyz": xyz, "rpy": rpy}}
    if kind != "fixed":
        axis = [float(value) for value in (joint.axis if joint.axis is not None else (1, 0, 0))]
        row["axis"] = [_finite(value, f"{where}: axis") for value in axis]
        if math.hypot(*axis) < 1e-9:
            raise UrdfInputError(f"{where}: axis: expected a non-zero direction, got "
                                 + " ".join(map(repr, axis)))
        if joint.limit is not None:
            row.update(_limits(joint.limit, joint.type == "continuous", f"{where}: limit"))
    row.update(_body(model, joint.child, chain_child, path, notes))
    return row


def _limits(limit: Any, continuous: bool, where: str) -> dict[str, Any]:
    """The limits, velocity_limit and effort_limit fields of a moving joint's <limit>. Equal
    lower and upper (both 0 when not written) and a continuous joint's are no position
    limits; a zero velocity or effort is no limit. NaN, lower > upper and negative velocity or
    effort are refused."""
    fields: dict[str, Any] = {}
    if not continuous and limit.lower is not None and limit.upper is not None:
        lower, upper = (_finite(float(value), f"{where} {key}")
                        for key, value in (("lower", limit.lower), ("upper", limit.upper)))
        if lower > upper:
            raise UrdfInputError(f"{where}: expected lower <= upper, got lower {lower!r} > "
                                 f"upper {upper!r}")
        if lower < upper:
            fields["limits"] = [lower, upper]
    for key, field, raw in (("velocity", "velocity_limit", limit.velocity),
                            ("effort", "effort_limit", limit.effort)):
        value = None if raw is None else _finite(float(raw), f"{where} {key}")
        if value is not None and value < 0:
            raise UrdfInputError(f"{where} {key}: expected a value >= 0, got {value!r}")
        if value:
            fields[field] = value
    return fields


def _origin(origin: Any, where: str, notes: list[str]) -> tuple[list[float], list[Any]]:
    """xyz (m) and rpy (rad, snapped multiples of π/12 as text like "pi/2")."""
    xyz = [0.0, 0.0, 0.0] if origin is None or origin.xyz is None else list(origin.xyz)
    rpy = [0.0, 0.0, 0.0] if origin is None or origin.rpy is None else list(origin.rpy)
    return ([_finite(float(value), where) for value in xyz],
            [_snapped(_finite(float(value), where), where, notes) for value in rpy])


def _snapped(angle: float, where: str, notes: list[str]) -> float | str:
    """``angle`` (rad), or the multiple of π/12 it snaps to as text ("pi/2"), noted."""
    found = snap(angle)
    if found is None:
        return angle
    if found.noted:
        notes.append(f"{where}: angle {angle!r} snapped to {found.text}")
    return found.text


def _body(model: Any, link_name: str, chain_child: str | None, where: str,
          notes: list[str]) -> dict[str, Any]:
    """mass, com and inertia (about the com, link-frame axes) of a chain link with every link
    hanging off the chain below it merged in rigidly, at its zero configuration (as a model
    with those joints locked at 0 has it: a gripper's fingers, a sensor). ``chain_child`` is
    the next link of the chain, whose subtree is not merged. {} when there is no mass."""
    merged, parts = [], []
    stack = [(link_name, np.eye(4))]
    while stack:
        name, pose = stack.pop()
        part = _inertial(model.link_map[name], f"{where}: link {shown(name)}")
        if part is not None:
            mass, com, tensor = part
            parts.append((mass, pose[:3, :3] @ com + pose[:3, 3], pose[:3, :3] @ tensor @ pose[:3, :3].T))
            if name != link_name:
                merged.append(name)
        for joint in model.joints:
            if joint.parent == name and joint.child != chain_child:
                stack.append((joint.child, pose @ _origin_matrix(joint.origin, where)))
    if merged:
        notes.append(f"{where}: link {shown(link_name)} carries the links off the chain below it, "
                     f"merged at their zero position: {', '.join(sorted(merged))}")
    total = sum(mass for mass, _, _ in parts)
    if total == 0:
        return {}
    centre = sum(mass * com for mass, com, _ in parts) / total
    inertia = sum(tensor + mass * (float(offset @ offset) * np.eye(3) - np.outer(offset, offset))
                  for mass, com, tensor in parts for offset in [com - centre])
    keys = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}
    return {"mass": float(total), "com": [float(value) for value in centre],
            "inertia": {key: float(inertia[i, j]) for key, (i, j) in keys.items()}}


def _inertial(link: Any, where: str) -> tuple[float, np.ndarray, np.ndarray] | None:
    """(mass kg, com m, tensor about the com in the link frame's axes kg·m²) or None."""
    inertial = link.inertial
    if inertial is None or inertial.mass is None or float(inertial.mass) == 0:
        return None
    pose = _origin_matrix(inertial.origin, f"{where}: inertial origin")
    tensor = np.zeros((3, 3))
    if inertial.inertia is not None:
        tensor = np.array(inertial.inertia.to_matrix(), dtype=float)
    for value in tensor.ravel():
        _finite(float(value), f"{where}: inertia")
    mass = _finite(float(inertial.mass), f"{where}: mass")
    if mass < 0:
        raise UrdfInputError(f"{where}: mass: expected a mass >= 0 kg, got {mass!r}")
    problem = inertia_problem(tensor, np.linalg.eigvalsh(tensor))
    if problem:
        raise UrdfInputError(f"{where}: inertia: {problem}")
    return mass, pose[:3, 3], pose[:3, :3] @ tensor @ pose[:3, :3].T


def _origin_matrix(origin: Any, where: str) -> np.ndarray:
    """4×4 of a URDF origin (identity when absent)."""
    xyz = [0.0, 0.0, 0.0] if origin is None or origin.xyz is None else list(origin.xyz)
    rpy = [0.0, 0.0, 0.0] if origin is None or origin.rpy is None else list(origin.rpy)
    matrix = np.eye(4)
    matrix[:3, :3] = _rpy_matrix(*(_finite(float(value), where) for value in rpy))
    matrix[:3, 3] = [_finite(float(value), where) for value in xyz]
    return matrix


def _rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rz(yaw)·Ry(pitch)·Rx(roll), as URDF composes rpy."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch),
                              math.sin(pitch), math.cos(yaw), math.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _finite(value: float, where: str) -> float:
    if not math.isfinite(value):
        raise UrdfInputError(f"{where}: expected a finite number, got {value!r}")
    return value


def _joint_names(names: list[str], path: str, notes: list[str]) -> list[str]:
    """Robot-file names for the chain's URDF joint names (see the module docstring); each
    rename is noted with its reason."""
    result: list[str] = []
    for name in names:
        cleaned = re.sub(r"[^A-Za-z0-9_]", "_", name) or "joint"
        if not cleaned[0].isalpha():
            cleaned = "j" + cleaned
        cleaned = cleaned[:MAX_NAME]
        reason = _problem(name) or ("the name of an earlier joint" if name in result else "")
        if not _problem(cleaned):
            candidate = cleaned
        else:
            candidate = cleaned = cleaned[:MAX_NAME - 1] + "_"
        count = 1
        while _problem(candidate) or candidate in result:
            count += 1
            stem = cleaned[:MAX_NAME - 1 - len(str(count))].rstrip("_")
            candidate = f"{stem}_{count}"
        if candidate != name:
            notes.append(f"{path}: joint {shown(name)} renamed {candidate} ({reason})")
        result.append(candidate)
    return result


def _problem(name: str) -> str:
    """Why ``name`` is not a robot-file joint name, or "" when it is one."""
    problem = name_problem(name)
    return "" if problem is None else problem.reason


def _robot_name(name: str | None) -> str:
    cleaned = re.sub(r"[^a-z0-9_]", "_", (name or "robot").lower())
    if not cleaned[0].isalpha():
        cleaned = "r" + cleaned
    return cleaned[:64]


def _quietly(build: Callable[[], Any]) -> Any:
    """Run the parser with its warnings about unknown tags silenced (they go to stderr)."""
    with contextlib.redirect_stderr(io.StringIO()):
        return build()
