"""Output: render every target of a robot into byte-stable text, write trees, check them.

Generation renders every file in memory first, so an error anywhere writes nothing; the
output folder is then rebuilt beside itself and swapped in whole, under a lock, and only
the files its ``MANIFEST.json`` lists are ever replaced or removed (the manifest is
validated; symbolic links in the tree are replaced or reported, never followed). Headers
name the source robot file, its sha256, the template and the regenerate command, and carry
no dates; versions go into ``MANIFEST.json`` only.
"""

from __future__ import annotations

import contextlib
import ctypes
import difflib
import errno
import fcntl
import hashlib
import json
import os
import re
import shlex
import shutil
import tempfile
import time
from collections.abc import Callable, Collection, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import jinja2
import sympy

from derive._version import __version__
from derive.codegen import TARGETS, CasadiCTarget, default_targets, header
from derive.codegen.casadi_c_target import C_STEM
from derive.codegen.latex_target import page_width
from derive.codegen.routine import prepared_routines
from derive.symbolic import budget
from derive.symbolic.dynamics import derive_dynamics
from derive.symbolic.kinematics import derive_kinematics
from derive.model.robot import (
    ROBOT_NAME,
    FileKindError,
    Robot,
    RobotFileError,
    builtin_robot_names,
    load_robot,
    read_regular_file,
)

MANIFEST = "MANIFEST.json"
PACKAGE_FILE = "__init__.py"
MAX_MANIFEST_BYTES = 16 << 20
MAX_COMPARED_BYTES = 64 << 20  # a file on disk larger than this is reported, not diffed
_SHA256 = re.compile(r"[0-9a-f]{64}\Z")
_FILE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*\Z")  # no "..", no hidden names


class UsageError(ValueError):
    """The request itself is wrong (e.g. an unknown target name)."""


PACKAGE_TEMPLATE = "package/__init__.py.jinja"


@dataclass(frozen=True)
class RenderedRobot:
    """The files of one robot, relative to the output folder (POSIX paths → text)."""

    robot: Robot
    files: dict[str, str]
    seconds: float
    latex_width: str | None = None  # the --latex-width of its LaTeX files; None: none rendered


def templates_folder() -> Path:
    """The jinja2 template folder: ``derive/templates`` in a wheel, ``templates/`` in a checkout."""
    package = Path(__file__).resolve().parents[1]
    installed = package / "templates"
    return installed if installed.is_dir() else package.parent / "templates"


def template_environment() -> jinja2.Environment:
    """Strict, whitespace-predictable jinja2 environment over :func:`templates_folder`."""
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(templates_folder()),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )


def render_robot(
    robot: Robot,
    environment: jinja2.Environment | None = None,
    targets: Sequence[str] | None = None,
    latex_width: str | None = None,
    *,
    out_option: str = "",
    progress: Callable[[str], None] | None = None,
) -> RenderedRobot:
    """Derive ``robot`` and render the given targets (default: the default ones) into memory,
    all within one derivation budget (:mod:`derive.symbolic.budget`); the LaTeX laid out for
    ``latex_width`` (a preset or a width in pt; default ``onecolumn``).

    ``out_option`` (e.g. ``" --out /tmp/x"``, see :func:`out_option`) is appended to each
    header's ``Regenerate:`` command, so that the command writes the file where it is going;
    ``progress`` receives one line per stage (``"panda: deriving dynamics"``).
    """
    width = page_width(latex_width).name
    started = time.perf_counter()
    environment = environment or template_environment()
    say = progress or (lambda line: None)
    with budget.derivation(robot):
        say(f"{robot.name}: deriving kinematics ({robot.dof} DOF)")
        kin = derive_kinematics(robot)
        if robot.has_dynamics:
            say(f"{robot.name}: deriving dynamics")
        dyn = derive_dynamics(kin) if robot.has_dynamics else None
        say(f"{robot.name}: preparing the routines (common subexpressions)")
        routines = prepared_routines(kin, dyn)
        files = {
            f"{robot.name}/__init__.py": environment.get_template(PACKAGE_TEMPLATE).render(
                header=_regenerating(header(robot, PACKAGE_TEMPLATE, "#"), out_option),
                docstring=f"Generated kinematics of the robot {robot.name}.",
            )
        }
        names = targets or default_targets()
        for name in names:
            say(f"{robot.name}: rendering {name}")
            options = {"width": width} if name == "latex" else {}
            regenerate = out_option + ("" if TARGETS[name].default else f" --targets {name}")
            for filename, text in TARGETS[name].render(kin, routines, environment, dyn,
                                                       **options).items():
                files[f"{robot.name}/{filename}"] = _regenerating(text, regenerate)
    return RenderedRobot(robot=robot, files=files, seconds=time.perf_counter() - started,
                         latex_width=width if "latex" in names else None)


