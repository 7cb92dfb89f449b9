"""derive's compiled dynamics derivatives against Pinocchio's ``computeRNEADerivatives`` and
``computeABADerivatives`` (issue 26, item 1): the check, single-call times measured in the
same interleaved rounds (with ``rnea`` and ``aba`` beside them), the Markdown section and
the issue's targets."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio

from benchmarks.timing import TITLES, Settings, per_call, seconds_text, table, target_row
from derive.check.oracles import pinocchio_dynamics
from derive.model.robot import Robot

DERIVATIVE_ROBOTS = ("puma560", "panda")
# derive's compiled function → Pinocchio's, timed in the same rounds.
DERIVATIVE_PEERS = {
    "inverse_dynamics": "rnea",
    "forward_dynamics": "aba",
    "inverse_dynamics_derivatives": "computeRNEADerivatives",
    "forward_dynamics_derivatives": "computeABADerivatives",
}
DERIVATIVE_TOLERANCE = 1e-9  # of the largest entry of Pinocchio's matrix
DERIVATIVE_TARGETS_MD = "Targets of issue 26, item 1"

# One robot's times: {(implementation, routine): seconds per call}.
DerivativeSingle = dict[tuple[str, str], float]


def _friction_slope(oracle: Any, qd: np.ndarray, step: float = 1e-6) -> np.ndarray:
    """diag(∂friction/∂q̇) (DOF, DOF) in the file's units: viscous G²B per joint (friction is
    linear in q̇ on either side of 0, so a central difference away from 0 is exact)."""
    return np.diag([(oracle.friction(qd + step * unit) - oracle.friction(qd - step * unit))[index]
                    / (2 * step) for index, unit in enumerate(np.eye(len(qd)))])


def check_derivatives(robot: Robot, compiled: Any, oracle: Any, rng: np.random.Generator) -> None:
    """derive's compiled derivatives agree with Pinocchio's at 5 states (its URDF has no drive
    friction: the oracle's viscous slope is added to ∂τ/∂q̇, and −M⁻¹ times it to ∂q̈/∂q̇);
    ``SystemExit`` at the first disagreement beyond ``DERIVATIVE_TOLERANCE``."""
    columns = oracle.velocity_columns

    def joints(matrices: Any) -> list[np.ndarray]:
        return [np.array(matrix)[np.ix_(columns, columns)] for matrix in matrices]

    for _ in range(5):
        q, qd, qdd = rng.uniform(-1, 1, size=(3, robot.dof))
        configuration, velocity = oracle.configuration(q), oracle.tangent(qd)
        scale = oracle.scale  # Pinocchio's derivatives are per metre; derive's per file unit
        slope = _friction_slope(oracle, qd)  # per file unit of q̇
        dtau_dq, dtau_dv, _ = joints(pinocchio.computeRNEADerivatives(
            oracle.model, oracle.data, configuration, velocity, oracle.tangent(qdd)))
        expected = {"inverse_dynamics_derivatives": (dtau_dq * scale, dtau_dv * scale + slope)}
        tau = compiled.inverse_dynamics(q, qd, qdd)
        torque = np.zeros(oracle.model.nv)
        torque[columns] = tau - oracle.friction(qd)
        ddq_dq, ddq_dv, inverse = joints(pinocchio.computeABADerivatives(
            oracle.model, oracle.data, configuration, velocity, torque))
        expected["forward_dynamics_derivatives"] = (
            ddq_dq * scale / scale[:, None], (ddq_dv - inverse @ (slope / scale)) * scale / scale[:, None],
            inverse / scale[:, None])
        arguments = {"inverse_dynamics_derivatives": (q, qd, qdd),
                     "forward_dynamics_derivatives": (q, qd, tau)}
        for routine, matrices in expected.items():
            for actual, reference in zip(getattr(compiled, routine)(*arguments[routine]), matrices,
                                         strict=True):
                allowed = DERIVATIVE_TOLERANCE * (1 + np.abs(reference).max())
                deviation = np.abs(actual - reference).max()
                if not deviation <= allowed:
                    raise SystemExit(f"{robot.name}: derive compiled {routine} disagrees with "
                                     f"Pinocchio's {DERIVATIVE_PEERS[routine]}: largest difference "
                                     f"{deviation:.3g}, allowed {allowed:.3g}; benchmark aborted")


def derivative_benchmark(robot: Robot, compiled: Any, settings: Settings,
                         report: Callable[[str], None]) -> DerivativeSingle:
    """Check, then time single calls of derive's compiled functions and Pinocchio's (on its
    own q, v, a or τ, converted beforehand), all in the same interleaved rounds."""
    report(f"{robot.name}: dynamics derivatives against Pinocchio")
    oracle = pinocchio_dynamics(robot)
    model, data = oracle.model, oracle.data
    rng = np.random.default_rng(26)
    check_derivatives(robot, compiled, oracle, rng)
    q, qd, qdd = rng.uniform(-1, 1, size=(3, robot.dof))
    tau = compiled.inverse_dynamics(q, qd, qdd)
    configuration, velocity, acceleration = (oracle.configuration(q), oracle.tangent(qd),
                                             oracle.tangent(qdd))
    torque = np.zeros(model.nv)
    torque[oracle.velocity_columns] = tau - oracle.friction(qd)
    arguments = {"inverse_dynamics": (q, qd, qdd), "forward_dynamics": (q, qd, tau),
                 "inverse_dynamics_derivatives": (q, qd, qdd),
                 "forward_dynamics_derivatives": (q, qd, tau)}
    peer_arguments = {"rnea": acceleration, "aba": torque, "computeRNEADerivatives": acceleration,
                      "computeABADerivatives": torque}
    functions: dict[tuple[str, str], Callable[[], Any]] = {}
    for routine, peer in DERIVATIVE_PEERS.items():
        functions[("derive compiled C", routine)] = (
            lambda f=getattr(compiled, routine), a=arguments[routine]: f(*a))
        functions[("Pinocchio", routine)] = (
            lambda f=getattr(pinocchio, peer), last=peer_arguments[peer]:
            f(model, data, configuration, velocity, last))
    return per_call(functions, settings)


def derivative_markdown(single: dict[str, DerivativeSingle]) -> list[str]:
    """The section: per routine, derive compiled, Pinocchio and their ratio per robot."""
    robots = [TITLES[name] for name in DERIVATIVE_ROBOTS]
    rows = []
    for routine, peer in DERIVATIVE_PEERS.items():
        cells = []
        for name in DERIVATIVE_ROBOTS:
            mine = single[name][("derive compiled C", routine)]
            theirs = single[name][("Pinocchio", routine)]
            cells.append(f"{seconds_text(mine)} / {seconds_text(theirs)} ({mine / theirs:.2f}×)")
        rows.append([f"`{routine}` / `{peer}`", *cells])
    return ["", "## Dynamics derivatives: compiled single calls against Pinocchio", "",
            *table(["derive compiled / Pinocchio", *robots], rows), "",
            "One state (q, q̇, q̈ uniform in (-1, 1), τ derive's inverse dynamics there), all "
            "eight calls timed in the same interleaved rounds; each derive result was first "
            f"checked against Pinocchio's at 5 states (to {DERIVATIVE_TOLERANCE:g} of the "
            "largest entry; Pinocchio's URDF has no drive friction, whose viscous slope the "
            "check adds). derive: `compiled_functions(robot)`, the tuples of "
            "`inverse_dynamics_derivatives` (∂τ/∂q, ∂τ/∂q̇) and `forward_dynamics_derivatives` "
            "(∂q̈/∂q, ∂q̈/∂q̇, ∂q̈/∂τ); Pinocchio: its Python bindings on its own q, v, a or τ "
            "(converted beforehand), returning (∂τ/∂q, ∂τ/∂v, ∂τ/∂a) and (∂q̈/∂q, ∂q̈/∂v, M⁻¹). "
            "derive's C is compiled on this machine for its CPU (`-march=native`, "
            "`derive.compiled.cache.machine_flags`); Pinocchio is the pip wheel, built for any "
            "x86-64."]


def derivative_targets(single: dict[str, DerivativeSingle]) -> list[list[str]]:
    """Rows (target, measured, met): compiled at most half of Pinocchio's time."""
    rows = []
    for name in DERIVATIVE_ROBOTS:
        for routine, peer in DERIVATIVE_PEERS.items():
            ratio = single[name][("derive compiled C", routine)] / single[name][("Pinocchio", routine)]
            rows.append(target_row(f"compiled single {routine}, {TITLES[name]}, ≤ half of "
                                   f"Pinocchio's `{peer}` (same rounds)", ratio, 0.5, "×", 1))
    return rows
