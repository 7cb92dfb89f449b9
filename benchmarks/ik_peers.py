"""Closed-form inverse kinematics of the UR5 (issue 27): derive's compiled and NumPy
``inverse_kinematics`` beside ik-geo's ``get_ik`` and ur-analytic-ik, ratios in the same run.

ik-geo (pip ik-geo) solves its own UR5 model (``ik_geo.Robot.ur5()``, subproblems at run time)
and ur-analytic-ik (pip ur-analytic-ik) its UR5 closed form, both on the pose of the same
configuration; derive's functions take the built-in UR5's pose (``forward(q)``). Every
implementation returns all solutions of one pose. Run alone: ``python benchmarks/ik_peers.py
[--quick]`` prints the table; ``benchmarks/run.py`` adds it to RESULTS.md.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.timing import QUICK, Settings, batch_time, per_call, seconds_text, table  # noqa: E402
from derive.compiled.functions import compiled_functions  # noqa: E402
from derive.model.robot import load_robot, without_inertial_data  # noqa: E402
from derive.output.render import import_generated  # noqa: E402

ROBOT = "ur5"
BATCH = 10_000
COMPILED_SHARE = 0.25  # issue 27: a compiled single call at most a quarter of ik-geo's
IK_MD = "Closed-form inverse kinematics (UR5, all solutions of one pose)"


def ik_benchmark(settings: Settings, cache: str | Path, say: Callable[[str], None]
                 ) -> dict[str, Any]:
    """Seconds per single call of each implementation and per pose of derive's batches."""
    robot = without_inertial_data(load_robot(ROBOT))
    numpy_module = import_generated(robot, "numpy")
    compiled = compiled_functions(robot, cache_dir=cache)
    q = np.array([0.3, -1.0, 1.2, 0.4, 0.7, 0.5])
    pose = numpy_module.forward(q)
    functions: dict[str, Callable[[], Any]] = {
        "derive compiled": lambda: compiled.inverse_kinematics(pose),
        "derive NumPy": lambda: numpy_module.inverse_kinematics(pose),
    }
    try:
        import ik_geo

        solver = ik_geo.Robot.ur5()
        rotation, position = pose[:3, :3].tolist(), pose[:3, 3].tolist()
        functions["ik-geo get_ik"] = lambda: solver.get_ik(rotation, position)
    except ImportError:
        say("ik-geo is not installed (pip install ik-geo): no row")
    try:
        import ur_analytic_ik

        contiguous = np.ascontiguousarray(pose)
        functions["ur-analytic-ik"] = lambda: ur_analytic_ik.ur5.inverse_kinematics(contiguous)
    except ImportError:
        say("ur-analytic-ik is not installed (pip install ur-analytic-ik): no row")
    say(f"inverse kinematics: {ROBOT}, single calls of {', '.join(functions)}")
    single = per_call(functions, settings)
    rng = np.random.default_rng(0)
    poses = numpy_module.forward(rng.uniform(-np.pi, np.pi, size=(BATCH, 6)))
    out = np.empty((BATCH, numpy_module.IK_SOLUTIONS, numpy_module.DOF))
    say(f"inverse kinematics: batches of {BATCH:,} poses")
    batched = {
        "derive compiled": batch_time(lambda: compiled.inverse_kinematics(poses, out=out), BATCH,
                                      settings),
        "derive NumPy": batch_time(lambda: numpy_module.inverse_kinematics(poses, out=out), BATCH,
                                   settings),
    }
    return {"single": single, "batched": batched}


def ik_markdown(result: dict[str, Any]) -> list[str]:
    """The section of RESULTS.md: single calls (ratio to ik-geo's get_ik where measured) and
    derive's batches per pose, and the issue's target."""
    single, batched = result["single"], result["batched"]
    base = single.get("ik-geo get_ik")
    rows = [[name, seconds_text(value), f"{value / base:.2g}×" if base else "—"]
            for name, value in single.items()]
    lines = ["", f"## {IK_MD}", "", *table(["implementation", "single call", "÷ ik-geo"], rows),
             "", f"Batched, {BATCH:,} poses (`out=` reused), per pose:", ""]
    lines += table(["implementation", "per pose"],
                   [[name, seconds_text(value)] for name, value in batched.items()])
    if base:
        share = single["derive compiled"] / base
        lines += ["", f"Target (issue 27): compiled single call ≤ {COMPILED_SHARE:g} × ik-geo's "
                  f"get_ik: {share:.2g}× ({'met' if share <= COMPILED_SHARE else '**not met**'})."]
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    arguments = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="derive-cache-") as cache:
        result = ik_benchmark(QUICK if arguments.quick else Settings(), cache,
                              lambda line: print(line, file=sys.stderr, flush=True))
    print("\n".join(ik_markdown(result)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
