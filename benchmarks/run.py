"""derive against its peers, in one run: derivation time, single calls, batched Jacobians,
the compiled path, and the scaling of the derivation with the number of joints.

Run from the repository root (about 5 minutes on 2 cores; ``--quick``: about 1 minute, fewer
repeats, batches up to 1e5, chains up to 12 joints):

    python benchmarks/run.py [--quick] [--out benchmarks/RESULTS.md] [--plot docs/scaling.png]

It prints the tables and writes them as Markdown (with the machine and the date) and the
scaling plot. Times are medians over repeats; ratios are to derive's NumPy module measured
in the same run (> 1: slower than derive's NumPy module). Peers: roboticstoolbox-python
(``DHRobot`` and its ``ets()``), Pinocchio (the URDF from ``derive.urdf``), a SymPy
``lambdify`` baseline (``cse=True``) and derive's CasADi module (ordinary call and ``map``).
Every peer is built from the same robot file and checked against derive's numbers first.
A benchmark, not a test: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import datetime
import gc
import importlib.metadata
import math
import platform
import random
import re
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import casadi
import numpy as np
import pinocchio
import sympy as sp

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))  # the committed generated modules: generated.<robot>

import derive
from derive.codegen.routine import kinematics_routines, prepare
from derive.compiled import compiled_functions
from derive.kinematics import Kinematics, derive_kinematics, placement_matrix
from derive.oracles import PinocchioOracle, ToolboxOracle, full_configuration
from derive.robot import Robot, load_robot

ROBOTS = ("denso_hsr", "puma560", "ur5", "panda")
TITLES = {"denso_hsr": "HSR", "puma560": "Puma 560", "ur5": "UR5", "panda": "Panda"}
BATCHES = (10_000, 100_000, 1_000_000)
CHAINS = (2, 4, 8, 12, 16)
# Slow batches (Python loops of single calls, CasADi's virtual machine) are timed once per
# robot on this many configurations: their cost per configuration does not depend on N.
FIXED_SIZES = {"rtb DHRobot": 2_000, "rtb ETS": 20_000, "Pinocchio": 100_000,
               "derive CasADi call": 100_000}
TARGETS_MD = "Targets of issue 8"


@dataclasses.dataclass
class Settings:
    """How long to measure: seconds per repeat, repeats, batch sizes, chain lengths."""

    repeat_seconds: float = 0.01
    repeats: int = 15
    batches: tuple[int, ...] = BATCHES
    chains: tuple[int, ...] = CHAINS
    derivation_runs: int = 3


QUICK = Settings(repeat_seconds=0.005, repeats=7, batches=BATCHES[:2], chains=CHAINS[:4],
                 derivation_runs=1)


# -- timing ----------------------------------------------------------------------------------


def per_call(functions: dict[Any, Callable[[], Any]], settings: Settings) -> dict[Any, float]:
    """Median seconds per call of each function, measured in interleaved rounds.

    Each round takes one sample of every function (as many calls as fill ``repeat_seconds``),
    so a burst of load on a shared machine hits all of them alike and same-run ratios hold.
    """
    numbers = {}
    for key, function in functions.items():
        function()
        number = 1
        while True:
            started = time.perf_counter()
            for _ in range(number):
                function()
            elapsed = time.perf_counter() - started
            if elapsed >= settings.repeat_seconds / 4 or number >= 1 << 20:
                break
            number *= 4
        numbers[key] = max(1, round(number * settings.repeat_seconds / max(elapsed, 1e-9)))
    samples: dict[Any, list[float]] = {key: [] for key in functions}
    gc.disable()
    try:
        for _ in range(settings.repeats):
            for key, function in functions.items():
                number = numbers[key]
                started = time.perf_counter()
                for _ in range(number):
                    function()
                samples[key].append((time.perf_counter() - started) / number)
    finally:
        gc.enable()
    return {key: statistics.median(values) for key, values in samples.items()}


def batch_time(function: Callable[[], Any], count: int, settings: Settings) -> float:
    """Median seconds per configuration of a call that evaluates ``count`` configurations."""
    function()
    repeats = 3 if count >= 1_000_000 else settings.repeats
    samples = []
    gc.disable()
    try:
        for _ in range(repeats):
            started = time.perf_counter()
            function()
            samples.append((time.perf_counter() - started) / count)
    finally:
        gc.enable()
    return statistics.median(samples)


# -- the implementations ---------------------------------------------------------------------


@dataclasses.dataclass
class Implementation:
    """One way to compute forward kinematics and the Jacobian of a robot.

    ``forward``/``jacobian``: one configuration → array (None: batches only). ``batch``:
    (N, DOF) → (N, 6, DOF), or None (then the single call runs in a Python loop). ``convert`` turns derive's q (DOF,)
    into the implementation's input (not timed); ``check`` gives its Jacobian in derive's
    terms when the raw result is not (toolbox fixed rows, Pinocchio's units).
    """

    name: str
    forward: Callable[[np.ndarray], Any] | None
    jacobian: Callable[[np.ndarray], Any] | None
    batch: Callable[[Any], Any] | None = None
    convert: Callable[[np.ndarray], Any] = lambda q: q
    check: Callable[[np.ndarray], np.ndarray] | None = None  # derive's terms, for the check


def implementations(robot: Robot, kin: Kinematics, compiled: Any) -> list[Implementation]:
    """derive's NumPy, CasADi and compiled paths and the peers, all from the same file."""
    name = robot.name
    numpy_module = __import__(f"generated.{name}.kinematics_numpy", fromlist=["jacobian"])
    casadi_module = __import__(f"generated.{name}.kinematics_casadi", fromlist=["jacobian"])
    dof = robot.dof
    result: list[Implementation] = []
    result.append(Implementation("derive NumPy", numpy_module.forward, numpy_module.jacobian,
                                 numpy_module.jacobian))
    outs: dict[int, np.ndarray] = {}

    def numpy_into(q: np.ndarray) -> np.ndarray:
        out = outs.setdefault(len(q), np.empty((len(q), 6, dof)))
        return numpy_module.jacobian(q, out=out)

    result.append(Implementation("derive NumPy out=", None, None, numpy_into))
    maps: dict[int, casadi.Function] = {}

    def casadi_batch(q: np.ndarray) -> np.ndarray:
        function = maps.setdefault(len(q), casadi_module.jacobian.map(len(q)))
        return function(q.T).full().reshape(6, len(q), dof).transpose(1, 0, 2)

    result.append(Implementation(
        "derive CasADi call", lambda q: casadi_module.forward(q).full(),
        lambda q: casadi_module.jacobian(q).full(), casadi_batch))
    compiled_outs: dict[int, np.ndarray] = {}

    def compiled_into(q: np.ndarray) -> np.ndarray:
        return compiled.jacobian(q, out=compiled_outs.setdefault(len(q), np.empty((len(q), 6, dof))))

    result.append(Implementation("derive compiled C", compiled.forward, compiled.jacobian,
                                 compiled.jacobian))
    result.append(Implementation("derive compiled C out=", None, None, compiled_into))

    toolbox = ToolboxOracle(robot)
    model, columns = toolbox.model, toolbox.columns
    ets = model.ets()
    full = lambda q: full_configuration(robot, q)
    result.append(Implementation("rtb DHRobot", lambda q: model.fkine(q).A, model.jacob0,
                                 convert=full, check=lambda q: model.jacob0(full(q))[:, columns]))
    result.append(Implementation("rtb ETS", ets.eval, ets.jacob0, convert=full,
                                 check=lambda q: ets.jacob0(full(q))[:, columns]))

    oracle = PinocchioOracle(robot)
    pin_model, pin_data, frame = oracle.model, oracle.data, oracle.frames[-1]
    world = pinocchio.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def pin_forward(q: np.ndarray) -> np.ndarray:
        pinocchio.forwardKinematics(pin_model, pin_data, q)
        return pinocchio.updateFramePlacement(pin_model, pin_data, frame).homogeneous

    result.append(Implementation(
        "Pinocchio", pin_forward,
        lambda q: pinocchio.computeFrameJacobian(pin_model, pin_data, q, frame, world),
        convert=oracle.configuration, check=oracle.jacobian))

    values = kin.parameter_values
    entries = [entry.xreplace(values) for entry in kin.jacobian]
    forward_entries = [entry.xreplace(values) for entry in kin.transforms[-1]]
    jac_math = sp.lambdify(kin.q, kin.jacobian.xreplace(values).tolist(), "math", cse=True)
    fwd_math = sp.lambdify(kin.q, kin.transforms[-1].xreplace(values).tolist(), "math", cse=True)
    jac_numpy = sp.lambdify(kin.q, entries, "numpy", cse=True)
    fwd_numpy = sp.lambdify(kin.q, forward_entries, "numpy", cse=True)

    def lambdify_batch(q: np.ndarray) -> np.ndarray:
        columns_ = np.broadcast_arrays(*jac_numpy(*q.T), q[:, 0])[:-1]
        return np.stack(columns_, axis=-1).reshape(len(q), 6, dof)

    result.append(Implementation(
        "lambdify NumPy cse", lambda q: np.array(fwd_numpy(*q)).reshape(4, 4),
        lambda q: np.array(jac_numpy(*q)).reshape(6, dof), lambdify_batch))
    result.append(Implementation(
        "lambdify math cse", lambda q: fwd_math(*q.tolist()), lambda q: jac_math(*q.tolist()),
        check=lambda q: np.array(jac_math(*q.tolist()))))
    return result


def check_implementations(robot: Robot, items: list[Implementation], q: np.ndarray) -> None:
    """Every implementation's Jacobian equals derive's (in the file's units) at ``q``."""
    numpy_module = __import__(f"generated.{robot.name}.kinematics_numpy", fromlist=["jacobian"])
    expected = numpy_module.jacobian(q)
    scale = 1 + np.abs(expected).max()
    for item in items:
        if item.check is not None:
            actual = np.array([item.check(value) for value in q])
        elif item.batch is not None:
            actual = np.asarray(item.batch(q))
        else:
            actual = np.array([np.asarray(item.jacobian(value)) for value in q])
        if not np.allclose(actual, expected, rtol=0, atol=1e-9 * scale):
            raise SystemExit(f"{robot.name}: {item.name} disagrees with derive's Jacobian")


# -- derivation ------------------------------------------------------------------------------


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


# -- chains ----------------------------------------------------------------------------------


def random_chain(joints: int, seed: int = 2026) -> str:
    """TOML of a seeded random chain: the first row revolute, each later one prismatic with
    probability 1/4, every twist angle in ±(10°, 80°) and prismatic rows at θ in ±(10°, 80°),
    so no two joint axes are parallel and no sum of angles folds: a fair worst case."""
    rng = random.Random(seed * 1000 + joints)
    lines = [f'name = "chain_{joints}"', f'title = "Random chain, {joints} joints"',
             'convention = "standard"', 'angle_unit = "deg"', 'length_unit = "m"']

    def angle() -> str:
        return f"{rng.choice((-1, 1)) * rng.uniform(10, 80):.1f}"

    for row in range(joints):
        prismatic = row > 0 and rng.random() < 0.25
        lines += ["[[joints]]", f'name = "j{row + 1}"',
                  f'type = "{"prismatic" if prismatic else "revolute"}"',
                  f"theta = {angle()}" if prismatic else f"d = {rng.uniform(0.05, 0.4):.3f}",
                  f"a = {rng.uniform(0.05, 0.4):.3f}", f"alpha = {angle()}"]
    return "\n".join(lines) + "\n"


def generated_operations(path: Path, routine: str) -> int:
    """Arithmetic operations and calls in the generated NumPy module's ``_<routine>_block``."""
    tree = ast.parse(path.read_text())
    (function,) = [node for node in tree.body
                   if isinstance(node, ast.FunctionDef) and node.name == f"_{routine}_block"]
    return sum(isinstance(node, ast.BinOp | ast.UnaryOp | ast.Call) for node in ast.walk(function))


def scaling(settings: Settings, report: Callable[[str], None]) -> list[dict[str, Any]]:
    """Derivation time and generated-code size of random chains, per joint count."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="derive-chains-") as folder:
        for joints in settings.chains:
            path = Path(folder) / f"chain_{joints}.toml"
            path.write_text(random_chain(joints))
            out = Path(folder) / f"out_{joints}"
            started = time.perf_counter()
            result = subprocess.run(
                [sys.executable, "-m", "derive", "generate", str(path), "--out", str(out)],
                cwd=REPO, capture_output=True, text=True, check=True,
            )
            wall = time.perf_counter() - started
            inside = float(re.search(r"rendered in ([0-9.]+) s", result.stdout).group(1))
            files = out / f"chain_{joints}"
            row = {
                "joints": joints, "wall": wall, "inside": inside,
                "numpy_bytes": (files / "kinematics_numpy.py").stat().st_size,
                "casadi_bytes": (files / "kinematics_casadi.py").stat().st_size,
                "latex_bytes": (files / "derivation.tex").stat().st_size,
                "forward_ops": generated_operations(files / "kinematics_numpy.py", "forward"),
                "jacobian_ops": generated_operations(files / "kinematics_numpy.py", "jacobian"),
                "omitted": (files / "derivation.tex").read_text().count("not written out"),
            }
            rows.append(row)
            report(f"  chain of {joints:2d} joints: {wall:6.2f} s wall, "
                   f"{row['jacobian_ops']} jacobian operations")
    return rows


def growth(rows: list[dict[str, Any]], key: str) -> float:
    """Exponent k of ``key`` ∝ joints^k, least squares in log–log over chains of ≥ 4 joints."""
    points = [(math.log(row["joints"]), math.log(row[key])) for row in rows if row["joints"] >= 4]
    mean_x = sum(x for x, _ in points) / len(points)
    mean_y = sum(y for _, y in points) / len(points)
    return (sum((x - mean_x) * (y - mean_y) for x, y in points)
            / sum((x - mean_x) ** 2 for x, _ in points))


def plot_scaling(rows: list[dict[str, Any]], path: Path) -> None:
    """Three panels: derivation time, generated operations, generated file sizes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    joints = [row["joints"] for row in rows]
    figure, axes = plt.subplots(1, 3, figsize=(13, 4.2), constrained_layout=True)
    panels = [
        ("Derivation + generation time", "time (s)",
         [("wall, derive generate (incl. start-up)", "wall", "o-"),
          ("in-process", "inside", "s--")]),
        ("Generated NumPy code (after CSE)", "operations per call",
         [("jacobian", "jacobian_ops", "o-"), ("forward", "forward_ops", "s--")]),
        ("Generated file sizes", "size (kB)",
         [("kinematics_numpy.py", "numpy_bytes", "o-"), ("kinematics_casadi.py", "casadi_bytes", "s--"),
          ("derivation.tex", "latex_bytes", "^:")]),
    ]
    for axis, (title, label, series) in zip(axes, panels, strict=True):
        for name, key, style in series:
            scale = 1e-3 if key.endswith("bytes") else 1.0
            axis.plot(joints, [row[key] * scale for row in rows], style, label=name)
        axis.set_yscale("log")
        axis.set_xticks(joints)
        axis.set_xlabel("joints in the random chain")
        axis.set_ylabel(label)
        axis.set_title(title)
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(fontsize=8)
    axes[0].axhline(60, color="grey", lw=0.8, ls=":")
    axes[0].annotate("target: 12 joints ≤ 60 s", (joints[0], 60), textcoords="offset points",
                     xytext=(2, 4), fontsize=8, color="grey")
    figure.suptitle("derive on seeded random chains without parallel axes "
                    "(numpy, casadi and latex targets)", fontsize=11)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=150)
    plt.close(figure)


