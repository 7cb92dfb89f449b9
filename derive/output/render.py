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
import difflib
import json
import os
import shlex
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import jinja2
import sympy

from derive._version import __version__
from derive.codegen import TARGETS, CasadiCTarget, default_targets, header
from derive.codegen.casadi_c_target import C_STEM
from derive.codegen.latex import page_width
from derive.codegen.identification_routines import identification, identification_note
from derive.codegen.routine import prepared_routines
from derive.model.robot import (
    FileKindError,
    Robot,
    RobotFileError,
    builtin_robot_names,
    load_robot,
    read_regular_file,
)
from derive.output.manifest import (
    MANIFEST,
    PACKAGE_FILE,
    UsageError,
    origin_record,
    read_manifest,
    sha256_text,
    validated_manifest,
)
from derive.output.sources import recorded_robots
from derive.output.tree import (
    check_destination,
    first_symlink,
    output_folder,
    output_lock,
    write_file,
    write_tree,
)
from derive.symbolic import budget
from derive.symbolic.dynamics import derive_dynamics
from derive.symbolic.kinematics import derive_kinematics

__all__ = [  # the output stage's API; tree and manifest names re-exported for their users
    "MANIFEST", "RenderedRobot", "UsageError", "check", "check_destination", "generate",
    "import_generated", "import_targets", "out_option", "output_folder", "output_lock",
    "planned_files", "read_manifest", "render_robot", "render_tree", "template_environment",
    "templates_folder", "validated_manifest", "write_file", "write_tree",
]

