"""Loading robots: a built-in name, a robot file (TOML) or a URDF → a validated ``Robot``.

The face of the model stage: what other stages import from here is re-exported from the
modules that define it (records, names, the reader, ``derive show``'s description).
"""

from __future__ import annotations

import codecs
import dataclasses
import difflib
import hashlib
import os
import stat
import tomllib
from importlib import resources
from pathlib import Path

from derive.model.describe import describe_robot
from derive.model.dh_lengths import DhLength, dh_lengths, with_length_parameters
from derive.model.names import (
    GENERATED_NAMES,
    GREEK_LETTERS,
    IDENTIFIER,
    LATEX_SYMBOL,
    ROBOT_NAME,
    default_latex,
)
from derive.model.records import (
    AngleUnit,
    Body,
    Convention,
    Drive,
    Joint,
    JointType,
    Parameter,
    Placement,
    Robot,
    RobotFileError,
    Source,
    without_inertial_data,
)
from derive.model.snapping import SNAP_STEPS, SNAP_TOLERANCE
from derive.model.text import escaped, one_line, shown
from derive.model.toml_reader import MAX_JOINTS, read_document, refuse_shared_symbols

__all__ = [
    "GENERATED_NAMES", "GREEK_LETTERS", "IDENTIFIER", "LATEX_SYMBOL", "MAX_FILE_BYTES", "MAX_JOINTS",
    "ROBOT_NAME", "SNAP_STEPS", "SNAP_TOLERANCE", "AngleUnit", "Body", "Convention", "Drive",
    "FileKindError", "Joint", "JointType", "Parameter", "Placement", "Robot", "RobotFileError",
    "Source", "builtin_robot_names", "default_latex", "describe_robot", "dh_lengths", "DhLength",
    "load_robot", "parse_robot", "parse_urdf", "read_regular_file", "unknown_robot_message",
    "with_length_parameters", "without_inertial_data",
]

MAX_FILE_BYTES = 1 << 20


def builtin_robot_names() -> tuple[str, ...]:
    """Names of the robot files shipped in ``derive/robots/``, sorted."""
    folder = resources.files("derive") / "robots"
    return tuple(
        sorted(entry.name[:-5] for entry in folder.iterdir() if entry.name.endswith(".toml"))
    )


def load_robot(name_or_path: str | Path, *, base: str | None = None,
               tip: str | None = None) -> Robot:
    """Load a built-in robot by name (``"denso_hsr"``), a robot file or a URDF by path.

    ``base`` and ``tip`` choose a URDF's chain by link name (default: the root link and the
    only leaf); they are refused for a robot file, whose table is the chain.

    Raises:
        RobotFileError: the file is missing, not a regular file (a FIFO, device or folder),
            too large, not TOML or not a valid robot.
    """
    text = str(name_or_path)
    is_urdf = text.lower().endswith(".urdf")
    shown_path = escaped(text, None)
    if (base is not None or tip is not None) and not is_urdf:
        raise RobotFileError(f"{shown_path}: --base and --tip choose the chain of a URDF (a .urdf "
                             "file); a robot file's table is its chain")
    if isinstance(name_or_path, str) and text in builtin_robot_names():
        resource = resources.files("derive") / "robots" / f"{text}.toml"
        return parse_robot(resource.read_bytes(), f"derive/robots/{text}.toml", builtin=True)
    path = Path(name_or_path)
    if not path.exists() and not path.is_symlink():
        raise RobotFileError(unknown_robot_message(text))
    try:
        data = read_regular_file(path, MAX_FILE_BYTES)
    except OSError as error:
        raise RobotFileError(f"{shown_path}: cannot read the robot file ({error.strerror})") from None
    except FileKindError as error:
        raise RobotFileError(f"{shown_path}: expected a robot file (a regular file), found {error}") from None
    if len(data) > MAX_FILE_BYTES:
        raise RobotFileError(f"{shown_path}: expected a robot file of at most {MAX_FILE_BYTES} bytes, "
                             "got more")
    if is_urdf:
        return parse_urdf(data, str(path), base=base, tip=tip)
    return parse_robot(data, str(path), builtin=False)


def unknown_robot_message(text: str) -> str:
    """One line for a name that is neither a built-in robot nor a file: the closest
    built-in name (case, spaces and a ``.toml`` suffix ignored), then all of them."""
    names = builtin_robot_names()
    label = text if text == text.strip() and text.isprintable() else shown(text)
    key = Path(text.strip()).name.lower().removesuffix(".toml")
    close = difflib.get_close_matches(key, names, n=1, cutoff=0.6)
    suggestion = f"did you mean {close[0]}? " if close else ""
    return (f"{label}: no built-in robot and no file of that name; {suggestion}"
            "built-in robots: " + ", ".join(names))