# -- report ----------------------------------------------------------------------------------


def machine() -> list[str]:
    """Machine, versions and date, one Markdown bullet each."""
    model = cores = caches = "?"
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        fields = dict(line.split(":", 1) for line in lscpu.splitlines() if ":" in line)
        fields = {key.strip(): value.strip() for key, value in fields.items()}
        model, cores = fields.get("Model name", "?"), fields.get("CPU(s)", "?")
        caches = ", ".join(f"{key.split()[0]} {fields[key]}" for key in
                           ("L1d cache", "L2 cache", "L3 cache") if key in fields)
    except (OSError, subprocess.CalledProcessError):
        pass

    def version(package: str) -> str:
        try:
            return importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            return "?"

    return [
        f"- CPU: {model}, {cores} CPUs ({caches}); {platform.system()} {platform.release()}",
        f"- Python {platform.python_version()}, numpy {np.__version__}, casadi {casadi.__version__}, "
        f"sympy {sp.__version__}, roboticstoolbox-python {version('roboticstoolbox-python')}, "
        f"pinocchio {pinocchio.__version__}, derive {derive.__version__}, C compiler "
        f"{compiler_version()}",
        f"- Date: {datetime.date.today().isoformat()}",
    ]


def compiler_version() -> str:
    result = subprocess.run(["cc", "--version"], capture_output=True, text=True, check=False)
    return (result.stdout.splitlines() or ["?"])[0]