REGENERATE = "Regenerate: derive generate "
HEADER_LINES = 8  # the header's lines, with room for a target's own note


def _regenerating(text: str, options: str) -> str:
    """``text`` with ``options`` appended to its header's ``Regenerate:`` command line."""
    if not options:
        return text
    lines = text.split("\n")
    for index, line in enumerate(lines[:HEADER_LINES]):
        if REGENERATE in line:
            lines[index] = line + options
            return "\n".join(lines)
    raise AssertionError(f"no '{REGENERATE}' line in the header of {lines[0]!r}")


def out_option(out_dir: str | Path) -> str:
    """The ``--out`` option that makes ``derive generate``, run from the current folder,
    write into ``out_dir`` again: empty for the default ``generated``, a path relative to
    the current folder when ``out_dir`` is inside it, else the absolute path (shell-quoted).
    """
    absolute = Path(os.path.abspath(out_dir))
    here = Path.cwd()
    if absolute == here / "generated":
        return ""
    shown = absolute.relative_to(here).as_posix() if absolute.is_relative_to(here) else str(absolute)
    shown = "".join(char if char.isprintable() else "?" for char in shown)
    return f" --out {shlex.quote(shown)}"


def import_generated(robot: Robot, target: str = "numpy") -> ModuleType:
    """Render one target of ``robot`` in memory and import it as a module (nothing is written).

    The module is exactly what ``derive generate`` would write for ``robot``; its name is
    ``derive_generated.<robot>.<file stem>``.
    """
    return import_targets(robot, [target])[target]


def import_targets(robot: Robot, targets: Sequence[str]) -> dict[str, ModuleType]:
    """:func:`import_generated` for several targets from one derivation: target → module."""
    filenames = {}
    for target in targets:
        (filenames[target],) = [artifact.filename for artifact in TARGETS[target].artifacts]
    files = render_robot(robot, targets=list(targets)).files
    modules = {}
    for target, filename in filenames.items():
        module = ModuleType(f"derive_generated.{robot.name}.{Path(filename).stem}")
        exec(compile(files[f"{robot.name}/{filename}"], f"<derive: {robot.name}/{filename}>",
                     "exec"), module.__dict__)
        modules[target] = module
    return modules


def render_tree(
    rendered: Sequence[RenderedRobot],
    previous: Mapping[str, dict],
    *,
    keep_other_files: bool = False,
    out_option: str = "",
) -> dict[str, str]:
    """All files of an output folder: the robots' files, the package file and the manifest.

    Robots listed in the ``previous`` manifest (its ``robots`` table) but not rendered now
    keep their entries; with ``keep_other_files`` (a subset of the targets was rendered) so
    do the rendered robots' other files. ``out_option`` ends the package file's command.
    """
    robots = dict(previous)
    files: dict[str, str] = {}
    for item in rendered:
        files.update(item.files)
        before = robots.get(item.robot.name, {})
        kept = before.get("files", {}) if keep_other_files else {}
        digests = {**kept, **{path: _sha256(text) for path, text in item.files.items()}}
        robots[item.robot.name] = {
            "source": item.robot.source.path,
            "sha256": item.robot.source.sha256,
            "files": dict(sorted(digests.items())),
        }
        width = item.latex_width or (before.get("latex_width") if keep_other_files else None)
        if width is not None:
            robots[item.robot.name]["latex_width"] = width
    files[PACKAGE_FILE] = (
        f"# DO NOT EDIT: generated by derive; regenerate with: derive generate{out_option}\n"
        '"""Kinematics modules generated by derive, one package per robot."""\n'
    )
    files[MANIFEST] = json.dumps(
        {
            "generator": {"derive": __version__, "sympy": sympy.__version__},
            "robots": {name: robots[name] for name in sorted(robots)},
        },
        indent=2,
        sort_keys=True,
        ensure_ascii=True,
    ) + "\n"
    return files


