"""Derivation and generation times of the built-in robots (kinematics only and with
dynamics), their operation counts, the compiled path's first call, repeated generation in
one process and raw-float angle files."""

from __future__ import annotations

import dataclasses
import math
import re
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import sympy as sp

import derive
from benchmarks.dynamics_peers import DYNAMICS_ROBOTS
from benchmarks.scaling import random_chain
from benchmarks.timing import (QUICK, REPO, ROBOTS, TITLES, Settings, in_fresh_interpreter,
                               table)
from derive.codegen.routine import kinematics_routines, prepare
from derive.compiled.functions import compiled_functions
from derive.model.robot import Robot, load_robot
from derive.symbolic.kinematics import Kinematics, derive_kinematics, placement_matrix

# The robot-file fields of issue 11: dropped for the kinematics-only copies of the built-ins.
INERTIAL_FIELD = re.compile(
    r"\s*(mass|com|inertia|motor_inertia|gear_ratio|viscous_friction|coulomb_friction)\s*=")
REPEAT_CHAIN = 12  # joints of the random chain of the repeat rows (full run only)
RAW_FLOAT_ROBOTS = ("puma560", "ur5", "stanford_arm")  # degree files
RAW_FLOAT_FIELD = re.compile(r"^(alpha|theta|offset) = (-?[0-9.]+)$", re.MULTILINE)


def derivation_times(name_or_path: str | Path, runs: int) -> tuple[float, float]:
    """(wall, in-process) seconds of ``python -m derive generate ROBOT --out <tmp>``, medians."""
    walls, insides = [], []
    for _ in range(runs):
        with tempfile.TemporaryDirectory(prefix="derive-bench-") as folder:
            started = time.perf_counter()
            result = subprocess.run(
                [sys.executable, "-m", "derive", "generate", str(name_or_path), "--out", folder],
                cwd=REPO, capture_output=True, text=True, check=True,
            )
            walls.append(time.perf_counter() - started)
        match = re.search(r"derived and rendered in ([0-9.]+) s", result.stdout)
        assert match, result.stdout
        insides.append(float(match.group(1)))
    return statistics.median(walls), statistics.median(insides)


def kinematics_only_copy(name: str, folder: Path) -> Path:
    """The built-in robot file ``name`` without its inertial and drive fields and its
    ``[dynamics]`` table, written as ``folder/<name>.toml``: generating it derives the
    kinematics alone, as issue 8's targets meant."""
    source = Path(derive.__file__).parent / "robots" / f"{name}.toml"
    kept, in_dynamics_table = [], False
    for line in source.read_text(encoding="utf-8").splitlines():
        if line.startswith("["):
            in_dynamics_table = line.strip() == "[dynamics]"
        if not in_dynamics_table and not INERTIAL_FIELD.match(line):
            kept.append(line)
    path = folder / f"{name}.toml"
    path.write_text("\n".join(kept) + "\n", encoding="utf-8")
    if load_robot(path).has_dynamics:
        raise SystemExit(f"{name}: the kinematics-only copy {path} still has inertial data")
    return path


# argv: robot files..., then "fresh" or "after" (derive_kinematics of each file first).
REPEAT_SCRIPT = """
import sys, tempfile, time
import derive
paths, mode = sys.argv[1:-1], sys.argv[-1]
if mode == "after":
    for path in paths:
        derive.derive_kinematics(derive.load_robot(path))
with tempfile.TemporaryDirectory() as folder:
    started = time.perf_counter()
    derive.generate(paths, folder)
    print(time.perf_counter() - started)
"""