MAX_COMPARED_BYTES = 64 << 20  # a file on disk larger than this is reported, not diffed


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
    note: Callable[[str], None] | None = None,
) -> RenderedRobot:
    """Derive ``robot`` and render the given targets (default: the default ones) into memory,
    all within one derivation budget (:mod:`derive.symbolic.budget`); the LaTeX laid out for
    ``latex_width`` (a preset or a width in pt; default ``onecolumn``).

    ``out_option`` (e.g. ``" --out /tmp/x"``, see :func:`out_option`) is appended to each
    header's ``Regenerate:`` command, so that the command writes the file where it is going;
    ``progress`` receives one line per stage (``"panda: deriving dynamics"``), ``note`` one
    line when something is left out (a singular mass matrix: no ``forward_dynamics``).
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
        if dyn is not None and dyn.no_forward_dynamics is not None and note is not None:
            note(f"{robot.name}: {dyn.no_forward_dynamics}; forward_dynamics and "
                 "forward_dynamics_derivatives left out")
        skipped = identification_note(kin) if robot.has_dynamics else None
        if skipped is not None and note is not None:
            note(skipped)
        if robot.has_dynamics and skipped is None:
            say(f"{robot.name}: deriving the regressor and the base parameters")
        ident = identification(kin) if robot.has_dynamics and skipped is None else None
        say(f"{robot.name}: preparing the routines (common subexpressions)")
        routines = prepared_routines(kin, dyn, ident)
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
                                                       ident=ident, **options).items():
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
        digests = {**kept, **{path: sha256_text(text) for path, text in item.files.items()}}
        robots[item.robot.name] = {
            "origin": origin_record(item.robot.source),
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
    note: Callable[[str], None] | None = None,
) -> list[Path]:
    """Derive and write every target of ``robots`` (default: the robots ``out_dir``'s manifest
    lists, from their own sources; every built-in robot for a new or empty folder).

    The destination is checked first (a foreign folder, or a file of the user's where derive
    would write, is refused before anything is derived); rendering runs next; then, holding
    the output folder's lock (see :func:`output_lock`),
    the manifest is read, the new tree built and swapped in, so concurrent runs into one
    folder take turns and keep each other's robots. Only files the manifest lists (and the
    package ``__init__.py`` and ``MANIFEST.json``) are ever replaced or removed.

    Args:
        robots: built-in names, robot-file or URDF paths, or loaded Robots; one, several, or
            None for the folder's own (see :func:`derive.output.sources.recorded_robots`).
        out_dir: output folder; ``<out_dir>/<robot>/`` receives each robot's files. A symbolic
            link to a folder is written through: the files go into its target, the link stays.
        targets: target names (see ``derive.codegen.TARGETS``); default: the default targets.
        report: called with one summary line per robot (e.g. ``print``).
        latex_width: the column width the LaTeX is laid out for (``onecolumn``,
            ``twocolumn``, ``ieee`` or a width in pt); default: the width ``MANIFEST.json``
            records for the robot, else ``onecolumn``.
        progress: called with one line per robot and stage (deriving, rendering, writing).
        note: called with a line worth saying even without progress (an earlier derive's
            manifest taken as built-ins).

    Returns:
        The paths written (under ``out_dir`` as given), sorted.

    Raises:
        UsageError: ``out_dir`` is not a derive output folder (non-empty without a valid
            ``MANIFEST.json``), a user's file is in the way, or its parent is not writable.
    """
    shown = Path(out_dir)
    out = output_folder(shown)
    # Refuse a foreign folder or a user's file in the way before the slow part (both are
    # checked again under the lock below); the manifest also records the LaTeX widths.
    recorded = read_manifest(out, shown)
    loaded = _loaded_robots(robots, targets, latex_width,
                            lambda: recorded_robots(recorded, shown, note))
    listed = {path for entry in recorded.values() for path in entry["files"]}
    check_destination(out, shown, [path for robot in loaded for path in planned_files(robot, targets)],
                      owned=listed)
    option = out_option(shown)
    rendered = _render_all(loaded, targets, report, progress, option, latex_width, recorded, note)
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
    note: Callable[[str], None] | None = None,
) -> list[str]:
    """Compare a fresh rendering with ``out_dir`` without writing; returns the differences.

    ``robots`` as for :func:`generate` (None: the folder's own, from their own sources). Each
    difference is a unified diff or a one-line note (``missing:``, ``unexpected:`` for a
    file derive wrote and would now remove, ``symlink:``, ``not a regular file:``); an empty
    list means ``out_dir`` is up to date. Files in a robot's folder that the manifest does
    not list are the user's (a compiled write-up's ``.aux``, ``.log``, ``.pdf``): they are
    no difference, and ``note`` receives one line naming them.
    Nothing is read through a symbolic link: a link in the tree is reported, not followed.
    Without ``latex_width`` each robot's LaTeX is rendered at the width the manifest records.
    """
    shown = Path(out_dir)
    out = output_folder(shown)
    # Refuse a foreign folder before the slow part (read again below); it records the widths.
    recorded = read_manifest(out, shown)
    loaded = _loaded_robots(robots, targets, latex_width,
                            lambda: recorded_robots(recorded, shown, note))
    option = out_option(shown)
    rendered = _render_all(loaded, targets, report, progress, option, latex_width, recorded, note)
    problems: dict[str, None] = {}  # ordered, without repeats (one link hides several files)
    with output_lock(out, shown, shared=True) if out.parent.is_dir() else contextlib.nullcontext():
        previous = read_manifest(out, shown)
        expected = render_tree(rendered, previous, keep_other_files=targets is not None,
                               out_option=option)
        for path, text in sorted(expected.items()):
            problems.update(dict.fromkeys(_compare_file(out, shown, path, text)))
        listed = {path for entry in previous.values() for path in entry["files"]}
        users = []
        for item in rendered if targets is None else ():
            for relative in _unexpected_files(out, item.robot.name, expected):
                if relative in listed:
                    problems[f"unexpected: {shown / relative}"] = None
                else:
                    users.append(str(shown / relative))
    if users and note is not None:
        note(f"not derive's, so left alone and not compared: {', '.join(users)}")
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


def _loaded_robots(
    robots: str | Path | Robot | Iterable[str | Path | Robot] | None,
    targets: Sequence[str] | None,
    latex_width: str | None = None,
    recorded: Callable[[], list[Robot]] = list,
) -> list[Robot]:
    """Every robot loaded and validated (unique names, known targets, a valid LaTeX width)
    before any is derived; no ``robots``: those ``recorded()`` gives (the output folder's), else
    every built-in."""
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
        names: list[str | Path | Robot] = [*recorded()] or list(builtin_robot_names())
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
    note: Callable[[str], None] | None = None,
) -> list[RenderedRobot]:
    """Render every robot in memory, its LaTeX at ``latex_width``, else at the width
    ``recorded`` (a manifest's ``robots`` table) gives it."""
    environment = template_environment()
    rendered = []
    for robot in loaded:
        width = latex_width or recorded.get(robot.name, {}).get("latex_width")
        item = render_robot(robot, environment, targets, width, out_option=option,
                            progress=progress, note=note)
        if report is not None:
            report(f"{robot.name}: {robot.dof} DOF, derived and rendered in {item.seconds:.2f} s")
        rendered.append(item)
    return rendered


def _compare_file(out: Path, shown: Path, relative: str, text: str) -> list[str]:
    """The problems of one expected file: none, a diff, or a one-line note."""
    link = first_symlink(out, relative)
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


def _unexpected_files(out: Path, name: str, expected: Mapping[str, str]) -> list[str]:
    """Files in the robot folder ``name`` that a fresh rendering lacks (``__pycache__`` aside),
    relative to ``out``."""
    if first_symlink(out, name) is not None or not (out / name).is_dir():
        return []  # a linked robot folder is reported by _compare_file, never listed
    problems = []
    for folder, subfolders, names in os.walk(out / name):
        subfolders[:] = sorted(entry for entry in subfolders if entry != "__pycache__")
        for entry in sorted(names):
            relative = (Path(folder) / entry).relative_to(out).as_posix()
            if relative not in expected:
                problems.append(relative)
    return problems