def generate(
    robots: str | Path | Robot | Iterable[str | Path | Robot] | None = None,
    out_dir: str | Path = "generated",
    *,
    targets: Sequence[str] | None = None,
    report: Callable[[str], None] | None = None,
    latex_width: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[Path]:
    """Derive and write every target of ``robots`` (default: every built-in robot).

    The destination is checked first (a foreign folder, or a file of the user's where derive
    would write, is refused before anything is derived); rendering runs next; then, holding
    the output folder's lock (see :func:`output_lock`),
    the manifest is read, the new tree built and swapped in, so concurrent runs into one
    folder take turns and keep each other's robots. Only files the manifest lists (and the
    package ``__init__.py`` and ``MANIFEST.json``) are ever replaced or removed.

    Args:
        robots: built-in names, robot-file or URDF paths, or loaded Robots; one, several, or
            None for all built-ins.
        out_dir: output folder; ``<out_dir>/<robot>/`` receives each robot's files. A symbolic
            link to a folder is written through: the files go into its target, the link stays.
        targets: target names (see ``derive.codegen.TARGETS``); default: the default targets.
        report: called with one summary line per robot (e.g. ``print``).
        latex_width: the column width the LaTeX is laid out for (``onecolumn``,
            ``twocolumn``, ``ieee`` or a width in pt); default: the width ``MANIFEST.json``
            records for the robot, else ``onecolumn``.
        progress: called with one line per robot and stage (deriving, rendering, writing).

    Returns:
        The paths written (under ``out_dir`` as given), sorted.

    Raises:
        UsageError: ``out_dir`` is not a derive output folder (non-empty without a valid
            ``MANIFEST.json``), a user's file is in the way, or its parent is not writable.
    """
    shown = Path(out_dir)
    out = output_folder(shown)
    loaded = _loaded_robots(robots, targets, latex_width)
    # Refuse a foreign folder or a user's file in the way before the slow part (both are
    # checked again under the lock below); the manifest also records the LaTeX widths.
    recorded = read_manifest(out, shown)
    listed = {path for entry in recorded.values() for path in entry["files"]}
    check_destination(out, shown, [path for robot in loaded for path in planned_files(robot, targets)],
                      owned=listed)
    option = out_option(shown)
    rendered = _render_all(loaded, targets, report, progress, option, latex_width, recorded)
    out.parent.mkdir(parents=True, exist_ok=True)
    with output_lock(out, shown, report=report):
        if progress is not None:
            progress(f"writing {shown}")
        previous = read_manifest(out, shown)
        files = render_tree(rendered, previous, keep_other_files=targets is not None,
                            out_option=option)
        listed = {path for entry in previous.values() for path in entry["files"]}
        # The default targets replace each robot's files (no stale file survives); a chosen
        # subset of targets only adds or overwrites its own files.
        replaced = [item.robot.name for item in rendered] if targets is None else []
        stale = [path for name in replaced for path in previous.get(name, {}).get("files", {})
                 if path not in files]
        write_tree(files, out, shown, owned={PACKAGE_FILE, MANIFEST, *listed}, removed=stale)
    return [shown / relative for relative in sorted(files)]


def check(
    robots: str | Path | Robot | Iterable[str | Path | Robot] | None = None,
    out_dir: str | Path = "generated",
    *,
    targets: Sequence[str] | None = None,
    report: Callable[[str], None] | None = None,
    latex_width: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[str]:
    """Compare a fresh rendering with ``out_dir`` without writing; returns the differences.

    Each difference is a unified diff or a one-line note (``missing:``, ``unexpected:``,
    ``symlink:``, ``not a regular file:``); an empty list means ``out_dir`` is up to date.
    Nothing is read through a symbolic link: a link in the tree is reported, not followed.
    Without ``latex_width`` each robot's LaTeX is rendered at the width the manifest records.
    """
    shown = Path(out_dir)
    out = output_folder(shown)
    loaded = _loaded_robots(robots, targets, latex_width)
    # Refuse a foreign folder before the slow part (read again below); it records the widths.
    recorded = read_manifest(out, shown)
    option = out_option(shown)
    rendered = _render_all(loaded, targets, report, progress, option, latex_width, recorded)
    problems: dict[str, None] = {}  # ordered, without repeats (one link hides several files)
    with output_lock(out, shown, shared=True) if out.parent.is_dir() else contextlib.nullcontext():
        previous = read_manifest(out, shown)
        expected = render_tree(rendered, previous, keep_other_files=targets is not None,
                               out_option=option)
        for path, text in sorted(expected.items()):
            problems.update(dict.fromkeys(_compare_file(out, shown, path, text)))
        for item in rendered if targets is None else ():
            problems.update(dict.fromkeys(_unexpected_files(out, shown, item.robot.name, expected)))
    return list(problems)


def planned_files(robot: Robot, targets: Sequence[str] | None = None) -> list[str]:
    """The paths (relative to the output folder) that rendering ``robot`` will produce,
    known before anything is derived."""
    names = [PACKAGE_FILE]
    for name in targets or default_targets():
        target = TARGETS[name]
        if isinstance(target, CasadiCTarget):
            names += [f"{C_STEM}.c", f"{C_STEM}.h"]
        else:
            names += [artifact.filename for artifact in target.artifacts]
    return [f"{robot.name}/{filename}" for filename in names]


def check_destination(out: Path, shown: Path, planned: Iterable[str], owned: Collection[str]) -> None:
    """Refuse, before the slow work, what :func:`write_tree` would refuse after it: a file
    that is not ``owned`` (a user's) at one of the ``planned`` paths, a folder where a file
    goes, or a file where a folder goes.

    Symbolic links are not followed (derive replaces them). Raises ``UsageError``.
    """
    for relative in planned:
        *folders, _ = relative.split("/")
        path = out
        for folder in folders:
            path = path / folder
            if not path.is_symlink() and path.exists() and not path.is_dir():
                raise UsageError(f"{shown / path.relative_to(out)}: expected a folder for "
                                 "derive's files, found a file derive did not write; move it "
                                 "away (nothing was derived or changed)")
        path = out / relative
        if path.is_symlink():
            continue
        if path.is_dir():
            raise UsageError(f"{shown / relative}: expected a file derive writes, found a "
                             "folder; move it away (nothing was derived or changed)")
        if path.exists() and relative not in owned:
            raise UsageError(f"{shown / relative}: the file exists but {MANIFEST} does not "
                             "list it, so derive did not write it; move it away (nothing was "
                             "derived or changed)")


def output_folder(out_dir: Path) -> Path:
    """The real folder ``out_dir`` names (symbolic links on the way resolved).

    Raises:
        UsageError: ``out_dir`` is a file, or a symbolic link to something not a folder.
    """
    out = Path(os.path.realpath(out_dir))
    if out_dir.is_symlink() and not out.is_dir():
        raise UsageError(f"{out_dir}: expected an output folder, found a symbolic link to {out}, "
                         "which is not a folder")
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out_dir}: expected an output folder, found a file")
    return out


@contextlib.contextmanager
def output_lock(
    out: Path, shown: Path, *, shared: bool = False, report: Callable[[str], None] | None = None
) -> Iterator[None]:
    """Hold ``flock`` on the folder that contains ``out`` (exclusive, or shared to read).

    The lock is on the parent folder rather than on ``out`` itself because ``out`` is
    replaced by a swap; a run that finds the lock taken reports it and waits.
    """
    descriptor = os.open(out.parent, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    try:
        mode = fcntl.LOCK_SH if shared else fcntl.LOCK_EX
        try:
            fcntl.flock(descriptor, mode | fcntl.LOCK_NB)
        except BlockingIOError:
            if report is not None:
                report(f"waiting for another derive run on {shown}")
            fcntl.flock(descriptor, mode)
        yield
    finally:
        os.close(descriptor)


def read_manifest(out: Path, shown: Path, manifest: str = MANIFEST) -> dict[str, dict]:
    """The ``robots`` table of ``out``'s manifest (``manifest``: ``MANIFEST.json`` for
    ``derive generate``'s folders; other commands name their own, so that no command takes
    another's folder for its own); empty for a new or empty folder.

    Raises:
        UsageError: ``out`` is not empty and has no regular ``manifest`` that parses
            and has the shape :func:`validated_manifest` checks: it is not derive's folder.
    """
    if not out.is_dir() or not any(out.iterdir()):
        return {}
    try:
        data = read_regular_file(out / manifest, MAX_MANIFEST_BYTES, follow_symlinks=False)
        if len(data) > MAX_MANIFEST_BYTES:
            raise ValueError(f"larger than {MAX_MANIFEST_BYTES} bytes")
        return validated_manifest(json.loads(data))["robots"]
    except FileNotFoundError:
        reason = f"it has no {manifest}"
    except OSError as error:
        reason = f"its {manifest} " + ("is a symbolic link" if error.errno == errno.ELOOP
                                        else f"cannot be read ({error.strerror})")
    except FileKindError as error:
        reason = f"its {manifest} is {error}"
    except ValueError as error:
        reason = f"its {manifest} is not derive's manifest: {_shorter(str(error))}"
    except RecursionError:
        reason = f"its {manifest} is not derive's manifest: nested too deeply"
    raise UsageError(f"{shown}: not a derive output folder ({reason}); nothing was changed. "
                     "Choose an empty or new folder")


def validated_manifest(document: Any) -> dict[str, Any]:
    """``document`` if it has the shape of derive's manifest, else ValueError saying where not.

    The shape: ``{"generator": {name: version}, "robots": {robot: {"source": str,
    "sha256": hex, "files": {path: hex}, "latex_width"?: str}}}`` (the width a preset name or
    pt), robot names as in robot files, every file path
    a relative POSIX path inside its robot's folder (no ``..``, no leading ``/`` or dot).
    """
    if not isinstance(document, dict) or set(document) != {"generator", "robots"}:
        raise ValueError("expected an object with the keys 'generator' and 'robots'")
    generator, robots = document["generator"], document["robots"]
    if not isinstance(generator, dict) or not all(
            isinstance(value, str) for value in generator.values()):
        raise ValueError("'generator': expected an object of version strings")
    if not isinstance(robots, dict):
        raise ValueError("'robots': expected an object of robot entries")
    for name, entry in robots.items():
        if not ROBOT_NAME.match(name):
            raise ValueError("'robots': expected robot names matching [a-z][a-z0-9_]*, "
                             f"got {_shorter(repr(name))}")
        where = f"'robots'.{name}"
        if not isinstance(entry, dict) or set(entry) - {"latex_width"} != {"source", "sha256",
                                                                           "files"}:
            raise ValueError(f"{where}: expected an object with the keys 'files', 'sha256', "
                             "'source' and optionally 'latex_width'")
        if "latex_width" in entry:
            if not isinstance(entry["latex_width"], str):
                raise ValueError(f"{where}: 'latex_width': expected a string")
            page_width(entry["latex_width"])  # ValueError naming what is expected
        if not isinstance(entry["source"], str) or not _is_sha256(entry["sha256"]):
            raise ValueError(f"{where}: expected a 'source' string and a 'sha256' of 64 hex digits")
        if not isinstance(entry["files"], dict):
            raise ValueError(f"{where}: 'files': expected an object of paths to sha256 digests")
        for path, digest in entry["files"].items():
            parts = path.split("/")
            if parts[0] != name or len(parts) < 2 or not all(map(_FILE_NAME.match, parts[1:])):
                raise ValueError(f"{where}: 'files': expected paths inside the folder {name}/, "
                                 f"got {_shorter(repr(path))}")
            if not _is_sha256(digest):
                raise ValueError(f"{where}: 'files': expected sha256 digests of 64 hex digits")
    return document


def write_tree(
    files: Mapping[str, str | bytes],
    out: Path,
    shown: Path,
    *,
    owned: Collection[str],
    removed: Iterable[str] = (),
) -> None:
    """Replace the folder ``out`` by a tree holding ``files`` (text as UTF-8 with ``\\n``
    line ends, or bytes), all at once or not at all.

    The new tree is built in a staging folder beside ``out`` (a copy of the current tree,
    the ``removed`` files deleted, then ``files`` written) and swapped in with one atomic
    exchange, so an error or a killed process leaves the old tree or the new one, never a
    mix. Symbolic links where derive writes are replaced by real folders and files (the
    links' targets are never touched); an existing file at a path not in ``owned`` is the
    user's and is refused. ``shown`` is ``out`` as the user named it, for messages.
    """
    try:
        staging = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.staging-"))
    except PermissionError:
        raise UsageError(f"{shown}: cannot write the output folder: its parent folder "
                         f"{out.parent} is not writable") from None
    existing = out.is_dir()
    try:
        try:
            if existing:
                _copy_tree(out, staging, shown)
            else:
                umask = os.umask(0)
                os.umask(umask)
                os.chmod(staging, 0o777 & ~umask)  # as a plain mkdir would make it
            for relative in removed:
                _remove_file(staging, relative)
            for relative, text in sorted(files.items()):
                path = _cleared_path(staging, relative, shown, owned=relative in owned)
                if isinstance(text, bytes):  # e.g. derive workspace's .npz and .png files
                    path.write_bytes(text)
                else:
                    path.write_text(text, encoding="utf-8", newline="\n")
                _remove_bytecode(path)
        except OSError as error:
            raise _as_seen_by_user(error, staging, shown) from None
        if existing:
            _swap_folders(staging, out)
        else:
            os.rename(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)  # after a swap it holds the old tree


def write_file(path: str | Path, text: str) -> Path:
    """Write one UTF-8 text file atomically: a temporary file beside it, then ``os.replace``.

    A failure or a killed process leaves the old file or the new one, never a part; the new
    file gets the permissions a plain ``open`` would give it.
    """
    target = Path(path)
    folder = target.absolute().parent
    if target.is_dir():
        raise UsageError(f"{path}: expected a file name, found a folder")
    if not folder.is_dir():
        raise FileNotFoundError(f"{path}: the folder {folder} does not exist")
    handle, temporary = tempfile.mkstemp(dir=folder, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "w", encoding="utf-8", newline="\n") as stream:
            stream.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)
        os.replace(temporary, target)
    except BaseException:
        os.unlink(temporary)
        raise
    return target


def _swap_folders(new: Path, old: Path) -> None:
    """Exchange two folders atomically (Linux ``renameat2(RENAME_EXCHANGE)``).

    Where the system call is missing, fall back to two renames; only a crash between them
    can then leave ``old`` absent (its previous content stays in a ``.staging-`` folder).
    """
    libc = ctypes.CDLL(None, use_errno=True)
    renameat2 = getattr(libc, "renameat2", None)
    at_current_folder, rename_exchange = -100, 2
    if renameat2 is not None and renameat2(
        at_current_folder, os.fsencode(new), at_current_folder, os.fsencode(old), rename_exchange
    ) == 0:
        return
    backup = new.with_name(new.name + "-old")
    os.rename(old, backup)
    os.rename(new, old)
    os.rename(backup, new)


def _loaded_robots(
    robots: str | Path | Robot | Iterable[str | Path | Robot] | None,
    targets: Sequence[str] | None,
    latex_width: str | None = None,
) -> list[Robot]:
    """Every robot loaded and validated (unique names, known targets, a valid LaTeX width)
    before any is derived."""
    if latex_width is not None:
        try:
            page_width(latex_width)
        except ValueError as error:
            raise UsageError(f"--latex-width: {error}") from None
    unknown = [name for name in targets or () if name not in TARGETS]
    if unknown:
        raise UsageError(
            f"unknown target {unknown[0]!r}; expected one of: " + ", ".join(TARGETS)
        )
    if robots is None:
        names: list[str | Path | Robot] = list(builtin_robot_names())
    elif isinstance(robots, str | Path | Robot):
        names = [robots]
    else:
        names = list(robots)
    # Validate every file before deriving any (a Robot given is already loaded).
    loaded = [name if isinstance(name, Robot) else load_robot(name) for name in names]
    seen: dict[str, str] = {}
    for robot in loaded:
        if robot.name in seen:
            raise RobotFileError(
                f"{robot.source.path}: robot name {robot.name!r} is also the name of "
                f"{seen[robot.name]}; expected unique robot names"
            )
        seen[robot.name] = robot.source.path
    return loaded


def _render_all(
    loaded: Sequence[Robot],
    targets: Sequence[str] | None,
    report: Callable[[str], None] | None,
    progress: Callable[[str], None] | None,
    option: str,
    latex_width: str | None,
    recorded: Mapping[str, dict],
) -> list[RenderedRobot]:
    """Render every robot in memory, its LaTeX at ``latex_width``, else at the width
    ``recorded`` (a manifest's ``robots`` table) gives it."""
    environment = template_environment()
    rendered = []
    for robot in loaded:
        width = latex_width or recorded.get(robot.name, {}).get("latex_width")
        item = render_robot(robot, environment, targets, width, out_option=option,
                            progress=progress)
        if report is not None:
            report(f"{robot.name}: {robot.dof} DOF, derived and rendered in {item.seconds:.2f} s")
        rendered.append(item)
    return rendered


def _copy_tree(out: Path, staging: Path, shown: Path) -> None:
    """Copy the tree ``out`` into ``staging``, links as links; name a file that cannot be copied."""
    try:
        shutil.copytree(out, staging, dirs_exist_ok=True, symlinks=True)
    except shutil.Error as error:
        source, _, reason = error.args[0][0]
        raise UsageError(f"{shown / Path(source).relative_to(out)}: derive cannot copy this file "
                         f"into the new tree ({reason}); move it away") from None


def _cleared_path(root: Path, relative: str, shown: Path, *, owned: bool) -> Path:
    """``root/relative`` ready to be written: real folders on the way, no link or file at it.

    Symbolic links on the way or at the path are removed (the links, not their targets).

    Raises:
        UsageError: a file where a folder must be, a folder where the file must be, or an
            existing file that is not ``owned`` (derive did not write it).
    """
    *folders, name = relative.split("/")
    path = root
    for folder in folders:
        path = path / folder
        if path.is_symlink():
            path.unlink()
        if not path.exists():
            path.mkdir()
        elif not path.is_dir():
            raise UsageError(f"{shown / path.relative_to(root)}: expected a folder for derive's "
                             "files, found a file derive did not write; move it away")
    path = path / name
    if path.is_symlink():
        path.unlink()
    elif path.is_dir():
        raise UsageError(f"{shown / relative}: expected a file derive writes, found a folder; "
                         "move it away")
    elif path.exists() and not owned:
        raise UsageError(f"{shown / relative}: the file exists but {MANIFEST} does not list it, "
                         "so derive did not write it; move it away")
    return path


def _remove_file(root: Path, relative: str) -> None:
    """Delete the file (or link) ``root/relative``, unless a link or a file is on the way to it."""
    path = root
    for folder in relative.split("/")[:-1]:
        path = path / folder
        if path.is_symlink() or not path.is_dir():
            return
    path = path / relative.split("/")[-1]
    if path.is_symlink() or path.is_file():
        path.unlink()
        _remove_bytecode(path)


def _remove_bytecode(path: Path) -> None:
    """Delete the cached bytecode of the Python file ``path`` (``__pycache__/<stem>.<tag>.pyc``)."""
    cache = path.parent / "__pycache__"
    if path.suffix != ".py" or cache.is_symlink() or not cache.is_dir():
        return
    compiled = re.compile(re.escape(path.stem) + r"\.[A-Za-z0-9_-]+(?:\.opt-[0-9]+)?\.pyc\Z")
    for entry in cache.iterdir():
        if compiled.match(entry.name) and not entry.is_dir():
            entry.unlink()


def _first_symlink(root: Path, relative: str) -> str | None:
    """The first of ``relative``'s leading paths that is a symbolic link under ``root``, if any."""
    parts = relative.split("/")
    for count in range(1, len(parts) + 1):
        leading = "/".join(parts[:count])
        if (root / leading).is_symlink():
            return leading
    return None


def _compare_file(out: Path, shown: Path, relative: str, text: str) -> list[str]:
    """The problems of one expected file: none, a diff, or a one-line note."""
    link = _first_symlink(out, relative)
    if link is not None:
        return [f"symlink: {shown / link}"]
    target = shown / relative
    try:
        data = read_regular_file(out / relative, MAX_COMPARED_BYTES, follow_symlinks=False)
    except (FileNotFoundError, NotADirectoryError):
        return [f"missing: {target}"]
    except FileKindError as error:
        return [f"not a regular file: {target} ({error})"]
    if len(data) > MAX_COMPARED_BYTES:
        return [f"differs: {target} (larger than {MAX_COMPARED_BYTES} bytes)"]
    current = data.decode("utf-8", errors="replace").replace("\r\n", "\n").replace("\r", "\n")
    if current == text:
        return []
    diff = difflib.unified_diff(
        current.splitlines(keepends=True),
        text.splitlines(keepends=True),
        fromfile=f"{target} (on disk)",
        tofile=f"{target} (fresh)",
        n=1,
    )
    return ["".join(diff)]


def _unexpected_files(out: Path, shown: Path, name: str, expected: Mapping[str, str]) -> list[str]:
    """Files in the robot folder ``name`` that a fresh rendering lacks (``__pycache__`` aside)."""
    if _first_symlink(out, name) is not None or not (out / name).is_dir():
        return []  # a linked robot folder is reported by _compare_file, never listed
    problems = []
    for folder, subfolders, names in os.walk(out / name):
        subfolders[:] = sorted(entry for entry in subfolders if entry != "__pycache__")
        for entry in sorted(names):
            relative = (Path(folder) / entry).relative_to(out).as_posix()
            if relative not in expected:
                problems.append(f"unexpected: {shown / relative}")
    return problems


def _as_seen_by_user(error: OSError, staging: Path, shown: Path) -> OSError:
    """``error`` with a path inside the staging folder shown as the same path under ``shown``."""
    def seen(name: Any) -> Any:
        try:
            return str(shown / Path(name).relative_to(staging))
        except (TypeError, ValueError):
            return name

    if error.filename is None:
        return error
    filename, filename2 = seen(error.filename), seen(error.filename2)
    return type(error)(error.errno, error.strerror, filename, None, filename2)


def _shorter(text: str) -> str:
    return text if len(text) <= 80 else text[:77] + "..."


def _is_sha256(value: Any) -> bool:
    return isinstance(value, str) and _SHA256.match(value) is not None


def _sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
