"""derive against its peers, in one run: derivation time, single calls, batched Jacobians,
the compiled path (its C extension beside its Python binding), dynamics (inverse dynamics,
mass matrix, forward dynamics), repeated generation in one process, raw-float angle files,
and the scaling of the derivation with the number of joints (beside a SymPy simplify
baseline).

Run from the repository root (about 14 minutes on 2 cores; ``--quick``: about 5 minutes, fewer
repeats, Jacobian batches up to 1e5, chains up to 12 joints):

    python benchmarks/run.py [--quick] [--out benchmarks/RESULTS.md] [--plot docs/scaling.png]

It prints the tables and writes them as Markdown (with the machine and the date) and the
scaling plot. Times are medians over repeats; ratios are to derive's NumPy module measured
in the same run (> 1: slower than derive's NumPy module). Peers: roboticstoolbox-python
(``DHRobot`` and its ``ets()``; ``rne``, ``inertia``, ``accel`` for the dynamics), Pinocchio
(the URDF from ``derive.check.urdf_export``; ``rnea``, ``crba``, ``aba``), a SymPy ``lambdify`` baseline
(``cse=True``) and derive's CasADi module (ordinary call and ``map``). Every peer is built
from the same robot file and checked against derive's numbers first; a disagreement stops
the run with a message naming the peer. A benchmark, not a test: nothing here asserts a time.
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
from derive.compiled.functions import compiled_functions
from derive.symbolic.kinematics import Kinematics, derive_kinematics, placement_matrix
from derive.check.oracles import (PinocchioOracle, ToolboxOracle, full_configuration,
                            pinocchio_dynamics, toolbox_dynamics)
from derive.output.render import import_generated
from derive.model.robot import Robot, load_robot

ROBOTS = ("denso_hsr", "puma560", "ur5", "panda")
TITLES = {"denso_hsr": "HSR", "puma560": "Puma 560", "ur5": "UR5", "panda": "Panda",
          "stanford_arm": "Stanford arm"}
BATCHES = (10_000, 100_000, 1_000_000)
CHAINS = (2, 4, 8, 12, 16, 24, 32)
# Slow batches (Python loops of single calls, CasADi's virtual machine) are timed once per
# robot on this many configurations: their cost per configuration does not depend on N.
FIXED_SIZES = {"rtb DHRobot": 2_000, "rtb ETS": 20_000, "Pinocchio": 100_000,
               "derive CasADi call": 100_000}
KINEMATICS_TARGETS_MD = "Targets of issue 8"
DYNAMICS_TARGETS_MD = "Targets of issue 11"
PERFORMANCE_TARGETS_MD = "Targets of issue 17"
REPEAT_CHAIN = 12  # joints of the random chain of the repeat rows (full run only)
RAW_FLOAT_ROBOTS = ("puma560", "ur5", "stanford_arm")  # degree files
RAW_FLOAT_FIELD = re.compile(r"^(alpha|theta|offset) = (-?[0-9.]+)$", re.MULTILINE)

DYNAMICS_ROBOTS = ("puma560", "panda")
DYNAMICS_ROUTINES = ("inverse_dynamics", "mass_matrix", "forward_dynamics")
DYNAMICS_BATCH = 100_000
# The peers' function timed against each of derive's dynamics functions.
PEER_FUNCTIONS = {
    "Pinocchio": {"inverse_dynamics": "rnea", "mass_matrix": "crba", "forward_dynamics": "aba"},
    "rtb DHRobot": {"inverse_dynamics": "rne", "mass_matrix": "inertia",
                    "forward_dynamics": "accel"},
}
# The peers have no batched dynamics: their batch is a Python loop of single calls over this
# many states (converting a state for Pinocchio's aba takes the oracle's friction, ~0.2 ms).
DYNAMICS_LOOP_SIZES = {"Pinocchio": 5_000, "rtb DHRobot": 500}
DYNAMICS_TOLERANCE = 1e-9  # of the largest entry of derive's result (plus 1e-9 absolute)
# The robot-file fields of issue 11: dropped for the kinematics-only copies of the built-ins.
INERTIAL_FIELD = re.compile(
    r"\s*(mass|com|inertia|motor_inertia|gear_ratio|viscous_friction|coulomb_friction)\s*=")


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
    # The Python binding around Function.buffer() the extension falls back to (the single
    # calls' path where no Python headers are installed).
    result.append(Implementation("derive compiled C, Python binding",
                                 compiled.routines["forward"].entry_point(),
                                 compiled.routines["jacobian"].entry_point()))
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


# -- dynamics --------------------------------------------------------------------------------


# One robot's dynamics times: {(implementation, routine): seconds} for single calls and
# {implementation: {routine: (seconds per state, states used)}} for batches.
DynamicsSingle = dict[tuple[str, str], float]
DynamicsBatched = dict[str, dict[str, tuple[float, int]]]


@dataclasses.dataclass
class States:
    """Joint states in the file's units, one per row (or a single one, 1-D); ``tau`` (SI
    forces) is derive's inverse dynamics at (q, qd, qdd), so forward dynamics gives qdd back."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray

    def arguments(self, routine: str) -> tuple[np.ndarray, ...]:
        """derive's arguments of ``routine``: (q, qd, qdd), (q,) or (q, qd, tau)."""
        return {"inverse_dynamics": (self.q, self.qd, self.qdd), "mass_matrix": (self.q,),
                "forward_dynamics": (self.q, self.qd, self.tau)}[routine]

    def __getitem__(self, index: int) -> States:
        return States(self.q[index], self.qd[index], self.qdd[index], self.tau[index])