def parse_urdf(data: bytes, path: str, *, base: str | None = None, tip: str | None = None) -> Robot:
    """The robot of a URDF's chain from ``base`` to ``tip`` (see :mod:`derive.model.urdf_input`)."""
    from derive.model.urdf_input import UrdfInputError, urdf_document

    try:
        document, notes, links = urdf_document(data, path, base=base, tip=tip)
    except UrdfInputError as error:
        raise RobotFileError(str(error)) from None
    source = Source(path=path, sha256=hashlib.sha256(data).hexdigest(), builtin=False,
                    base=base, tip=tip)
    robot = read_document(document, source, notes)
    return dataclasses.replace(robot, joints=tuple(
        dataclasses.replace(joint, link=link) for joint, link in zip(robot.joints, links, strict=True)))


class FileKindError(ValueError):
    """A file that must be read is a folder, FIFO, device or socket (the message says which)."""


def read_regular_file(path: str | Path, limit: int, *, follow_symlinks: bool = True) -> bytes:
    """At most ``limit + 1`` bytes of ``path``, which must be a regular file.

    The file is opened without blocking (a FIFO is refused, not waited on) and its type is
    taken from ``fstat`` of the opened file, so a device such as ``/dev/zero`` is refused and
    a file growing meanwhile cannot exhaust memory; more than ``limit`` bytes returned means
    the file is larger than ``limit``. With ``follow_symlinks=False`` a symbolic link as the
    last component fails with ``ELOOP``.

    Raises:
        OSError: the file cannot be opened or read.
        FileKindError: it is not a regular file.
    """
    flags = os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC | (0 if follow_symlinks else os.O_NOFOLLOW)
    descriptor = os.open(path, flags)
    try:
        mode = os.fstat(descriptor).st_mode
        if not stat.S_ISREG(mode):
            raise FileKindError(_file_kind(mode))
        with open(descriptor, "rb", closefd=False) as stream:
            return stream.read(limit + 1)
    finally:
        os.close(descriptor)


def _file_kind(mode: int) -> str:
    kinds = {stat.S_ISDIR: "a folder", stat.S_ISFIFO: "a FIFO (named pipe)",
             stat.S_ISCHR: "a character device", stat.S_ISBLK: "a block device",
             stat.S_ISSOCK: "a socket"}
    return next((kind for test, kind in kinds.items() if test(mode)), "a special file")


# What tomllib says where a field holds an unquoted expression (alpha = pi/2, a = 1 + 2).
_UNQUOTED_EXPRESSION = ("Invalid value", "Expected newline or end of document after a statement")


def _toml_hint(error: tomllib.TOMLDecodeError) -> str:
    """The reminder that expressions are strings, for the errors an unquoted one gives."""
    if str(error).startswith(_UNQUOTED_EXPRESSION):
        return '; an expression is written as a quoted string, e.g. alpha = "pi/2"'
    return ""


def parse_robot(data: bytes, path: str, *, builtin: bool = False) -> Robot:
    """Validate the bytes of a robot file; ``path`` is only used in messages and headers.

    A file that starts with a UTF-8 byte-order mark is refused with a message saying so
    (TOML has no BOM; an editor that adds one can save without it).
    """
    shown_path = escaped(path, None)
    if len(data) > MAX_FILE_BYTES:
        raise RobotFileError(
            f"{shown_path}: expected a robot file of at most {MAX_FILE_BYTES} bytes, got {len(data)}"
        )
    if data.startswith(codecs.BOM_UTF8):
        raise RobotFileError(
            f"{shown_path}: the file starts with a UTF-8 byte-order mark (BOM), which TOML does not "
            "allow; save the file as UTF-8 without BOM"
        )
    try:
        document = tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise RobotFileError(f"{shown_path}: expected UTF-8 text") from None
    except tomllib.TOMLDecodeError as error:
        raise RobotFileError(f"{shown_path}: not valid TOML ({one_line(error)}){_toml_hint(error)}"
                             ) from None
    except RecursionError:
        raise RobotFileError(f"{shown_path}: not valid TOML (nested too deeply)") from None
    source = Source(path=path, sha256=hashlib.sha256(data).hexdigest(), builtin=builtin)
    robot = read_document(document, source)
    refuse_shared_symbols(robot)
    return robot