def repeat_times(settings: Settings, report: Callable[[str], None]) -> dict[str, tuple[float, float]]:
    """label → (fresh, repeated) seconds: generate after derive_kinematics in one process,
    and many robots generated in one process against the sum of fresh runs."""
    rows: dict[str, tuple[float, float]] = {}
    with tempfile.TemporaryDirectory(prefix="derive-repeat-") as folder:
        paths = {name: kinematics_only_copy(name, Path(folder)) for name in ROBOTS}
        if settings is not QUICK:
            chain = Path(folder) / f"chain_{REPEAT_CHAIN}.toml"
            chain.write_text(random_chain(REPEAT_CHAIN))
            paths[f"chain_{REPEAT_CHAIN}"] = chain
        def median_of_runs(*arguments: str) -> float:
            return statistics.median(in_fresh_interpreter(REPEAT_SCRIPT, *arguments)
                                     for _ in range(settings.derivation_runs))

        for name in ("panda", *(key for key in paths if key.startswith("chain"))):
            fresh = median_of_runs(str(paths[name]), "fresh")
            after = median_of_runs(str(paths[name]), "after")
            label = TITLES.get(name, f"random chain, {REPEAT_CHAIN} joints")
            rows[label] = (fresh, after)
            report(f"  {label}: generate {fresh:.2f} s fresh, {after:.2f} s after derive_kinematics")
        separate = sum(median_of_runs(str(paths[name]), "fresh") for name in ROBOTS)
        together = median_of_runs(*(str(paths[name]) for name in ROBOTS), "fresh")
        rows["HSR, Puma 560, UR5, Panda in one generate"] = (separate, together)
        report(f"  four robots: {separate:.2f} s in separate runs, {together:.2f} s in one")
    return rows


DERIVE_SCRIPT = """
import sys, time
import derive
robot = derive.load_robot(sys.argv[1])
started = time.perf_counter()
derive.derive_kinematics(robot)
print(time.perf_counter() - started)
"""


def raw_float_copy(path: Path) -> Path:
    """The degree file ``path`` in radians, every constant angle a raw float (as the toolbox
    prints ``pi/2``), next to it as ``<stem>_raw.toml``."""
    text = path.read_text(encoding="utf-8").replace('angle_unit = "deg"', 'angle_unit = "rad"')
    text = re.sub(r"^limits = .*$", "", text, flags=re.MULTILINE)  # degrees; not needed here
    text = RAW_FLOAT_FIELD.sub(lambda match: f"{match.group(1)} = {math.radians(float(match.group(2)))!r}", text)
    copy = path.with_name(f"{path.stem}_raw.toml")
    copy.write_text(text, encoding="utf-8")
    return copy


def raw_float_times(settings: Settings,
                    report: Callable[[str], None]) -> dict[str, tuple[float, float, bool]]:
    """robot → (exact, raw-float) seconds of derive_kinematics, each in a fresh interpreter,
    and whether the loader read both files to the same exact DH values."""
    rows = {}
    runs = max(3, settings.derivation_runs)  # well under a second each: noisy alone
    with tempfile.TemporaryDirectory(prefix="derive-raw-") as folder:
        for name in RAW_FLOAT_ROBOTS:
            exact_path = kinematics_only_copy(name, Path(folder))
            raw_path = raw_float_copy(exact_path)
            exact_robot, raw_robot = derive.load_robot(exact_path), derive.load_robot(raw_path)
            if exact_robot.angle_unit == raw_robot.angle_unit:
                raise SystemExit(f"{name}: the raw-float copy is still in degrees")
            same = all((j.theta, j.d, j.a, j.alpha, j.offset) == (k.theta, k.d, k.a, k.alpha, k.offset)
                       for j, k in zip(exact_robot.joints, raw_robot.joints, strict=True))
            exact = statistics.median(in_fresh_interpreter(DERIVE_SCRIPT, str(exact_path))
                                      for _ in range(runs))
            raw = statistics.median(in_fresh_interpreter(DERIVE_SCRIPT, str(raw_path))
                                    for _ in range(runs))
            rows[name] = (exact, raw, same)
            report(f"  {name}: derive_kinematics {exact:.2f} s exact, {raw:.2f} s raw floats"
                   f"{'' if same else ' (other DH values after snapping)'}")
    return rows


def operation_counts(kin: Kinematics) -> dict[str, int]:
    """SymPy ``count_ops`` after CSE of the forward and jacobian routines."""
    counts = {}
    for routine in kinematics_routines(kin):
        if routine.name in ("forward", "jacobian"):
            prepared = prepare(routine, kin.parameter_values)
            counts[routine.name] = sum(sp.count_ops(e) for _, e in prepared.intermediates) + sum(
                sp.count_ops(e) for output in prepared.outputs for e in output.entries)
    return counts


