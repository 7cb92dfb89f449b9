"""Throughput of ``derive workspace``: configurations per second on Dask's local (threaded)
scheduler and on a ``LocalCluster`` of 1 and 2 single-threaded workers, beside a plain
single-process NumPy loop over the same blocks, all in one run.

Run from the repository root (the issue's sizes, 1e7 and 1e8 samples of the Puma 560: about
15 minutes on 2 cores; a smoke test: ``--samples 1e6``):

    python benchmarks/workspace.py [--robot puma560] [--samples 1e7 1e8] [--block 131072]

Every run computes the same maps (same seed and blocks); the script checks that the voxel
counts agree before it prints a row. Throughput = samples / wall time of the whole map
(sampling, ``forward``, ``jacobian``, manipulability, reduction); a cluster's start-up is not
included (it is printed apart, with the workers' first import of derive). Ratios are to the NumPy loop of the same size (> 1: faster).
A benchmark, not a test: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import importlib
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from derive.output.render import import_generated  # noqa: E402
from derive.model.robot import load_robot  # noqa: E402
from derive.studies.workspace import (  # noqa: E402
    DEFAULT_BLOCK,
    Sampling,
    default_voxel,
    evaluate_block,
    joint_ranges,
    merge_summaries,
    pilot_configurations,
    summarise_block,
    workspace_map,
)


def numpy_loop(module, sampling: Sampling) -> np.ndarray:
    """The same blocks, one after another in this process, merged as they come: the sorted
    voxel counts (to compare with the Dask runs)."""
    merged = None
    for index in range(sampling.blocks):
        generator = np.random.default_rng([sampling.seed, index])
        q = sampling.low + (sampling.high - sampling.low) * generator.random((sampling.block_size(index),
                                                                              sampling.low.size))
        summary = summarise_block(evaluate_block(q, module.forward, module.jacobian, sampling), sampling)
        merged = summary if merged is None else merge_summaries([merged, summary])
    return np.sort(merged.counts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", default="puma560")
    parser.add_argument("--samples", type=float, nargs="+", default=[1e7, 1e8])
    parser.add_argument("--block", type=int, default=DEFAULT_BLOCK)
    arguments = parser.parse_args()
    from distributed import Client, LocalCluster

    robot = load_robot(arguments.robot)
    module = import_generated(robot)
    low, high = joint_ranges(robot, module)
    voxel = default_voxel(module, pilot_configurations(low, high, seed=0))
    print(f"{robot.title}: voxel {voxel:g} {robot.length_unit}, block {arguments.block} samples; "
          f"{os.cpu_count()} cores, {platform.processor() or platform.machine()}, "
          f"Python {platform.python_version()}, NumPy {np.__version__}")
    rows = []
    for samples in (int(n) for n in arguments.samples):
        sampling = Sampling(samples=samples, seed=0, block=arguments.block, voxel=voxel, low=low, high=high)
        started = time.perf_counter()
        reference = numpy_loop(module, sampling)
        loop_seconds = time.perf_counter() - started
        rows.append((samples, "NumPy loop, 1 process", loop_seconds, loop_seconds))
        print(f"{samples:.0e} samples: NumPy loop {loop_seconds:.2f} s", flush=True)
        runs = [("Dask threads (local scheduler)", 0), ("LocalCluster, 1 worker", 1),
                ("LocalCluster, 2 workers", 2)]
        for label, workers in runs:
            cluster, scheduler = None, "threads"
            if workers:
                begun = time.perf_counter()
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                       dashboard_address=":0")
                scheduler = cluster.scheduler_address
                with Client(cluster) as client:  # start-up includes importing derive on the workers
                    client.run(importlib.import_module, "derive.studies.workspace")
                label += f" (start {time.perf_counter() - begun:.1f} s)"
            try:
                started = time.perf_counter()
                result = workspace_map(robot, samples, voxel=voxel, seed=0, block=arguments.block,
                                       scheduler=scheduler, module=module)
                seconds = time.perf_counter() - started
            finally:
                if cluster is not None:
                    cluster.close()
            counts = np.sort(result.counts[result.counts > 0])
            if not np.array_equal(counts, reference):
                raise SystemExit(f"{label}: the voxel counts differ from the NumPy loop's")
            rows.append((samples, label, seconds, loop_seconds))
            print(f"{samples:.0e} samples: {label} {seconds:.2f} s", flush=True)
    print_table(rows)


def print_table(rows: list[tuple[int, str, float, float]]) -> None:
    print()
    print(f"| {'samples':>8} | {'run':<44} | {'seconds':>8} | {'configurations/s':>16} | {'vs NumPy loop':>13} |")
    print(f"|{'-' * 10}|{'-' * 46}|{'-' * 10}|{'-' * 18}|{'-' * 15}|")
    for samples, label, seconds, loop_seconds in rows:
        print(f"| {samples:>8.0e} | {label:<44} | {seconds:>8.2f} | {samples / seconds:>16,.0f} | "
              f"{loop_seconds / seconds:>12.2f}× |")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
