"""Where each robot of an output tree came from: the manifest's ``origin`` of a robot, and the
robots a ``derive generate`` or ``--check`` without ROBOT works on (the tree's own, from
their own sources).

An origin is ``{"builtin": name, "parametric": bool}`` or ``{"file": path, "base": link or
null, "tip": link or null, "parametric": bool}`` (the path as it was given, relative to the
folder derive ran in, as in the files' ``Regenerate:`` lines); the entry's ``sha256`` is the
source's. A manifest of an earlier derive has no origins: an entry whose name and source are
a built-in's (``derive/robots/<name>.toml``) is taken as that built-in, with a note; any
other needs its robot named on the command line.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from derive.model.robot import (
    Robot,
    RobotFileError,
    builtin_robot_names,
    load_robot,
    with_length_parameters,
)
from derive.model.text import escaped
from derive.output.manifest import MANIFEST, UsageError


def recorded_robots(robots: Mapping[str, dict], shown: Path,
                    note: Callable[[str], None] | None = None) -> list[Robot]:
    """The robots of a manifest's ``robots`` table, each loaded from its origin (a built-in,
    or its file with its ``--base``/``--tip``, made ``--parametric`` again where it was).

    ``shown`` is the output folder as the user named it; ``note`` receives the line saying
    that an earlier derive's entries were taken as built-ins.

    Raises:
        UsageError: an entry has no origin and is not a built-in's, its file is gone, or the
            file now names another robot.
    """
    loaded, assumed = [], []
    for name, entry in robots.items():
        origin = entry.get("origin")
        if origin is None:
            origin = _earlier_origin(name, entry, shown)
            assumed.append(name)
        loaded.append(_robot_of(name, origin, shown))
    if assumed and note is not None:
        note(f"{shown / MANIFEST} is an earlier derive's and records no origin of "
             f"{', '.join(assumed)}: taken as the built-in robots of those names")
    return loaded


def _earlier_origin(name: str, entry: dict, shown: Path) -> dict[str, Any]:
    """The origin of an entry an earlier derive wrote: the built-in whose name and file it has."""
    if name in builtin_robot_names() and entry["source"] == f"derive/robots/{name}.toml":
        return {"builtin": name, "parametric": False}
    raise UsageError(f"{shown / MANIFEST} is an earlier derive's and does not record how the robot "
                     f"{name} was loaded (from {escaped(entry['source'])}); name it: derive "
                     f"generate ROBOT [--base LINK] [--tip LINK] --out {escaped(str(shown))}")


def _robot_of(name: str, origin: dict[str, Any], shown: Path) -> Robot:
    where = f"{shown / MANIFEST}: robot {name}"
    if "builtin" in origin:
        if origin["builtin"] not in builtin_robot_names():
            raise UsageError(f"{where}: derive has no built-in robot {origin['builtin']} any more; "
                             "name a robot file on the command line")
        robot = load_robot(origin["builtin"])
    else:
        path = Path(origin["file"])
        if not path.exists() and not path.is_symlink():
            raise UsageError(f"{where} was generated from {escaped(origin['file'])}, which is not "
                             "there; run derive in the folder it was generated from, or name the "
                             "robot's file on the command line")
        robot = load_robot(path, base=origin["base"], tip=origin["tip"])
    if origin["parametric"]:
        robot = with_length_parameters(robot)
    if robot.name != name:
        raise RobotFileError(f"{escaped(robot.source.path)}: the file now names its robot "
                             f"{robot.name}, not {name} as {shown / MANIFEST} records; name the "
                             "file on the command line")
    return robot