def random_states(numpy_module: Any, count: int, rng: np.random.Generator) -> States:
    """``count`` states with q, q̇, q̈ uniform in (-1, 1) per joint."""
    q, qd, qdd = rng.uniform(-1, 1, size=(3, count, numpy_module.DOF))
    return States(q, qd, qdd, numpy_module.inverse_dynamics(q, qd, qdd))


@dataclasses.dataclass
class DynamicsCall:
    """One implementation of one of derive's dynamics functions (``routine``).

    ``function`` is what is timed, on the arguments ``convert`` makes of derive's arguments of
    one state (not timed); ``answer`` takes derive's arguments and gives the result in
    derive's terms, for the check. ``batched``: ``function`` also takes derive's (N, DOF)
    arrays (and ``out=``); otherwise its batch is a Python loop of single calls.
    """

    implementation: str
    routine: str
    function: Callable[..., Any]
    convert: Callable[..., tuple[Any, ...]]
    answer: Callable[..., np.ndarray]
    batched: bool = False


def same_arguments(*arguments: Any) -> tuple[Any, ...]:
    """derive's arguments as they are, for implementations that take them directly."""
    return arguments


def dynamics_calls(robot: Robot, numpy_module: Any, compiled: Any) -> list[DynamicsCall]:
    """derive's NumPy and compiled dynamics, and the peers' on the same robot file.

    Pinocchio (the oracle's model of the URDF export, armature G²·Jm set): ``rnea``, ``crba``
    (upper triangle) and ``aba`` on its own q, v, τ; the drive friction, which URDF does not
    carry, is added to ``rnea``'s τ by the oracle for the check and taken off τ before
    ``aba``. The toolbox (the oracle's SI ``DHRobot``, drives and friction in its links):
    ``rne``, ``inertia`` and ``accel``; a robot with fixed rows (the Panda's flange), which
    the toolbox carries as joints held at 0 and ``accel`` would let move, gets the oracle's
    forward dynamics instead (``inertia`` and ``rne`` of the toolbox, then a linear solve).
    """
    calls = [DynamicsCall(implementation, routine, getattr(module, routine), same_arguments,
                          getattr(module, routine), batched=True)
             for implementation, module in (("derive NumPy", numpy_module),
                                            ("derive compiled C", compiled))
             for routine in DYNAMICS_ROUTINES]

    oracle = pinocchio_dynamics(robot)
    model, data = oracle.model, oracle.data

    def aba_arguments(q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> tuple[Any, ...]:
        torque = np.zeros(model.nv)
        torque[oracle.velocity_columns] = tau - oracle.friction(qd)
        return model, data, oracle.configuration(q), oracle.tangent(qd), torque

    calls += [
        DynamicsCall("Pinocchio", "inverse_dynamics", pinocchio.rnea,
                     lambda q, qd, qdd: (model, data, oracle.configuration(q),
                                         oracle.tangent(qd), oracle.tangent(qdd)),
                     oracle.inverse_dynamics),
        DynamicsCall("Pinocchio", "mass_matrix", pinocchio.crba,
                     lambda q: (model, data, oracle.configuration(q)), oracle.mass_matrix),
        DynamicsCall("Pinocchio", "forward_dynamics", pinocchio.aba, aba_arguments,
                     oracle.forward_dynamics),
    ]

    toolbox = toolbox_dynamics(robot)
    vector = toolbox.toolbox_vector
    calls += [
        DynamicsCall("rtb DHRobot", "inverse_dynamics", toolbox.model.rne,
                     lambda q, qd, qdd: (vector(q), vector(qd), vector(qdd)),
                     toolbox.inverse_dynamics),
        DynamicsCall("rtb DHRobot", "mass_matrix", toolbox.model.inertia,
                     lambda q: (vector(q),), toolbox.mass_matrix),
    ]
    if toolbox.has_fixed_rows:
        calls.append(DynamicsCall("rtb DHRobot", "forward_dynamics", toolbox.forward_dynamics,
                                  same_arguments, toolbox.forward_dynamics))
    else:
        calls.append(DynamicsCall("rtb DHRobot", "forward_dynamics", toolbox.model.accel,
                                  lambda q, qd, tau: (vector(q), vector(qd), tau),
                                  toolbox.forward_dynamics))
    return calls


def call_name(call: DynamicsCall) -> str:
    """'derive NumPy inverse_dynamics' or 'Pinocchio rnea' (for messages)."""
    function = PEER_FUNCTIONS.get(call.implementation, {}).get(call.routine, call.routine)
    return f"{call.implementation} {function}"


def check_dynamics(robot: Robot, calls: list[DynamicsCall], states: States) -> None:
    """Every call agrees with derive's NumPy module, one state at a time, at ``states``;
    derive's batched calls (fresh array and ``out=``) on all of them at once too. Stops the
    run (``SystemExit``) at the first disagreement beyond ``DYNAMICS_TOLERANCE``."""
    numpy_calls = {call.routine: call for call in calls if call.implementation == "derive NumPy"}
    for routine, reference in numpy_calls.items():
        expected = np.array([reference.function(*states[i].arguments(routine))
                             for i in range(len(states.q))])
        allowed = DYNAMICS_TOLERANCE * (1 + np.abs(expected).max())

        def require(actual: Any, what: str) -> None:
            deviation = np.abs(np.asarray(actual) - expected).max()
            if not deviation <= allowed:  # also catches NaN
                raise SystemExit(
                    f"{robot.name}: {what} disagrees with derive's NumPy {routine}: largest "
                    f"difference {deviation:.3g}, allowed {allowed:.3g} ({DYNAMICS_TOLERANCE:g} "
                    "of the largest entry, plus as much absolute); benchmark aborted")

        for call in calls:
            if call.routine != routine:
                continue
            require([call.answer(*states[i].arguments(routine)) for i in range(len(states.q))],
                    call_name(call))
            if call.batched:
                arguments = states.arguments(routine)
                require(call.function(*arguments), f"{call_name(call)} on a batch")
                require(call.function(*arguments, out=np.empty_like(expected)),
                        f"{call_name(call)} on a batch with out=")


def dynamics_batch_times(calls: list[DynamicsCall], states: States,
                         settings: Settings) -> DynamicsBatched:
    """Seconds per state (and states used) of derive's functions on all of ``states`` at once
    (into a fresh array, and ``out=`` a preallocated one) and of the peers' in a Python loop
    over the first ``DYNAMICS_LOOP_SIZES`` of them."""
    times: DynamicsBatched = {}
    count = len(states.q)
    for call in calls:
        if call.batched:
            arguments = states.arguments(call.routine)
            out = np.empty_like(call.function(*arguments))
            times.setdefault(call.implementation, {})[call.routine] = (batch_time(
                lambda f=call.function, a=arguments: f(*a), count, settings), count)
            times.setdefault(f"{call.implementation} out=", {})[call.routine] = (batch_time(
                lambda f=call.function, a=arguments, out=out: f(*a, out=out), count, settings),
                count)
        else:
            used = DYNAMICS_LOOP_SIZES[call.implementation]
            inputs = [call.convert(*states[i].arguments(call.routine)) for i in range(used)]
            times.setdefault(call.implementation, {})[call.routine] = (batch_time(
                lambda f=call.function, inputs=inputs: [f(*value) for value in inputs],
                used, settings), used)
        gc.collect()
    return times


def dynamics_benchmark(robot: Robot, compiled: Any, settings: Settings,
                       report: Callable[[str], None]) -> tuple[DynamicsSingle, DynamicsBatched]:
    """Check every implementation, then time single calls and batches of ``DYNAMICS_BATCH``
    states (see :func:`dynamics_batch_times`)."""
    report(f"{robot.name}: dynamics (deriving the NumPy module in memory)")
    numpy_module = import_generated(robot, "numpy")
    calls = dynamics_calls(robot, numpy_module, compiled)
    rng = np.random.default_rng(11)
    check_dynamics(robot, calls, random_states(numpy_module, 5, rng))
    report(f"{robot.name}: single dynamics calls")
    state = random_states(numpy_module, 1, rng)[0]
    single = per_call({
        # Defaults bind this call's function and converted arguments now, not at call time.
        (call.implementation, call.routine):
            (lambda f=call.function, arguments=call.convert(*state.arguments(call.routine)):
             f(*arguments))
        for call in calls}, settings)
    report(f"{robot.name}: batched dynamics")
    batched = dynamics_batch_times(calls, random_states(numpy_module, DYNAMICS_BATCH, rng),
                                   settings)
    return single, batched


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


def in_fresh_interpreter(script: str, *arguments: str, timeout: float | None = None) -> float:
    """The number the script prints last, run in a new interpreter from the repository."""
    result = subprocess.run([sys.executable, "-c", script, *arguments], cwd=REPO,
                            capture_output=True, text=True, check=True, timeout=timeout)
    return float(result.stdout.split()[-1])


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


# argv: a standard-DH robot file. Prints the seconds to multiply its link transforms and
# sympy.simplify every entry of each H_0^i (link by link): the naive closed form.
SIMPLIFY_SCRIPT = """
import sys, time
import sympy as sp
import derive
from derive.symbolic.kinematics import dh_row
robot = derive.load_robot(sys.argv[1])
symbols = {joint.name: sp.Symbol(joint.name, real=True) for joint in robot.moving_joints}
started = time.perf_counter()
frame = sp.eye(4)
for joint in robot.joints:
    theta, d, a, alpha = dh_row(joint, symbols)
    ct, st, ca, sa = sp.cos(theta), sp.sin(theta), sp.cos(alpha), sp.sin(alpha)
    link = sp.Matrix([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                      [0, sa, ca, d], [0, 0, 0, 1]])
    frame = (frame * link).applyfunc(sp.simplify)
print(time.perf_counter() - started)
"""
SIMPLIFY_TIMEOUT = {True: 30.0, False: 120.0}  # seconds per chain, quick run or full


def simplify_baseline(path: Path, timeout: float) -> float | None:
    """Seconds of :data:`SIMPLIFY_SCRIPT` on ``path``, None when it exceeds ``timeout``."""
    try:
        return in_fresh_interpreter(SIMPLIFY_SCRIPT, str(path), timeout=timeout)
    except subprocess.TimeoutExpired:
        return None


def generated_operations(path: Path, routine: str) -> int:
    """Arithmetic operations and calls in the generated NumPy module's ``_<routine>_block``."""
    tree = ast.parse(path.read_text())
    (function,) = [node for node in tree.body
                   if isinstance(node, ast.FunctionDef) and node.name == f"_{routine}_block"]
    return sum(isinstance(node, ast.BinOp | ast.UnaryOp | ast.Call) for node in ast.walk(function))


def scaling(settings: Settings, report: Callable[[str], None],
            stopped: dict[int, float]) -> list[dict[str, Any]]:
    """Derivation time and generated-code size of random chains, per joint count; the
    chains the derivation budget stops go into ``stopped`` (joints → seconds until then)."""
    rows = []
    simplify_finishes = True  # until a shorter chain has timed out
    with tempfile.TemporaryDirectory(prefix="derive-chains-") as folder:
        for joints in settings.chains:
            path = Path(folder) / f"chain_{joints}.toml"
            path.write_text(random_chain(joints))
            simplified = None
            if simplify_finishes:
                simplified = simplify_baseline(path, SIMPLIFY_TIMEOUT[settings is QUICK])
                simplify_finishes = simplified is not None
                report(f"  chain of {joints:2d} joints: SymPy simplify baseline "
                       + (f"{simplified:.2f} s" if simplified is not None else "timed out"))
            out = Path(folder) / f"out_{joints}"
            started = time.perf_counter()
            result = subprocess.run(
                [sys.executable, "-m", "derive", "generate", str(path), "--out", str(out)],
                cwd=REPO, capture_output=True, text=True, check=False,
            )
            wall = time.perf_counter() - started
            if result.returncode != 0 and "needs more than" in result.stderr:
                # The derivation budget (derive/symbolic/budget.py) stops chains beyond its bound.
                report(f"  chain of {joints:2d} joints: stopped by the derivation budget "
                       f"after {wall:.1f} s")
                stopped[joints] = wall
                continue
            if result.returncode != 0:
                raise RuntimeError(f"derive generate {path.name} failed: {result.stderr.strip()}")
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
                "simplify": simplified,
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
          ("in-process", "inside", "s--"),
          ("baseline: SymPy simplify of each H_0^i", "simplify", "x:")]),
        ("Generated NumPy code (after CSE)", "operations per call",
         [("jacobian", "jacobian_ops", "o-"), ("forward", "forward_ops", "s--")]),
        ("Generated file sizes", "size (kB)",
         [("kinematics_numpy.py", "numpy_bytes", "o-"), ("kinematics_casadi.py", "casadi_bytes", "s--"),
          ("derivation.tex", "latex_bytes", "^:")]),
    ]
    for axis, (title, label, series) in zip(axes, panels, strict=True):
        for name, key, style in series:
            scale = 1e-3 if key.endswith("bytes") else 1.0
            measured = [(row["joints"], row[key] * scale) for row in rows if row[key] is not None]
            if measured:
                axis.plot(*zip(*measured, strict=True), style, label=name)
        axis.set_yscale("log")
        axis.set_xticks(joints)
        axis.set_xlabel("joints in the random chain")
        axis.set_ylabel(label)
        axis.set_title(title)
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(fontsize=8)
    axes[0].axhline(60, color="grey", lw=0.8, ls=":")
    axes[0].annotate("targets: 12 and 32 joints ≤ 60 s", (joints[0], 60),
                     textcoords="offset points", xytext=(2, 4), fontsize=8, color="grey")
    axes[0].axhline(15, color="grey", lw=0.8, ls=":")
    axes[0].annotate("target: 16 joints ≤ 15 s", (joints[0], 15), textcoords="offset points",
                     xytext=(2, 4), fontsize=8, color="grey")
    figure.suptitle("derive on seeded random chains without parallel axes "
                    "(numpy, casadi and latex targets; the recursive form from 10 joints on)",
                    fontsize=11)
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


