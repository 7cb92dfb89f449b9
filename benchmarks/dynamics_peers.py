"""derive's dynamics (NumPy, compiled C) against Pinocchio's ``rnea``/``crba``/``aba`` and the
toolbox's ``rne``/``inertia``/``accel``: the calls, their check, single-call and batched
times, the Markdown sections and issue 11's targets."""

from __future__ import annotations

import dataclasses
import gc
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio

from benchmarks.timing import (TITLES, Settings, batch_cell, batch_size_text, batch_time,
                               per_call, ratio_cell, table, target_row)
from derive.check.oracles import pinocchio_dynamics, toolbox_dynamics
from derive.model.robot import Robot
from derive.output.render import import_generated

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
DYNAMICS_TARGETS_MD = "Targets of issue 11"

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
        rows = [[implementation, *(ratio_cell(single[name][(implementation, routine)],
                                              single[name][("derive NumPy", routine)])
                                   for name in DYNAMICS_ROBOTS)]
                for implementation in implementations]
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
        rows = [[implementation, *(batch_cell(*results[routine],
                                              batched[name]["derive NumPy"][routine][0],
                                              DYNAMICS_BATCH)
                                   for routine in DYNAMICS_ROUTINES)]
                for implementation, results in batched[name].items()]
        lines += table(["implementation", *(f"`{routine}`" for routine in DYNAMICS_ROUTINES)],
                       rows)
        lines.append("")
    lines += [f"derive: one call on ({size}, DOF) arrays, into a fresh array or (`out=`) a "
              "preallocated one. ‡ a Python loop of single calls over this many states, "
              "converted beforehand (neither peer has a batched call)."]
    return lines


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
