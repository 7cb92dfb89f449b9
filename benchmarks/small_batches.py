"""What a batch of K configurations costs, from one row up (issue 26, item 5).

``python benchmarks/small_batches.py [ROBOT]`` (default puma560; a few minutes, most of it
rendering the NumPy module from the working tree and building the compiled library if it
is not cached) prints two tables; it asserts nothing.

- NumPy module: µs per call and per row of ``jacobian``, ``inverse_dynamics`` and
  ``forward_dynamics`` for a single (DOF,) call and batches (K, DOF), as shipped (batches of
  at most ``_SCALAR_ROWS`` row by row on the scalar path) and with every batch forced onto
  the block path (``_SCALAR_ROWS = -1``, the path all batches took before), and the
  shipped batch's time over the single call's.
- compiled_functions: µs per row for K from 1 to 1e5 and its ratio to the per-row time at
  1e5, with ``MAP_SIZES`` as shipped.

Each time is the fastest of several repeats (the least disturbed on a shared machine).
"""

from __future__ import annotations

import sys
import timeit

import numpy as np

from derive.compiled import compiled_functions
from derive.compiled.routine import MAP_SIZES
from derive.model.robot import load_robot
from derive.output.render import import_generated

ROUTINES = {"jacobian": 1, "inverse_dynamics": 3, "forward_dynamics": 3}
NUMPY_ROWS = (None, 1, 2, 4, 8, 16, 17, 32, 64, 1000)
COMPILED_ROWS = (1, 4, 10, 100, 1000, 1023, 1024, 10_000, 100_000)


def seconds(function, arguments, rows: int) -> float:
    """Fastest time of one call, s."""
    number = max(1, 20_000 // rows)
    return min(timeit.repeat(lambda: function(*arguments), number=number, repeat=7)) / number


def numpy_table(module, rng: np.random.Generator) -> None:
    print(f"NumPy module (_SCALAR_ROWS = {module._SCALAR_ROWS}): µs per call (per row)")
    print(f"{'routine':18s} {'K':>6s} {'shipped':>18s} {'block path':>18s} {'÷ single':>9s}")
    shipped_rows = module._SCALAR_ROWS
    for name, count in ROUTINES.items():
        function, single = getattr(module, name), None
        for rows in NUMPY_ROWS:
            shape = (module.DOF,) if rows is None else (rows, module.DOF)
            arguments = [rng.uniform(-1, 1, shape) for _ in range(count)]
            if name == "forward_dynamics":
                arguments[2] = module.inverse_dynamics(*arguments)
            shipped = seconds(function, arguments, rows or 1)
            module._SCALAR_ROWS = -1
            block = seconds(function, arguments, rows or 1)
            module._SCALAR_ROWS = shipped_rows
            if rows is None:
                single = shipped
                print(f"{name:18s} {'(DOF,)':>6s} {shipped * 1e6:9.1f}{'':9s} {'':18s}")
                continue
            print(f"{name:18s} {rows:6d} {shipped * 1e6:9.1f} ({shipped / rows * 1e6:6.2f}) "
                  f"{block * 1e6:9.1f} ({block / rows * 1e6:6.2f}) {shipped / single:9.2f}")


def compiled_table(compiled, dof: int, rng: np.random.Generator) -> None:
    print(f"\ncompiled_functions (MAP_SIZES = {MAP_SIZES}): µs per row (÷ per row at 1e5)")
    for name, count in ROUTINES.items():
        if name == "forward_dynamics":
            continue
        function = getattr(compiled, name)
        per_row = {}
        for rows in COMPILED_ROWS:
            arguments = [rng.uniform(-1, 1, (rows, dof)) for _ in range(count)]
            per_row[rows] = seconds(function, arguments, rows) / rows
        floor = per_row[COMPILED_ROWS[-1]]
        print(f"{name:18s} " + "  ".join(f"{rows}: {value * 1e6:.3f} ({value / floor:.2f})"
                                           for rows, value in per_row.items()))


def main() -> None:
    name = sys.argv[1] if len(sys.argv) > 1 else "puma560"
    robot = load_robot(name)
    rng = np.random.default_rng(0)
    module = import_generated(robot, "numpy")
    numpy_table(module, rng)
    compiled_table(compiled_functions(name), robot.dof, rng)


if __name__ == "__main__":
    main()
