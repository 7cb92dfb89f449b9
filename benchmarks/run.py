"""derive against its peers, in one run: derivation time, single calls, batched Jacobians,
the compiled path (its C extension beside its Python binding), dynamics (inverse dynamics,
mass matrix, forward dynamics, and the compiled derivatives against Pinocchio's), repeated
generation in one process, raw-float angle files, and the scaling of the derivation with the
number of joints (beside a SymPy simplify baseline).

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

This script runs the parts and writes the report; each part is its own module: ``timing``
(timers, tables), ``derivation``, ``kinematics_peers``, ``dynamics_peers``, ``scaling``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))  # benchmarks.*, and the committed generated modules: generated.<robot>

from benchmarks.derivation import (  # noqa: E402
    compile_builtins,
    compiled_markdown,
    derivation_markdown,
    derive_builtins,
    raw_float_markdown,
    raw_float_times,
    repeat_markdown,
    repeat_times,
)
from benchmarks.derivative_peers import (  # noqa: E402
    DERIVATIVE_ROBOTS,
    DERIVATIVE_TARGETS_MD,
    DerivativeSingle,
    derivative_benchmark,
    derivative_markdown,
    derivative_targets,
)
from benchmarks.dynamics_peers import (  # noqa: E402
    DYNAMICS_ROBOTS,
    DYNAMICS_TARGETS_MD,
    DynamicsBatched,
    DynamicsSingle,
    dynamics_benchmark,
    dynamics_markdown,
    dynamics_targets,
)
from benchmarks.kinematics_peers import (  # noqa: E402
    KINEMATICS_TARGETS_MD,
    kinematics_benchmark,
    kinematics_markdown,
    kinematics_targets,
)
from benchmarks.ik_peers import ik_benchmark, ik_markdown  # noqa: E402
from benchmarks.scaling import plot_scaling, scaling, scaling_markdown  # noqa: E402
from benchmarks.timing import QUICK, ROBOTS, TITLES, Settings, machine, table, target_row  # noqa: E402
from derive.model.robot import load_robot  # noqa: E402

PERFORMANCE_TARGETS_MD = "Targets of issue 17"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and sizes (~5 min)")
    parser.add_argument("--out", type=Path, default=REPO / "benchmarks" / "RESULTS.md")
    parser.add_argument("--plot", type=Path, default=REPO / "docs" / "scaling.png")
    arguments = parser.parse_args(argv)
    settings = QUICK if arguments.quick else Settings()
    started = time.perf_counter()

    def say(line: str = "") -> None:
        print(line, flush=True)

    # Derivation of the built-in robots: of the kinematics alone (copies of the files without
    # the inertial data) and, for the dynamics benchmark's robots, of the files as they are;
    # then the compiled path of both, and the peers on the same files.
    say("derivation + generation (python -m derive generate ROBOT), all default targets:")
    with (tempfile.TemporaryDirectory(prefix="derive-robots-") as copies,
          tempfile.TemporaryDirectory(prefix="derive-cache-") as cache):
        derived = derive_builtins(settings, Path(copies), say)
        compiled = compile_builtins(derived.robots, cache, say)
        single: dict[str, dict[str, dict[str, float]]] = {"forward": {}, "jacobian": {}}
        batched: dict[str, dict[str, dict[int, tuple[float, int]]]] = {}
        for name in ROBOTS:
            calls, batched[name] = kinematics_benchmark(
                derived.robots[name], derived.kinematics[name], compiled.kinematics[name],
                settings, say)
            for kind, times in calls.items():
                for implementation, value in times.items():
                    single[kind].setdefault(implementation, {})[name] = value
        dynamics_single: dict[str, DynamicsSingle] = {}
        dynamics_batched: dict[str, DynamicsBatched] = {}
        for name in DYNAMICS_ROBOTS:
            dynamics_single[name], dynamics_batched[name] = dynamics_benchmark(
                load_robot(name), compiled.dynamics[name], settings, say)
        derivative_single: dict[str, DerivativeSingle] = {
            name: derivative_benchmark(load_robot(name), compiled.dynamics[name], settings, say)
            for name in DERIVATIVE_ROBOTS}
        inverse_kinematics = ik_benchmark(settings, cache, say)

    say("repeat in one process, raw float angles:")
    repeats = repeat_times(settings, say)
    raw_floats = raw_float_times(settings, say)
    say("scaling: random chains")
    stopped: dict[int, float] = {}
    chains = scaling(settings, say, stopped)
    plot_scaling(chains, arguments.plot)
    runtime = time.perf_counter() - started

    lines = ["# derive benchmark results", "",
             f"Written by `python benchmarks/run.py{' --quick' if arguments.quick else ''}` "
             f"(run time {runtime / 60:.1f} min). Medians over repeats; ratios are to derive's "
             "NumPy module in the same run (> 1: slower than it).", "", *machine(), ""]
    lines += derivation_markdown(derived)
    lines += kinematics_markdown(single, batched, settings)
    lines += compiled_markdown(compiled)
    lines += dynamics_markdown(dynamics_single, dynamics_batched)
    lines += derivative_markdown(derivative_single)
    lines += ik_markdown(inverse_kinematics)
    lines += scaling_markdown(chains, stopped, settings)
    lines += ["", f"## {KINEMATICS_TARGETS_MD}", "",
              "Generation times of the kinematics-only copies (what issue 8 measured).", ""]
    lines += table(["target", "measured", "met"], kinematics_targets(
        derived.kinematics_only, chains, single, batched, settings))
    lines += repeat_markdown(repeats, settings)
    lines += raw_float_markdown(raw_floats, settings)
    lines += ["", f"## {PERFORMANCE_TARGETS_MD}", ""]
    lines += table(["target", "measured", "met"], performance_targets(
        single, repeats, raw_floats, chains, stopped))
    lines += ["", f"## {DYNAMICS_TARGETS_MD}", ""]
    lines += table(["target", "measured", "met"], dynamics_targets(
        derived.with_dynamics, dynamics_single, dynamics_batched))
    lines += ["", f"## {DERIVATIVE_TARGETS_MD}", ""]
    lines += table(["target", "measured", "met"], derivative_targets(derivative_single))
    lines.append("")
    text = "\n".join(lines)
    arguments.out.parent.mkdir(parents=True, exist_ok=True)
    arguments.out.write_text(text, encoding="utf-8")
    say()
    say(text)
    say(f"\nwrote {arguments.out} and {arguments.plot} in {runtime:.0f} s")
    return 0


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


if __name__ == "__main__":
    sys.exit(main())