def batch_size_text(count: int) -> str:
    """1e5 for 100000."""
    return f"{count:.0e}".replace("+0", "")


def dynamics_markdown(single: dict[str, DynamicsSingle],
                      batched: dict[str, DynamicsBatched]) -> list[str]:
    """The dynamics sections: single calls per routine, then batches per robot."""
    robots = [TITLES[name] for name in DYNAMICS_ROBOTS]
    implementations = list(dict.fromkeys(key for key, _ in single[DYNAMICS_ROBOTS[0]]))
    lines = []
    for routine in DYNAMICS_ROUTINES:
        peers = ", ".join(f"{peer} `{functions[routine]}`"
                          for peer, functions in PEER_FUNCTIONS.items())
        lines += ["", f"## Single `{routine}` call (one state; {peers})", ""]
        rows = []
        for implementation in implementations:
            cells = []
            for name in DYNAMICS_ROBOTS:
                value = single[name][(implementation, routine)]
                base = single[name][("derive NumPy", routine)]
                cells.append(f"{seconds_text(value)} ({value / base:.2g}×)")
            rows.append([implementation, *cells])
        lines += table(["implementation", *robots], rows)
    lines += ["", "One state: q, q̇, q̈ uniform in (-1, 1) per joint, τ = derive's inverse "
              "dynamics there; every implementation was first checked against derive's NumPy "
              f"module at 5 such states (to {DYNAMICS_TOLERANCE:g} of the largest entry) — "
              "Pinocchio and the toolbox through `derive.check.oracles`, the full τ: rigid bodies, "
              "armature G²·Jm and drive friction. derive NumPy: the generated module's scalar "
              "path (1-D input); derive compiled C: `derive.compiled.functions.compiled_functions(robot)`, "
              "arguments by position. Pinocchio: the oracle's model of the URDF export with "
              "`model.armature` = G²·Jm, timed on its own q, v, a (converted beforehand); URDF "
              "has no drive friction, so `rnea` omits it (the check adds it) and `aba` gets τ "
              "minus it; `crba` fills the upper triangle only. rtb DHRobot: the oracle's SI "
              "model built from the same file (motor inertia and friction in its links): its C "
              "`rne`; `inertia` is one `rne` call on DOF unit accelerations, `accel` that, one "
              "more `rne` and a linear solve (Walker and Orin's method 1). The Panda's flange is a "
              "fixed row, which the toolbox carries as an eighth joint held at 0 and `accel` "
              "would let move: its toolbox forward dynamics is the oracle's `inertia`, `rne` "
              "and a linear solve on the seven moving joints instead."]

    size = batch_size_text(DYNAMICS_BATCH)
    lines += ["", f"## Batched dynamics, N = {size} states (ns per state)", ""]
    for name in DYNAMICS_ROBOTS:
        lines += [f"### {TITLES[name]}", ""]
        rows = []
        for implementation, results in batched[name].items():
            cells = []
            for routine in DYNAMICS_ROUTINES:
                value, used = results[routine]
                base = batched[name]["derive NumPy"][routine][0]
                note = "" if used == DYNAMICS_BATCH else f" ‡{batch_size_text(used)}"
                cells.append(f"{value * 1e9:,.0f} ({value / base:.2g}×){note}")
            rows.append([implementation, *cells])
        lines += table(["implementation", *(f"`{routine}`" for routine in DYNAMICS_ROUTINES)],
                       rows)
        lines.append("")
    lines += [f"derive: one call on ({size}, DOF) arrays, into a fresh array or (`out=`) a "
              "preallocated one. ‡ a Python loop of single calls over this many states, "
              "converted beforehand (neither peer has a batched call)."]
    return lines


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and sizes (~5 min)")
    parser.add_argument("--out", type=Path, default=REPO / "benchmarks" / "RESULTS.md")
    parser.add_argument("--plot", type=Path, default=REPO / "docs" / "scaling.png")
    arguments = parser.parse_args(argv)
    settings = QUICK if arguments.quick else Settings()
    started = time.perf_counter()
    lines: list[str] = []

    def say(line: str = "") -> None:
        print(line, flush=True)

    # Derivation of the built-in robots: of the kinematics alone (copies of the files without
    # the inertial data) and, for the dynamics benchmark's robots, of the files as they are;
    # operation counts before and after simplification.
    say("derivation + generation (python -m derive generate ROBOT), all default targets:")
    derivation: dict[str, tuple[float, float]] = {}
    dynamics_derivation: dict[str, tuple[float, float]] = {}
    operations: dict[str, tuple[dict[str, int], dict[str, int]]] = {}
    kinematics: dict[str, Kinematics] = {}
    kinematics_robots: dict[str, Robot] = {}
    with (tempfile.TemporaryDirectory(prefix="derive-robots-") as copies,
          tempfile.TemporaryDirectory(prefix="derive-cache-") as cache):
        for name in ROBOTS:
            path = kinematics_only_copy(name, Path(copies))
            kinematics_robots[name] = load_robot(path)
            derivation[name] = derivation_times(path, settings.derivation_runs)
            kinematics[name] = derive_kinematics(kinematics_robots[name])
            operations[name] = (operation_counts(untidied(kinematics[name])),
                                operation_counts(kinematics[name]))
            say(f"  {name}, kinematics only: {derivation[name][0]:.2f} s wall, "
                f"{derivation[name][1]:.2f} s in-process")
        for name in DYNAMICS_ROBOTS:
            dynamics_derivation[name] = derivation_times(name, settings.derivation_runs)
            say(f"  {name}, with dynamics: {dynamics_derivation[name][0]:.2f} s wall, "
                f"{dynamics_derivation[name][1]:.2f} s in-process")

        # The compiled path: first call (derive, write C, compile) and cached load, of the
        # kinematics alone and, for the dynamics benchmark, of the files as they are.
        compiled: dict[str, Any] = {}
        compile_times: dict[str, tuple[float, float]] = {}
        dynamics_compiled: dict[str, Any] = {}
        dynamics_compile_times: dict[str, tuple[float, float]] = {}
        for name in ROBOTS:
            compiled[name], compile_times[name] = first_and_cached(kinematics_robots[name], cache)
            say(f"  compiled {name}, kinematics only: {compile_times[name][0]:.2f} s first, "
                f"{compile_times[name][1] * 1e3:.1f} ms cached")
        for name in DYNAMICS_ROBOTS:
            dynamics_compiled[name], dynamics_compile_times[name] = first_and_cached(name, cache)
            say(f"  compiled {name}, with dynamics: {dynamics_compile_times[name][0]:.2f} s "
                f"first, {dynamics_compile_times[name][1] * 1e3:.1f} ms cached")

        single: dict[str, dict[str, dict[str, float]]] = {"forward": {}, "jacobian": {}}
        batched: dict[str, dict[str, dict[int, tuple[float, int]]]] = {}
        for name in ROBOTS:
            robot = kinematics_robots[name]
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

        dynamics_single: dict[str, DynamicsSingle] = {}
        dynamics_batched: dict[str, DynamicsBatched] = {}
        for name in DYNAMICS_ROBOTS:
            dynamics_single[name], dynamics_batched[name] = dynamics_benchmark(
                load_robot(name), dynamics_compiled[name], settings, say)

    say("repeat in one process, raw float angles:")
    repeats = repeat_times(settings, say)
    raw_floats = raw_float_times(settings, say)
    say("scaling: random chains")
    stopped: dict[int, float] = {}
    chains = scaling(settings, lambda line: say(line), stopped)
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
              "reports for deriving and rendering in-process: of a copy of the built-in file "
              "without its inertial and drive fields (kinematics only), and of the file as it "
              "is (kinematics and dynamics) for the robots of the dynamics benchmark. "
              "Operations: SymPy `count_ops` after CSE, of the chain multiplied out without "
              "simplification → as derived (angle sums folded, sin² + cos² folded in the "
              "Jacobian).", ""]
    rows = []
    for name in ROBOTS:
        before, after = operations[name]
        with_dynamics = (["—", "—"] if name not in dynamics_derivation else
                         [f"{value:.2f} s" for value in dynamics_derivation[name]])
        rows.append([TITLES[name], f"{kinematics_robots[name].dof}",
                     f"{derivation[name][0]:.2f} s", f"{derivation[name][1]:.2f} s",
                     *with_dynamics, f"{before['forward']} → {after['forward']}",
                     f"{before['jacobian']} → {after['jacobian']}"])
    lines += table(["robot", "DOF", "kinematics: wall", "in-process", "with dynamics: wall",
                    "in-process", "forward ops", "jacobian ops"], rows)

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
              "and `.full()` out; derive compiled C: `derive.compiled.functions.compiled_functions(robot)`, "
              "CasADi-generated C through `Function.buffer()`; rtb ETS: `DHRobot.ets()` "
              "(`eval`, `jacob0`); Pinocchio: `forwardKinematics` + `updateFramePlacement`, "
              "`computeFrameJacobian(..., LOCAL_WORLD_ALIGNED)` on the URDF of `derive.check.urdf_export`; "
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
              "`derive.compiled.functions.compiled_functions(robot)`: first call with an empty cache "
              "(derive, write the C of the dense and mapped Functions, compile with "
              "`cc -O2`), then a call that finds the library in the cache (keyed by content); "
              "of the kinematics-only copy (whose library the kinematics tables above use) and "
              "of the file as it is, with the dynamics routines (used below).", ""]
    rows = []
    for name in ROBOTS:
        first, cached = compile_times[name]
        with_dynamics = (["—", "—"] if name not in dynamics_compile_times else
                         [f"{dynamics_compile_times[name][0]:.2f} s",
                          f"{dynamics_compile_times[name][1] * 1e3:.1f} ms"])
        rows.append([TITLES[name], f"{first:.2f} s", f"{cached * 1e3:.1f} ms", *with_dynamics])
    lines += table(["robot", "kinematics: first call (derive + C + compile)", "cached",
                    "with dynamics: first call", "cached"], rows)
    lines += dynamics_markdown(dynamics_single, dynamics_batched)

    time_growth = growth(chains, "wall")
    ops_growth = growth(chains, "jacobian_ops")
    size_growth = growth(chains, "numpy_bytes")
    lines += ["", "## Scaling with the number of joints", "",
              "Seeded random chains (`random_chain` in this script): about one prismatic row "
              "in four, every twist angle in ±(10°, 80°), so no two joint axes are parallel "
              "and nothing folds — the worst case. Operations: arithmetic operations and calls "
              "in the generated NumPy module's block function (after CSE); 'omitted': matrices "
              "the LaTeX write-up gives by their definition (H_0^i = H_0^{i-1} A_i) because an "
              "entry exceeds its print budget. SymPy simplify baseline: the link transforms "
              "multiplied and every entry of each H_0^i `sympy.simplify`-ed, link by link "
              f"(`SIMPLIFY_SCRIPT`; 'timed out': more than {SIMPLIFY_TIMEOUT[settings is QUICK]:.0f} s, "
              "after which longer chains are not tried).", "", "![scaling](../docs/scaling.png)", ""]
    lines += table(["joints", "wall", "in-process", "SymPy simplify baseline", "jacobian ops",
                    "forward ops", "kinematics_numpy.py", "kinematics_casadi.py", "derivation.tex",
                    "omitted"],
                   [[str(row["joints"]), f"{row['wall']:.2f} s", f"{row['inside']:.2f} s",
                     "timed out" if row["simplify"] is None else f"{row['simplify']:.2f} s",
                     str(row["jacobian_ops"]), str(row["forward_ops"]),
                     f"{row['numpy_bytes'] / 1e3:.0f} kB", f"{row['casadi_bytes'] / 1e3:.0f} kB",
                     f"{row['latex_bytes'] / 1e3:.0f} kB", str(row["omitted"])]
                    for row in chains])
    if stopped:
        lines += ["", "Stopped by the derivation budget (`derive/symbolic/budget.py`, exit 2 with one line): "
                  + ", ".join(f"{joints} joints after {wall:.1f} s" for joints, wall in stopped.items())
                  + "."]
    last, before = chains[-1], chains[-2]
    lines += ["", f"Growth (least squares in log–log, chains of 4 joints and more): derivation "
              f"wall time ∝ n^{time_growth:.1f}, Jacobian operations ∝ n^{ops_growth:.1f}, NumPy "
              f"module size ∝ n^{size_growth:.1f}. The generated code grows polynomially (CSE "
              "keeps the nested products shared), where the closed forms written out grow "
              "exponentially (each row multiplies every entry's terms by about three). The "
              f"derivation time grows fastest at the long end — from {before['joints']} to "
              f"{last['joints']} joints ×{last['wall'] / before['wall']:.1f} — because SymPy's "
              "constructors still walk parts of those trees in full."]

    lines += ["", f"## {KINEMATICS_TARGETS_MD}", "",
              "Generation times of the kinematics-only copies (what issue 8 measured).", ""]
    lines += table(["target", "measured", "met"], kinematics_targets(
        derivation, chains, single, batched, settings))
    lines += ["", "## Repeat in one process", "",
              "Seconds of `derive.generate(ROBOT)` in a fresh interpreter, of the same call after "
              "`derive_kinematics(load_robot(ROBOT))` in that interpreter (the README's usage), "
              "and of one `derive.generate` of every robot of the row against the sum of fresh "
              f"runs (each in its own subprocess, median of {settings.derivation_runs}; imports "
              "not included).", ""]
    lines += table(["robot", "fresh", "after derive_kinematics", "ratio"],
                   [[label, f"{fresh:.2f} s", f"{after:.2f} s", f"{after / fresh:.2f}×"]
                    for label, (fresh, after) in repeats.items()])
    lines += ["", "## Raw float angles", "",
              "`derive_kinematics` in a fresh interpreter (median of "
              f"{max(3, settings.derivation_runs)}) of the kinematics-only copy as written (degrees) and "
              "of the same file in radians written as the toolbox prints them "
              "(`alpha = 1.5707963267948966`).", ""]
    lines += table(["robot", "exact angles", "raw floats", "ratio", "same DH values after snapping"],
                   [[TITLES[name], f"{exact:.2f} s", f"{raw:.2f} s", f"{raw / exact:.2f}×",
                     "yes" if same else "**no**"]
                    for name, (exact, raw, same) in raw_floats.items()])
    lines += ["", f"## {PERFORMANCE_TARGETS_MD}", ""]
    lines += table(["target", "measured", "met"], performance_targets(
        single, repeats, raw_floats, chains, stopped))
    lines += ["", f"## {DYNAMICS_TARGETS_MD}", ""]
    lines += table(["target", "measured", "met"], dynamics_targets(
        dynamics_derivation, dynamics_single, dynamics_batched))
    lines.append("")
    text = "\n".join(lines)
    arguments.out.parent.mkdir(parents=True, exist_ok=True)
    arguments.out.write_text(text, encoding="utf-8")
    say()
    say(text)
    say(f"\nwrote {arguments.out} and {arguments.plot} in {runtime:.0f} s")
    return 0