def untidied(kin: Kinematics) -> Kinematics:
    """The same chain multiplied out without derive's simplification (for the op counts)."""
    robot = kin.robot
    frames = [kin.frames[0]]
    for link in kin.link_transforms:
        frames.append(frames[-1] * link)
    last = frames[-1] if robot.tool is None else frames[-1] * placement_matrix(robot.tool)
    offset = 0 if robot.convention.value == "standard" else 1
    columns = []
    moving = [(position, joint) for position, joint in enumerate(robot.joints) if joint.is_moving]
    for position, joint in moving:
        axis = frames[position + offset][:3, 2]
        origin = frames[position + offset][:3, 3]
        if joint.type.value == "revolute":
            columns.append(sp.Matrix.vstack(axis.cross(last[:3, 3] - origin), axis))
        else:
            columns.append(sp.Matrix.vstack(axis, sp.zeros(3, 1)))
    transforms = (*frames[1:-1], last)
    return dataclasses.replace(kin, transforms=transforms, jacobian=sp.Matrix.hstack(*columns))


def first_and_cached(robot: Robot | str, cache: str) -> tuple[Any, tuple[float, float]]:
    """``compiled_functions(robot, cache)``, and the seconds of a first call with ``cache``
    not holding the robot yet (derive, write C, compile) and of a second one (cached load)."""
    started = time.perf_counter()
    compiled_functions(robot, cache)
    first = time.perf_counter() - started
    started = time.perf_counter()
    functions = compiled_functions(robot, cache)
    return functions, (first, time.perf_counter() - started)


@dataclasses.dataclass
class BuiltinDerivations:
    """The built-in robots derived: (wall, in-process) seconds of the kinematics-only copies
    and, for the dynamics benchmark's robots, of the files as they are; the copies' robots,
    kinematics and (untidied, as derived) operation counts."""

    kinematics_only: dict[str, tuple[float, float]]
    with_dynamics: dict[str, tuple[float, float]]
    robots: dict[str, Robot]
    kinematics: dict[str, Kinematics]
    operations: dict[str, tuple[dict[str, int], dict[str, int]]]


def derive_builtins(settings: Settings, copies: Path,
                    report: Callable[[str], None]) -> BuiltinDerivations:
    """Time ``derive generate`` of every benchmark robot (kinematics-only copies in
    ``copies``) and of the dynamics robots' files; count the operations."""
    result = BuiltinDerivations({}, {}, {}, {}, {})
    for name in ROBOTS:
        path = kinematics_only_copy(name, copies)
        result.robots[name] = load_robot(path)
        result.kinematics_only[name] = derivation_times(path, settings.derivation_runs)
        result.kinematics[name] = derive_kinematics(result.robots[name])
        result.operations[name] = (operation_counts(untidied(result.kinematics[name])),
                                   operation_counts(result.kinematics[name]))
        report(f"  {name}, kinematics only: {result.kinematics_only[name][0]:.2f} s wall, "
               f"{result.kinematics_only[name][1]:.2f} s in-process")
    for name in DYNAMICS_ROBOTS:
        result.with_dynamics[name] = derivation_times(name, settings.derivation_runs)
        report(f"  {name}, with dynamics: {result.with_dynamics[name][0]:.2f} s wall, "
               f"{result.with_dynamics[name][1]:.2f} s in-process")
    return result


@dataclasses.dataclass
class BuiltinCompiled:
    """The compiled functions of the kinematics-only copies and of the dynamics robots'
    files, and (first call, cached load) seconds of each."""

    kinematics: dict[str, Any]
    kinematics_times: dict[str, tuple[float, float]]
    dynamics: dict[str, Any]
    dynamics_times: dict[str, tuple[float, float]]


def compile_builtins(robots: dict[str, Robot], cache: str,
                     report: Callable[[str], None]) -> BuiltinCompiled:
    """The compiled path's first call (derive, write C, compile) and cached load."""
    result = BuiltinCompiled({}, {}, {}, {})
    for name in ROBOTS:
        result.kinematics[name], result.kinematics_times[name] = first_and_cached(robots[name], cache)
        first, cached = result.kinematics_times[name]
        report(f"  compiled {name}, kinematics only: {first:.2f} s first, "
               f"{cached * 1e3:.1f} ms cached")
    for name in DYNAMICS_ROBOTS:
        result.dynamics[name], result.dynamics_times[name] = first_and_cached(name, cache)
        first, cached = result.dynamics_times[name]
        report(f"  compiled {name}, with dynamics: {first:.2f} s first, "
               f"{cached * 1e3:.1f} ms cached")
    return result


