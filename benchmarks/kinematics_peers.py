"""derive's kinematics paths (NumPy, CasADi, compiled C) against the toolbox, Pinocchio and
SymPy's ``lambdify``: the implementations, their check, single-call and batched-Jacobian
times, the Markdown sections and issue 8's targets."""

from __future__ import annotations

import dataclasses
import gc
from collections.abc import Callable
from typing import Any

import casadi
import numpy as np
import pinocchio
import sympy as sp

from benchmarks.timing import (ROBOTS, TITLES, Settings, batch_cell, batch_time, per_call,
                               ratio_cell, table, target_row)
from derive.check.oracles import PinocchioOracle, ToolboxOracle, full_configuration
from derive.model.robot import Robot
from derive.symbolic.kinematics import Kinematics

# Slow batches (Python loops of single calls, CasADi's virtual machine) are timed once per
# robot on this many configurations: their cost per configuration does not depend on N.
FIXED_SIZES = {"rtb DHRobot": 2_000, "rtb ETS": 20_000, "Pinocchio": 100_000,
               "derive CasADi call": 100_000}
KINEMATICS_TARGETS_MD = "Targets of issue 8"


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


def kinematics_benchmark(robot: Robot, kin: Kinematics, compiled: Any, settings: Settings,
                         report: Callable[[str], None],
                         ) -> tuple[dict[str, dict[str, float]], dict[str, dict[int, tuple[float, int]]]]:
    """Check every implementation, then time them: kind ("forward", "jacobian") →
    implementation → seconds per single call, and implementation → batch size →
    (seconds per configuration, configurations used) of the batched Jacobians."""
    items = implementations(robot, kin, compiled)
    rng = np.random.default_rng(8)
    check_implementations(robot, items, rng.uniform(-1, 1, size=(5, robot.dof)))
    q = rng.uniform(-1, 1, size=robot.dof)
    report(f"{robot.name}: single calls")
    calls = {
        # Defaults bind this item's function and converted input now, not at call time.
        (item.name, kind): (lambda f=getattr(item, kind), value=item.convert(q): f(value))
        for item in items for kind in ("forward", "jacobian")
        if getattr(item, kind) is not None
    }
    single: dict[str, dict[str, float]] = {"forward": {}, "jacobian": {}}
    for (implementation, kind), value in per_call(calls, settings).items():
        single[kind][implementation] = value
    report(f"{robot.name}: batched Jacobians")
    batched = {item.name: {} for item in items if item.batch or item.name in FIXED_SIZES}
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
            batched[item.name] = {count: (value, used) for count in settings.batches}
    for count in settings.batches:
        configurations = rng.uniform(-1, 1, size=(count, robot.dof))
        for item in items:
            if item.batch is not None and item.name not in FIXED_SIZES:
                batched[item.name][count] = (batch_time(
                    lambda item=item, q=configurations: item.batch(q), count, settings), count)
        del configurations
        gc.collect()
    return single, batched


def kinematics_markdown(single: dict[str, dict[str, dict[str, float]]],
                        batched: dict[str, dict[str, dict[int, tuple[float, int]]]],
                        settings: Settings) -> list[str]:
    """The single-call sections (forward, jacobian) and the batched Jacobians per robot."""
    lines: list[str] = []
    for kind in ("forward", "jacobian"):
        lines += ["", f"## Single `{kind}` call (one configuration)", ""]
        rows = [[implementation, *(ratio_cell(times[name], single[kind]["derive NumPy"][name])
                                   for name in ROBOTS)]
                for implementation, times in single[kind].items()]
        lines += table(["implementation", *(TITLES[name] for name in ROBOTS)], rows)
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
        rows = [[implementation, *(batch_cell(*results[count],
                                              batched[name]["derive NumPy"][count][0], count)
                                   for count in settings.batches)]
                for implementation, results in batched[name].items()]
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
    return lines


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