def target_row(text: str, value: float | None, limit: float, unit: str, scale: float) -> list[str]:
    """(target, measured, met) of a target ``value * scale <= limit``; None: not measured."""
    if value is None:
        return [text, "not measured (--quick)", "—"]
    return [text, f"{value * scale:.3g} {unit}", "yes" if value * scale <= limit else "**no**"]


def kinematics_targets(derivation: dict[str, tuple[float, float]], chains: list[dict[str, Any]],
                       single: dict[str, dict[str, dict[str, float]]],
                       batched: dict[str, dict[str, dict[int, tuple[float, int]]]],
                       settings: Settings) -> list[list[str]]:
    """Rows (target, measured, met) for issue 8's numeric targets."""
    rows = []

    def row(*arguments: Any) -> None:
        rows.append(target_row(*arguments))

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


def performance_targets(single: dict[str, dict[str, dict[str, float]]],
                        repeats: dict[str, tuple[float, float]],
                        raw_floats: dict[str, tuple[float, float, bool]],
                        chains: list[dict[str, Any]], stopped: dict[int, float]) -> list[list[str]]:
    """Rows (target, measured, met) for issue 17's numeric targets."""
    rows = []
    for joints, limit in ((16, 15), (32, 60)):
        measured = [chain["wall"] for chain in chains if chain["joints"] == joints]
        if measured:
            rows.append(target_row(f"derive generate, {joints}-joint random chain ≤ {limit} s",
                                   measured[0], limit, "s", 1))
        elif joints in stopped:
            rows.append([f"derive generate, {joints}-joint random chain ≤ {limit} s",
                         f"stopped by the budget after {stopped[joints]:.1f} s", "**no**"])
    for label, (fresh, after) in repeats.items():
        rows.append(target_row(f"repeat: {label} (repeated / fresh ≤ 1.1)", after / fresh, 1.1, "×", 1))
    for name, (exact, raw, _) in raw_floats.items():
        rows.append(target_row(f"raw floats: {TITLES[name]} (raw / exact ≤ 1.5)", raw / exact, 1.5, "×", 1))
    for kind in ("jacobian", "forward"):
        compiled = single[kind]["derive compiled C"]["puma560"]
        pinocchio_time = single[kind]["Pinocchio"]["puma560"]
        rows.append(target_row(f"compiled single {kind}, Puma 560 ≤ 0.3 µs", compiled, 0.3, "µs", 1e6))
        rows.append(target_row("… ≥ 2× faster than Pinocchio (compiled / Pinocchio ≤ 0.5)",
                               compiled / pinocchio_time, 0.5, "×", 1))
    return rows


