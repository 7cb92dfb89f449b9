"""Issue 23, item 2: one ``compiled_functions`` object shared by threads. Three threads hammer
one object with single calls (float64 arrays, which the C extension takes; lists and (DOF, 1)
columns, which take the Python path; and the Python entry points themselves, the path of a
build without the extension) and with batches (every mapped size and the single-call
remainder), and every result is bit for bit the one-thread reference. Before the fix the
threads shared the object's CasADi buffers: SIGSEGV, "malloc(): corrupted top size", or
silently wrong Jacobians. Skipped only where no C compiler exists, never when CI=true."""

from __future__ import annotations

import concurrent.futures
import os
import shutil
import sys
from collections.abc import Callable, Iterator

import numpy as np
import pytest

from derive.compiled.functions import compiled_functions
from derive.compiled.routine import MAP_SIZES
from tests.conftest import committed_module

HAVE_COMPILER = bool(shutil.which("cc") or shutil.which("gcc"))
pytestmark = pytest.mark.skipif(
    not HAVE_COMPILER and os.environ.get("CI") != "true",
    reason="no C compiler (cc or gcc) on PATH",
)
THREADS, ROUNDS = 3, 20
ARITY = {"twist": 2, "jacobian_dot": 2, "inverse_dynamics": 3}
NAMES = ("transforms", "forward", "jacobian", "twist", "jacobian_dot", "inverse_dynamics", "mass_matrix")
BATCH = MAP_SIZES[0] + 2 * MAP_SIZES[-1] + 5  # every mapped size, then single calls


@pytest.fixture(scope="module")
def arm(compiled_cache):
    return compiled_functions("denso_hsr", compiled_cache)  # 4 DOF with dynamics


@pytest.fixture(autouse=True)
def frequent_switches() -> Iterator[None]:
    """Threads handed the GIL every 10 µs instead of 5 ms: far more interleavings per call."""
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-5)
    yield
    sys.setswitchinterval(interval)


Case = tuple[str, Callable[[], np.ndarray]]


def cases(arm, rng: np.random.Generator) -> list[Case]:
    """(label, call) pairs covering every way in: single arrays (the C), lists and columns
    (the Python path), the Python entry point with arrays, and batches of arrays and lists."""
    dof, result = arm.DOF, []
    for name in NAMES:
        function, python = getattr(arm, name), arm.routines[name].entry_point()
        single = [rng.uniform(-2, 2, dof) for _ in range(ARITY.get(name, 1))]
        batch = [rng.uniform(-2, 2, (BATCH, dof)) for _ in single]
        short = [rng.uniform(-2, 2, (MAP_SIZES[-1] + 3, dof)) for _ in single]
        result += [
            (f"{name} single array", lambda f=function, a=single: f(*a)),
            (f"{name} single list", lambda f=function, a=single: f(*(v.tolist() for v in a))),
            (f"{name} single column", lambda f=function, a=single: f(*(v[:, None] for v in a))),
            (f"{name} Python entry point", lambda f=python, a=single: f(*a)),
            (f"{name} batch of {BATCH}", lambda f=function, a=batch: f(*a)),
            (f"{name} batch of lists", lambda f=function, a=short: f(*(v.tolist() for v in a))),
        ]
    return result


def hammer(calls: list[Case], references: list[np.ndarray], seed: int) -> list[str]:
    """Every call ROUNDS times in a shuffled order; the labels of results that differ from
    their reference in a bit (or in shape)."""
    wrong = []
    for index in np.random.default_rng(seed).permutation(ROUNDS * len(calls)) % len(calls):
        label, call = calls[index]
        result = call()
        if result.shape != references[index].shape or not np.array_equal(result, references[index]):
            wrong.append(label)
    return wrong


def test_three_threads_on_one_object_give_the_one_thread_results_bit_for_bit(arm):
    calls = cases(arm, np.random.default_rng(23))
    references = [call() for _, call in calls]  # one thread, before any other starts
    with concurrent.futures.ThreadPoolExecutor(THREADS) as pool:
        futures = [pool.submit(hammer, calls, references, seed) for seed in range(THREADS)]
        wrong = [label for future in futures for label in future.result()]
    assert wrong == [], f"{len(wrong)} results differ from one thread's, e.g. {sorted(set(wrong))[:5]}"


def test_single_calls_with_lists_from_threads_give_the_numpy_modules_jacobians(arm):
    module = committed_module("denso_hsr")
    configurations = np.random.default_rng(5).uniform(-2, 2, (200, arm.DOF))
    expected = module.jacobian(configurations)
    scale = 1 + np.abs(expected).max()

    def jacobians(offset: int) -> np.ndarray:
        order = np.roll(np.arange(len(configurations)), offset)
        results = np.empty_like(expected)
        for _ in range(5):
            for row in order:
                results[row] = arm.jacobian(configurations[row].tolist())
        return results

    with concurrent.futures.ThreadPoolExecutor(THREADS) as pool:
        for results in pool.map(jacobians, (0, 67, 133)):
            np.testing.assert_allclose(results, expected, rtol=1e-12, atol=1e-12 * scale)


def test_each_thread_has_its_own_buffers(arm):
    routine = arm.routines["jacobian"]
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        others = list(pool.map(lambda _: routine.buffers(), range(2)))  # kept alive here
    mine = routine.buffers()
    assert mine is routine.buffers() and all(other is not mine for other in others)