def seconds_text(value: float) -> str:
    """A duration with a readable unit: ns, µs, ms or s."""
    for unit, scale in (("ns", 1e-9), ("µs", 1e-6), ("ms", 1e-3)):
        if value < 1000 * scale:
            return f"{value / scale:.3g} {unit}"
    return f"{value:.3g} s"


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and sizes (~1 min)")
    parser.add_argument("--out", type=Path, default=REPO / "benchmarks" / "RESULTS.md")
    parser.add_argument("--plot", type=Path, default=REPO / "docs" / "scaling.png")
    arguments = parser.parse_args(argv)
    settings = QUICK if arguments.quick else Settings()
    started = time.perf_counter()
    lines: list[str] = []

    def say(line: str = "") -> None:
        print(line, flush=True)

    # Derivation of the built-in robots, and operation counts before and after simplification.
    say("derivation + generation (python -m derive generate ROBOT), all default targets:")
    derivation: dict[str, tuple[float, float]] = {}
    operations: dict[str, tuple[dict[str, int], dict[str, int]]] = {}
    kinematics: dict[str, Kinematics] = {}
    for name in ROBOTS:
        derivation[name] = derivation_times(name, settings.derivation_runs)
        kinematics[name] = derive_kinematics(load_robot(name))
        operations[name] = (operation_counts(untidied(kinematics[name])),
                            operation_counts(kinematics[name]))
        say(f"  {name}: {derivation[name][0]:.2f} s wall, {derivation[name][1]:.2f} s in-process")

    # The compiled path: first call (derive, write C, compile) and cached load.
    compile_times: dict[str, tuple[float, float]] = {}
    compiled: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="derive-cache-") as cache:
        for name in ROBOTS:
            first = time.perf_counter()
            compiled_functions(name, cache)
            first = time.perf_counter() - first
            again = time.perf_counter()
            compiled[name] = compiled_functions(name, cache)
            compile_times[name] = (first, time.perf_counter() - again)
            say(f"  compiled {name}: {first:.2f} s first, {compile_times[name][1] * 1e3:.1f} ms cached")

        single: dict[str, dict[str, dict[str, float]]] = {"forward": {}, "jacobian": {}}
        batched: dict[str, dict[str, dict[int, tuple[float, int]]]] = {}
        for name in ROBOTS:
            robot = load_robot(name)
            items = implementations(robot, kinematics[name], compiled[name])
            rng = np.random.default_rng(8)
            check_implementations(robot, items, rng.uniform(-1, 1, size=(5, robot.dof)))
            q = rng.uniform(-1, 1, size=robot.dof)
            say(f"{name}: single calls")
            calls = {
                # Defaults bind this item's function and converted input now, not at call time.
                (item.name, kind): (lambda f=getattr(item, kind), value=item.convert(q): f(value))
                for item in items for kind in ("forward", "jacobian")
                if getattr(item, kind) is not None
            }
            for (implementation, kind), value in per_call(calls, settings).items():
                single[kind].setdefault(implementation, {})[name] = value
            say(f"{name}: batched Jacobians")
            batched[name] = {item.name: {} for item in items if item.batch or item.name in FIXED_SIZES}
            for item in items:
                if item.name in FIXED_SIZES:
                    used = FIXED_SIZES[item.name]
                    configurations = rng.uniform(-1, 1, size=(used, robot.dof))
                    if item.batch is not None:
                        call = lambda item=item, q=configurations: item.batch(q)
                    else:
                        inputs = [item.convert(value) for value in configurations]
                        call = lambda f=item.jacobian, inputs=inputs: [f(v) for v in inputs]
                    value = batch_time(call, used, settings)
                    batched[name][item.name] = {count: (value, used) for count in settings.batches}
            for count in settings.batches:
                configurations = rng.uniform(-1, 1, size=(count, robot.dof))
                for item in items:
                    if item.batch is not None and item.name not in FIXED_SIZES:
                        batched[name][item.name][count] = (batch_time(
                            lambda item=item, q=configurations: item.batch(q), count, settings),
                            count)
                del configurations
                gc.collect()

    say("scaling: random chains")
    chains = scaling(settings, lambda line: say(line))
    plot_scaling(chains, arguments.plot)
    runtime = time.perf_counter() - started

    # -- Markdown ---------------------------------------------------------------------------
    lines += ["# derive benchmark results", "",
              f"Written by `python benchmarks/run.py{' --quick' if arguments.quick else ''}` "
              f"(run time {runtime / 60:.1f} min). Medians over repeats; ratios are to derive's "
              "NumPy module in the same run (> 1: slower than it).", "", *machine(), ""]
    robot_names = [TITLES[name] for name in ROBOTS]

    lines += ["## Derivation and generation", "",
              "Wall time of `python -m derive generate ROBOT --out DIR` (interpreter start-up "
              "and imports included; numpy, casadi and latex targets), and the time derive "
              "reports for deriving and rendering in-process. Operations: SymPy `count_ops` "
              "after CSE, of the chain multiplied out without simplification → as derived "
              "(angle sums folded, sin² + cos² folded in the Jacobian).", ""]
    rows = []
    for name in ROBOTS:
        before, after = operations[name]
        rows.append([TITLES[name], f"{load_robot(name).dof}", f"{derivation[name][0]:.2f} s",
                     f"{derivation[name][1]:.2f} s",
                     f"{before['forward']} → {after['forward']}",
                     f"{before['jacobian']} → {after['jacobian']}"])
    lines += table(["robot", "DOF", "wall", "in-process", "forward ops", "jacobian ops"], rows)

    for kind in ("forward", "jacobian"):
        lines += ["", f"## Single `{kind}` call (one configuration)", ""]
        rows = []
        for implementation, times in single[kind].items():
            cells = []
            for name in ROBOTS:
                value, base = times[name], single[kind]["derive NumPy"][name]
                cells.append(f"{seconds_text(value)} ({value / base:.2g}×)")
            rows.append([implementation, *cells])
        lines += table(["implementation", *robot_names], rows)
    lines += ["", "derive NumPy: the generated module's scalar path (1-D input: Python floats and "
              "`math`); derive CasADi call: the module's `casadi.Function` with a NumPy array in "
              "and `.full()` out; derive compiled C: `derive.compiled.compiled_functions(robot)`, "
              "CasADi-generated C through `Function.buffer()`; rtb ETS: `DHRobot.ets()` "
              "(`eval`, `jacob0`); Pinocchio: `forwardKinematics` + `updateFramePlacement`, "
              "`computeFrameJacobian(..., LOCAL_WORLD_ALIGNED)` on the URDF of `derive.urdf`; "
              "lambdify math: a nested list, no array. The Panda's flange is a fixed row, which "
              "the toolbox models carry as an eighth joint held at 0."]

    lines += ["", "## Batched Jacobians (ns per configuration)", ""]
    for name in ROBOTS:
        lines += [f"### {TITLES[name]}", ""]
        rows = []
        for implementation, results in batched[name].items():
            cells = []
            for count in settings.batches:
                value, used = results[count]
                base = batched[name]["derive NumPy"][count][0]
                note = "" if used == count else f" ‡{used:.0e}".replace("+0", "")
                cells.append(f"{value * 1e9:,.0f} ({value / base:.2g}×){note}")
            rows.append([implementation, *cells])
        lines += table(["implementation", *(f"N = {count:.0e}".replace("+0", "")
                                            for count in settings.batches)], rows)
        lines.append("")
    lines += ["‡ timed once, on this many configurations (a Python loop of single calls, or "
              "CasADi's virtual machine: the cost per configuration does not depend on N). "
              "derive NumPy: block by block "
              "into a fresh array; out=: into a preallocated one; derive CasADi call: "
              "`jacobian.map(N)` on a (DOF, N) array, `.full()`; derive compiled C: the "
              "mapped C Functions through `Function.buffer()` straight into the result; "
              "lambdify NumPy cse: vectorised over the batch, entries stacked with "
              "`numpy.stack`.", ""]

    lines += ["## Compiled path: cost of the first call", "",
              "`derive.compiled.compiled_functions(robot)`: first call with an empty cache "
              "(derive, write the C of the dense and mapped Functions, compile with "
              "`cc -O2`), then a call that finds the library in the cache (keyed by content).",
              ""]
    lines += table(["robot", "first call (derive + C + compile)", "cached"],
                   [[TITLES[name], f"{compile_times[name][0]:.2f} s",
                     f"{compile_times[name][1] * 1e3:.1f} ms"] for name in ROBOTS])

    time_growth = growth(chains, "wall")
    ops_growth = growth(chains, "jacobian_ops")
    size_growth = growth(chains, "numpy_bytes")
    lines += ["", "## Scaling with the number of joints", "",
              "Seeded random chains (`random_chain` in this script): about one prismatic row "
              "in four, every twist angle in ±(10°, 80°), so no two joint axes are parallel "
              "and nothing folds — the worst case. Operations: arithmetic operations and calls "
              "in the generated NumPy module's block function (after CSE); 'omitted': matrices "
              "the LaTeX write-up gives by their definition (H_0^i = H_0^{i-1} A_i) because an "
              "entry exceeds its print budget.", "", "![scaling](../docs/scaling.png)", ""]
    lines += table(["joints", "wall", "in-process", "jacobian ops", "forward ops",
                    "kinematics_numpy.py", "kinematics_casadi.py", "derivation.tex", "omitted"],
                   [[str(row["joints"]), f"{row['wall']:.2f} s", f"{row['inside']:.2f} s",
                     str(row["jacobian_ops"]), str(row["forward_ops"]),
                     f"{row['numpy_bytes'] / 1e3:.0f} kB", f"{row['casadi_bytes'] / 1e3:.0f} kB",
                     f"{row['latex_bytes'] / 1e3:.0f} kB", str(row["omitted"])]
                    for row in chains])
    last, before = chains[-1], chains[-2]
    lines += ["", f"Growth (least squares in log–log, chains of 4 joints and more): derivation "
              f"wall time ∝ n^{time_growth:.1f}, Jacobian operations ∝ n^{ops_growth:.1f}, NumPy "
              f"module size ∝ n^{size_growth:.1f}. The generated code grows polynomially (CSE "
              "keeps the nested products shared), where the closed forms written out grow "
              "exponentially (each row multiplies every entry's terms by about three). The "
              f"derivation time grows fastest at the long end — from {before['joints']} to "
              f"{last['joints']} joints ×{last['wall'] / before['wall']:.1f} — because SymPy's "
              "constructors still walk parts of those trees in full."]

    lines += ["", f"## {TARGETS_MD}", ""]
    lines += table(["target", "measured", "met"], targets(
        derivation, chains, single, batched, settings))
    lines.append("")
    text = "\n".join(lines)
    arguments.out.parent.mkdir(parents=True, exist_ok=True)
    arguments.out.write_text(text, encoding="utf-8")
    say()
    say(text)
    say(f"\nwrote {arguments.out} and {arguments.plot} in {runtime:.0f} s")
    return 0