def derivation_markdown(derived: BuiltinDerivations) -> list[str]:
    """The section of derivation and generation times and operation counts."""
    lines = ["## Derivation and generation", "",
             "Wall time of `python -m derive generate ROBOT --out DIR` (interpreter start-up "
             "and imports included; numpy, casadi and latex targets), and the time derive "
             "reports for deriving and rendering in-process: of a copy of the built-in file "
             "without its inertial and drive fields (kinematics only), and of the file as it "
             "is (kinematics and dynamics) for the robots of the dynamics benchmark. "
             "Operations: SymPy `count_ops` after CSE, of the chain multiplied out without "
             "simplification → as derived (angle sums folded, sin² + cos² folded in the "
             "Jacobian).", ""]
    rows = []
    for name in ROBOTS:
        before, after = derived.operations[name]
        with_dynamics = (["—", "—"] if name not in derived.with_dynamics else
                         [f"{value:.2f} s" for value in derived.with_dynamics[name]])
        wall, inside = derived.kinematics_only[name]
        rows.append([TITLES[name], f"{derived.robots[name].dof}", f"{wall:.2f} s",
                     f"{inside:.2f} s", *with_dynamics, f"{before['forward']} → {after['forward']}",
                     f"{before['jacobian']} → {after['jacobian']}"])
    return lines + table(["robot", "DOF", "kinematics: wall", "in-process", "with dynamics: wall",
                          "in-process", "forward ops", "jacobian ops"], rows)


def compiled_markdown(compiled: BuiltinCompiled) -> list[str]:
    """The section of the compiled path's first call and cached load."""
    lines = ["## Compiled path: cost of the first call", "",
             "`derive.compiled.functions.compiled_functions(robot)`: first call with an empty cache "
             "(derive, write the C of the dense and mapped Functions, compile with "
             "`cc -O2 -march=native`), then a call that finds the library in the cache (keyed by content); "
             "of the kinematics-only copy (whose library the kinematics tables above use) and "
             "of the file as it is, with the dynamics routines (used below).", ""]
    rows = []
    for name in ROBOTS:
        first, cached = compiled.kinematics_times[name]
        with_dynamics = (["—", "—"] if name not in compiled.dynamics_times else
                         [f"{compiled.dynamics_times[name][0]:.2f} s",
                          f"{compiled.dynamics_times[name][1] * 1e3:.1f} ms"])
        rows.append([TITLES[name], f"{first:.2f} s", f"{cached * 1e3:.1f} ms", *with_dynamics])
    return lines + table(["robot", "kinematics: first call (derive + C + compile)", "cached",
                          "with dynamics: first call", "cached"], rows)


def repeat_markdown(repeats: dict[str, tuple[float, float]], settings: Settings) -> list[str]:
    """The section of repeated generation in one process."""
    lines = ["", "## Repeat in one process", "",
             "Seconds of `derive.generate(ROBOT)` in a fresh interpreter, of the same call after "
             "`derive_kinematics(load_robot(ROBOT))` in that interpreter (the README's usage), "
             "and of one `derive.generate` of every robot of the row against the sum of fresh "
             f"runs (each in its own subprocess, median of {settings.derivation_runs}; imports "
             "not included).", ""]
    return lines + table(["robot", "fresh", "after derive_kinematics", "ratio"],
                         [[label, f"{fresh:.2f} s", f"{after:.2f} s", f"{after / fresh:.2f}×"]
                          for label, (fresh, after) in repeats.items()])


def raw_float_markdown(raw_floats: dict[str, tuple[float, float, bool]],
                       settings: Settings) -> list[str]:
    """The section of raw-float angle files against exact ones."""
    lines = ["", "## Raw float angles", "",
             "`derive_kinematics` in a fresh interpreter (median of "
             f"{max(3, settings.derivation_runs)}) of the kinematics-only copy as written (degrees) and "
             "of the same file in radians written as the toolbox prints them "
             "(`alpha = 1.5707963267948966`).", ""]
    return lines + table(["robot", "exact angles", "raw floats", "ratio",
                          "same DH values after snapping"],
                         [[TITLES[name], f"{exact:.2f} s", f"{raw:.2f} s", f"{raw / exact:.2f}×",
                           "yes" if same else "**no**"]
                          for name, (exact, raw, same) in raw_floats.items()])
