"""What thread safety costs a compiled single call: per-thread buffers against a lock.

``python benchmarks/compiled_threads.py [ROBOT]`` (default puma560; about a minute, the
library built first if it is not cached) times one ``jacobian`` of ``compiled_functions``
through its Python entry point (the path of lists, of other dtypes and of a build without
the Python headers), in four forms over the same CasADi buffers:

- shared: one set of buffers for every thread, no guard (the old, unsafe path: the floor);
- thread-local, attribute: this thread's buffers from a ``threading.local``, ``try``/``except``;
- thread-local, ``__dict__.get``: the same lookup through the local's dict (what
  :mod:`derive.compiled.routine` does);
- lock: the shared buffers inside ``with threading.Lock()``;

then the entry point as shipped and the C extension's single call (which needs neither: see :mod:`derive.compiled.extension`)
and three threads each evaluating batches of 1e5 configurations, with per-thread buffers
(they run in parallel: CasADi releases the GIL) and with one lock around shared ones. Prints the
fastest and the median of interleaved rounds (the fastest is the least disturbed on a
shared machine); asserts nothing. On the 2-core test machine (puma560, 2026-12): shared
1.07 µs, thread-local 1.17–1.19 µs, lock 1.61 µs, the entry point as shipped 1.46 µs, the
extension 0.29 µs; batches 152 ms both ways (the machine's two cores were the limit).
"""

from __future__ import annotations

import statistics
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import casadi
import numpy as np

from derive.compiled import compiled_functions
from derive.compiled.routine import MAP_SIZES, ThreadBuffers

CALLS, ROUNDS = 5_000, 40


def single_call_forms(arm) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
    """name → a single-call ``jacobian(q)`` of (DOF,) float64 → (6, DOF), as the entry point
    would be written with each guard."""
    routine = arm.routines["jacobian"]
    single = casadi.external("jacobian", str(arm.library))  # the library the object loaded
    maps = [(size, casadi.external(f"map{size}_jacobian", str(arm.library))) for size in MAP_SIZES]
    shared = ThreadBuffers(single, maps, routine.dof, routine.shape)
    local, lock = threading.local(), threading.Lock()

    def new_buffers() -> ThreadBuffers:
        local.buffers = ThreadBuffers(single, maps, routine.dof, routine.shape)
        return local.buffers

    def unguarded(q: np.ndarray) -> np.ndarray:
        shared.inputs[0][...] = q
        shared.trigger()
        return shared.output.copy()

    def local_attribute(q: np.ndarray) -> np.ndarray:
        try:
            mine = local.buffers
        except AttributeError:
            mine = new_buffers()
        mine.inputs[0][...] = q
        mine.trigger()
        return mine.output.copy()

    def local_dict(q: np.ndarray) -> np.ndarray:
        mine = local.__dict__.get("buffers") or new_buffers()
        mine.inputs[0][...] = q
        mine.trigger()
        return mine.output.copy()

    def locked(q: np.ndarray) -> np.ndarray:
        with lock:
            shared.inputs[0][...] = q
            shared.trigger()
            return shared.output.copy()

    return {"shared, unguarded (unsafe)": unguarded, "thread-local, attribute": local_attribute,
            "thread-local, __dict__.get": local_dict, "lock": locked,
            "entry point as shipped": routine.entry_point(), "C extension": arm.jacobian}


def time_single_calls(forms: dict[str, Callable[[np.ndarray], np.ndarray]], dof: int) -> None:
    q = np.linspace(0.1, 0.6, dof)
    reference = forms["shared, unguarded (unsafe)"](q)
    for name, form in forms.items():
        assert np.array_equal(form(q), reference), name
    samples: dict[str, list[float]] = {name: [] for name in forms}
    for _ in range(ROUNDS):  # interleaved, so a busy moment of the machine hits every form
        for name, form in forms.items():
            start = time.perf_counter()
            for _ in range(CALLS):
                form(q)
            samples[name].append((time.perf_counter() - start) / CALLS)
    print(f"single jacobian, one thread, {ROUNDS} rounds of {CALLS} calls: fastest round, median")
    for name, times in samples.items():
        print(f"  {name:32s} {min(times) * 1e9:7.0f} ns {statistics.median(times) * 1e9:7.0f} ns")


def time_batches(arm, dof: int) -> None:
    """Three threads, each four batches of 1e5: per-thread buffers against one lock."""
    batch = np.random.default_rng(0).uniform(-2, 2, (100_000, dof))
    lock = threading.Lock()

    def per_thread() -> None:
        for _ in range(4):
            arm.jacobian(batch)

    def serialised() -> None:
        for _ in range(4):
            with lock:
                arm.jacobian(batch)

    print("batched jacobian, 3 threads x 4 batches of 1e5 (wall time, median of 5):")
    for name, work in (("per-thread buffers", per_thread), ("one lock", serialised)):
        times = []
        for _ in range(5):
            with ThreadPoolExecutor(3) as pool:
                start = time.perf_counter()
                for future in [pool.submit(work) for _ in range(3)]:
                    future.result()
                times.append(time.perf_counter() - start)
        print(f"  {name:32s} {statistics.median(times) * 1e3:7.1f} ms")


def main() -> None:
    arm = compiled_functions(sys.argv[1] if len(sys.argv) > 1 else "puma560")
    time_single_calls(single_call_forms(arm), arm.DOF)
    time_batches(arm, arm.DOF)


if __name__ == "__main__":
    main()