def dynamics_targets(derivation: dict[str, tuple[float, float]],
                     single: dict[str, DynamicsSingle],
                     batched: dict[str, DynamicsBatched]) -> list[list[str]]:
    """Rows (target, measured, met) for issue 11's numeric targets."""
    rows = [target_row(f"derive generate {TITLES[name]} with dynamics ≤ {limit} s (wall)",
                       derivation[name][0], limit, "s", 1)
            for name, limit in (("puma560", 30), ("panda", 90))]
    for name in DYNAMICS_ROBOTS:
        for routine in DYNAMICS_ROUTINES:
            ratio = (single[name][("derive compiled C", routine)]
                     / single[name][("Pinocchio", routine)])
            rows.append(target_row(
                f"compiled single {routine}, {TITLES[name]}, at or below Pinocchio's "
                f"`{PEER_FUNCTIONS['Pinocchio'][routine]}` (compiled / Pinocchio ≤ 1)",
                ratio, 1, "×", 1))
    puma, size = batched["puma560"], batch_size_text(DYNAMICS_BATCH)
    rows.append(target_row(f"compiled batched inverse_dynamics, Puma 560, {size} (fresh array) "
                           "≤ 300 ns", puma["derive compiled C"]["inverse_dynamics"][0],
                           300, "ns", 1e9))
    rows.append(target_row(f"NumPy batched inverse_dynamics, Puma 560, {size} (fresh array) "
                           "≤ 1.5 µs", puma["derive NumPy"]["inverse_dynamics"][0],
                           1.5, "µs", 1e6))
    return rows


if __name__ == "__main__":
    sys.exit(main())
