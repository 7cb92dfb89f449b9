"""What every benchmark table shares: the robots and run settings, the interleaved timers,
fresh-interpreter runs, Markdown tables and cells, and the machine's description."""

from __future__ import annotations

import dataclasses
import datetime
import gc
import importlib.metadata
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import casadi
import numpy as np
import pinocchio
import sympy as sp

import derive

REPO = Path(__file__).resolve().parent.parent
ROBOTS = ("denso_hsr", "puma560", "ur5", "panda")
TITLES = {"denso_hsr": "HSR", "puma560": "Puma 560", "ur5": "UR5", "panda": "Panda",
          "stanford_arm": "Stanford arm"}
BATCHES = (10_000, 100_000, 1_000_000)
CHAINS = (2, 4, 8, 12, 16, 24, 32)


@dataclasses.dataclass
class Settings:
    """How long to measure: seconds per repeat, repeats, batch sizes, chain lengths."""

    repeat_seconds: float = 0.01
    repeats: int = 15
    batches: tuple[int, ...] = BATCHES
    chains: tuple[int, ...] = CHAINS
    derivation_runs: int = 3


QUICK = Settings(repeat_seconds=0.005, repeats=7, batches=BATCHES[:2], chains=CHAINS[:4],
                 derivation_runs=1)


def per_call(functions: dict[Any, Callable[[], Any]], settings: Settings) -> dict[Any, float]:
    """Median seconds per call of each function, measured in interleaved rounds.

    Each round takes one sample of every function (as many calls as fill ``repeat_seconds``),
    so a burst of load on a shared machine hits all of them alike and same-run ratios hold.
    """
    numbers = {}
    for key, function in functions.items():
        function()
        number = 1
        while True:
            started = time.perf_counter()
            for _ in range(number):
                function()
            elapsed = time.perf_counter() - started
            if elapsed >= settings.repeat_seconds / 4 or number >= 1 << 20:
                break
            number *= 4
        numbers[key] = max(1, round(number * settings.repeat_seconds / max(elapsed, 1e-9)))
    samples: dict[Any, list[float]] = {key: [] for key in functions}
    gc.disable()
    try:
        for _ in range(settings.repeats):
            for key, function in functions.items():
                number = numbers[key]
                started = time.perf_counter()
                for _ in range(number):
                    function()
                samples[key].append((time.perf_counter() - started) / number)
    finally:
        gc.enable()
    return {key: statistics.median(values) for key, values in samples.items()}


def batch_time(function: Callable[[], Any], count: int, settings: Settings) -> float:
    """Median seconds per configuration of a call that evaluates ``count`` configurations."""
    function()
    repeats = 3 if count >= 1_000_000 else settings.repeats
    samples = []
    gc.disable()
    try:
        for _ in range(repeats):
            started = time.perf_counter()
            function()
            samples.append((time.perf_counter() - started) / count)
    finally:
        gc.enable()
    return statistics.median(samples)


def in_fresh_interpreter(script: str, *arguments: str, timeout: float | None = None) -> float:
    """The number the script prints last, run in a new interpreter from the repository."""
    result = subprocess.run([sys.executable, "-c", script, *arguments], cwd=REPO,
                            capture_output=True, text=True, check=True, timeout=timeout)
    return float(result.stdout.split()[-1])


# -- Markdown --------------------------------------------------------------------------------


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


def ratio_cell(value: float, base: float) -> str:
    """A single call's time and its ratio to derive's NumPy module (``base``)."""
    return f"{seconds_text(value)} ({value / base:.2g}×)"


def batch_cell(value: float, used: int, base: float, count: int) -> str:
    """ns per item of a batch timed on ``used`` items (a (seconds, used) result unpacked) and
    its ratio to derive's NumPy module (``base``); ‡ and the size when ``used`` is not ``count``."""
    note = "" if used == count else f" ‡{batch_size_text(used)}"
    return f"{value * 1e9:,.0f} ({value / base:.2g}×){note}"


def target_row(text: str, value: float | None, limit: float, unit: str, scale: float) -> list[str]:
    """(target, measured, met) of a target ``value * scale <= limit``; None: not measured."""
    if value is None:
        return [text, "not measured (--quick)", "—"]
    return [text, f"{value * scale:.3g} {unit}", "yes" if value * scale <= limit else "**no**"]


def seconds_text(value: float) -> str:
    """A duration with a readable unit: ns, µs, ms or s."""
    for unit, scale in (("ns", 1e-9), ("µs", 1e-6), ("ms", 1e-3)):
        if value < 1000 * scale:
            return f"{value / scale:.3g} {unit}"
    return f"{value:.3g} s"


def batch_size_text(count: int) -> str:
    """1e5 for 100000."""
    return f"{count:.0e}".replace("+0", "")


def machine() -> list[str]:
    """Machine, versions and date, one Markdown bullet each."""
    model = cores = caches = "?"
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        fields = dict(line.split(":", 1) for line in lscpu.splitlines() if ":" in line)
        fields = {key.strip(): value.strip() for key, value in fields.items()}
        model, cores = fields.get("Model name", "?"), fields.get("CPU(s)", "?")
        caches = ", ".join(f"{key.split()[0]} {fields[key]}" for key in
                           ("L1d cache", "L2 cache", "L3 cache") if key in fields)
    except (OSError, subprocess.CalledProcessError):
        pass

    def version(package: str) -> str:
        try:
            return importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            return "?"

    return [
        f"- CPU: {model}, {cores} CPUs ({caches}); {platform.system()} {platform.release()}",
        f"- Python {platform.python_version()}, numpy {np.__version__}, casadi {casadi.__version__}, "
        f"sympy {sp.__version__}, roboticstoolbox-python {version('roboticstoolbox-python')}, "
        f"pinocchio {pinocchio.__version__}, derive {derive.__version__}, C compiler "
        f"{compiler_version()}",
        f"- Date: {datetime.date.today().isoformat()}",
    ]


def compiler_version() -> str:
    result = subprocess.run(["cc", "--version"], capture_output=True, text=True, check=False)
    return (result.stdout.splitlines() or ["?"])[0]
