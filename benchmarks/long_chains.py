"""Long chains with inertial data: ``derive generate --targets numpy,casadi`` time and memory.

``python benchmarks/long_chains.py > benchmarks/LONG_CHAINS.md`` (about five minutes on 2
cores). Each chain is :func:`benchmarks.scaling.random_inertial_chain` (seeded: no two joint
axes parallel, every body and drive with generic inertial and friction data, so no entry of
M, C or g vanishes by symmetry), generated in a fresh interpreter; the wall time is the
whole command's, the memory the interpreter's peak resident set. Issue 26's targets: 16
joints in ≤ 40 s, 32 joints in ≤ 120 s under 2 GB. A benchmark, not a test: nothing here
asserts a time.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchmarks.scaling import random_inertial_chain  # noqa: E402
from benchmarks.timing import machine, table  # noqa: E402

JOINTS = (8, 16, 24, 32)
TARGETS = {16: (40.0, None), 32: (120.0, 2048.0)}  # joints: (seconds, MiB or None)

# argv: robot file, output folder. Prints exit code, wall seconds and peak RSS in MiB.
RUNNER = """
import resource, sys, time
started = time.perf_counter()
from derive.cli import main
code = main(["generate", sys.argv[1], "--out", sys.argv[2], "--targets", "numpy,casadi", "-q"])
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(code, time.perf_counter() - started, peak)
"""


def generate(joints: int, folder: Path) -> tuple[int, float, float, str]:
    """(exit code, wall s, peak MiB, last line of standard error) of one chain's generation."""
    path = folder / f"inertial_{joints}.toml"
    path.write_text(random_inertial_chain(joints))
    out = folder / f"out_{joints}"
    result = subprocess.run([sys.executable, "-c", RUNNER, str(path), str(out)],
                            cwd=REPO, capture_output=True, text=True, check=False)
    code, seconds, mebibytes = result.stdout.split()[-3:]
    error = result.stderr.strip().splitlines()[-1] if result.stderr.strip() else ""
    return int(code), float(seconds), float(mebibytes), error


def main() -> None:
    rows, targets = [], []
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="derive-long-chains-") as folder:
        for joints in JOINTS:
            code, seconds, mebibytes, error = generate(joints, Path(folder))
            print(f"  {joints} joints: exit {code}, {seconds:.1f} s, {mebibytes:.0f} MiB",
                  file=sys.stderr)
            rows.append([str(joints), f"{seconds:.1f} s", f"{mebibytes:.0f} MiB",
                         "written" if code == 0 else f"exit {code}: {error}"])
            if joints in TARGETS:
                limit, memory = TARGETS[joints]
                met = code == 0 and seconds <= limit and (memory is None or mebibytes <= memory)
                goal = f"{joints} joints ≤ {limit:.0f} s" + (f", ≤ {memory / 1024:.0f} GiB"
                                                           if memory else "")
                targets.append([goal, f"{seconds:.1f} s, {mebibytes:.0f} MiB",
                                "yes" if met else "**no**"])
    lines = ["# Long chains with inertial data", "", *machine(),
             f"- Load average (1 min) at the start: {load:.1f} on {os.cpu_count()} CPUs", "",
             "`derive generate CHAIN --targets numpy,casadi` on seeded random chains with "
             "inertial data (`random_inertial_chain` in `benchmarks/scaling.py`), each in a "
             "fresh interpreter: wall time of the whole command and peak resident memory.", ""]
    lines += table(["joints", "wall", "peak memory", "result"], rows)
    lines += ["", "Targets (issue 26, item 4):", ""]
    lines += table(["target", "measured", "met"], targets)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