def targets(derivation: dict[str, tuple[float, float]], chains: list[dict[str, Any]],
            single: dict[str, dict[str, dict[str, float]]],
            batched: dict[str, dict[str, dict[int, tuple[float, int]]]],
            settings: Settings) -> list[list[str]]:
    """Rows (target, measured, met) for the issue's numeric targets."""
    rows = []

    def row(text: str, value: float | None, limit: float, unit: str, scale: float) -> None:
        if value is None:
            rows.append([text, "not measured (--quick)", "—"])
            return
        rows.append([text, f"{value * scale:.3g} {unit}", "yes" if value * scale <= limit else "**no**"])

    for name, limit in (("denso_hsr", 2), ("puma560", 10), ("ur5", 10), ("panda", 20)):
        row(f"derive generate {TITLES[name]} ≤ {limit} s (wall)", derivation[name][0], limit, "s", 1)
    twelve = [chain["wall"] for chain in chains if chain["joints"] == 12]
    row("derive generate, 12-joint random chain ≤ 60 s", twelve[0] if twelve else None, 60, "s", 1)
    largest = settings.batches[-1]
    million = largest == 1_000_000

    def batch(name: str, implementation: str) -> float | None:
        return batched[name][implementation][largest][0] if million else None

    row("NumPy batched jacobian 1e6, HSR, out= ≤ 100 ns", batch("denso_hsr", "derive NumPy out="), 100, "ns", 1e9)
    row("NumPy batched jacobian 1e6, HSR, fresh ≤ 170 ns", batch("denso_hsr", "derive NumPy"), 170, "ns", 1e9)
    row("NumPy batched jacobian 1e6, Puma 560, out= ≤ 300 ns", batch("puma560", "derive NumPy out="), 300, "ns", 1e9)
    jac = single["jacobian"]
    numpy_puma = jac["derive NumPy"]["puma560"]
    row("NumPy single jacobian, Puma 560 ≤ 2.5 µs", numpy_puma, 2.5, "µs", 1e6)
    row("… within 3× of Pinocchio (NumPy / Pinocchio ≤ 3)", numpy_puma / jac["Pinocchio"]["puma560"], 3, "×", 1)
    rows.append(["… ≥ 3× faster than rtb ETS (ETS / NumPy ≥ 3)",
                 f"{jac['rtb ETS']['puma560'] / numpy_puma:.3g} ×",
                 "yes" if jac["rtb ETS"]["puma560"] / numpy_puma >= 3 else "**no**"])
    compiled_puma = jac["derive compiled C"]["puma560"]
    row("compiled single jacobian, Puma 560 ≤ 0.8 µs", compiled_puma, 0.8, "µs", 1e6)
    row("… at or below Pinocchio (compiled / Pinocchio ≤ 1)", compiled_puma / jac["Pinocchio"]["puma560"], 1, "×", 1)
    row("compiled batched jacobian, HSR ≤ 50 ns (out=, 1e6)", batch("denso_hsr", "derive compiled C out="), 50, "ns", 1e9)
    row("compiled batched jacobian, Puma 560 ≤ 150 ns (out=, 1e6)", batch("puma560", "derive compiled C out="), 150, "ns", 1e9)
    return rows


if __name__ == "__main__":
    sys.exit(main())
