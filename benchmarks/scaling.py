"""How the derivation scales with the number of joints: seeded random chains, a SymPy
simplify baseline, the generated code's size and operations, the plot and its section."""

from __future__ import annotations

import ast
import math
import random
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from benchmarks.timing import QUICK, REPO, Settings, in_fresh_interpreter, table


def random_chain(joints: int, seed: int = 2026) -> str:
    """TOML of a seeded random chain: the first row revolute, each later one prismatic with
    probability 1/4, every twist angle in ±(10°, 80°) and prismatic rows at θ in ±(10°, 80°),
    so no two joint axes are parallel and no sum of angles folds: a fair worst case."""
    rng = random.Random(seed * 1000 + joints)
    lines = [f'name = "chain_{joints}"', f'title = "Random chain, {joints} joints"',
             'convention = "standard"', 'angle_unit = "deg"', 'length_unit = "m"']

    def angle() -> str:
        return f"{rng.choice((-1, 1)) * rng.uniform(10, 80):.1f}"

    for row in range(joints):
        prismatic = row > 0 and rng.random() < 0.25
        lines += ["[[joints]]", f'name = "j{row + 1}"',
                  f'type = "{"prismatic" if prismatic else "revolute"}"',
                  f"theta = {angle()}" if prismatic else f"d = {rng.uniform(0.05, 0.4):.3f}",
                  f"a = {rng.uniform(0.05, 0.4):.3f}", f"alpha = {angle()}"]
    return "\n".join(lines) + "\n"


def random_inertial_chain(joints: int, seed: int = 2026) -> str:
    """:func:`random_chain` with seeded generic inertial data on every row: mass 0.5–3 kg,
    centre of mass within ±0.1 m, moments 0.035–0.05 kg·m² with products of inertia within
    ±0.003 kg·m² (so the principal moments satisfy the triangle inequality: a valid body), and a motor (inertia, gear ratio, viscous
    and Coulomb friction) on every joint, so no entry of M, C or g vanishes by symmetry."""
    rng = random.Random(seed * 1000 + joints + 500)
    text = random_chain(joints, seed).replace(f'name = "chain_{joints}"',
                                              f'name = "inertial_{joints}"', 1)
    rows = text.split("[[joints]]")

    def value(low: float, high: float) -> str:
        return f"{rng.uniform(low, high):.4f}"

    for row in range(1, len(rows)):
        com = ", ".join(value(-0.1, 0.1) for _ in range(3))
        moments = ", ".join(f"{key} = {value(0.035, 0.05)}" for key in ("xx", "yy", "zz"))
        products = ", ".join(f"{key} = {value(-0.003, 0.003)}" for key in ("xy", "xz", "yz"))
        rows[row] += (f"mass = {value(0.5, 3.0)}\ncom = [{com}]\n"
                      f"inertia = {{ {moments}, {products} }}\n"
                      f"motor_inertia = {rng.uniform(1e-5, 1e-4):.3g}\ngear_ratio = {value(20, 100)}\n"
                      f"viscous_friction = {rng.uniform(1e-4, 1e-3):.3g}\n"
                      f"coulomb_friction = [{value(0.001, 0.01)}, -{value(0.001, 0.01)}]\n")
    return "[[joints]]".join(rows)


# argv: a standard-DH robot file. Prints the seconds to multiply its link transforms and
# sympy.simplify every entry of each H_0^i (link by link): the naive closed form.
SIMPLIFY_SCRIPT = """
import sys, time
import sympy as sp
import derive
from derive.symbolic.kinematics import dh_row
robot = derive.load_robot(sys.argv[1])
symbols = {joint.name: sp.Symbol(joint.name, real=True) for joint in robot.moving_joints}
started = time.perf_counter()
frame = sp.eye(4)
for joint in robot.joints:
    theta, d, a, alpha = dh_row(joint, symbols)
    ct, st, ca, sa = sp.cos(theta), sp.sin(theta), sp.cos(alpha), sp.sin(alpha)
    link = sp.Matrix([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                      [0, sa, ca, d], [0, 0, 0, 1]])
    frame = (frame * link).applyfunc(sp.simplify)
print(time.perf_counter() - started)
"""
SIMPLIFY_TIMEOUT = {True: 30.0, False: 120.0}  # seconds per chain, quick run or full


def simplify_baseline(path: Path, timeout: float) -> float | None:
    """Seconds of :data:`SIMPLIFY_SCRIPT` on ``path``, None when it exceeds ``timeout``."""
    try:
        return in_fresh_interpreter(SIMPLIFY_SCRIPT, str(path), timeout=timeout)
    except subprocess.TimeoutExpired:
        return None


def generated_operations(path: Path, routine: str) -> int:
    """Arithmetic operations and calls in the generated NumPy module's ``_<routine>_block``."""
    tree = ast.parse(path.read_text())
    (function,) = [node for node in tree.body
                   if isinstance(node, ast.FunctionDef) and node.name == f"_{routine}_block"]
    return sum(isinstance(node, ast.BinOp | ast.UnaryOp | ast.Call) for node in ast.walk(function))


def scaling(settings: Settings, report: Callable[[str], None],
            stopped: dict[int, float]) -> list[dict[str, Any]]:
    """Derivation time and generated-code size of random chains, per joint count; the
    chains the derivation budget stops go into ``stopped`` (joints → seconds until then)."""
    rows = []
    simplify_finishes = True  # until a shorter chain has timed out
    with tempfile.TemporaryDirectory(prefix="derive-chains-") as folder:
        for joints in settings.chains:
            path = Path(folder) / f"chain_{joints}.toml"
            path.write_text(random_chain(joints))
            simplified = None
            if simplify_finishes:
                simplified = simplify_baseline(path, SIMPLIFY_TIMEOUT[settings is QUICK])
                simplify_finishes = simplified is not None
                report(f"  chain of {joints:2d} joints: SymPy simplify baseline "
                       + (f"{simplified:.2f} s" if simplified is not None else "timed out"))
            out = Path(folder) / f"out_{joints}"
            started = time.perf_counter()
            result = subprocess.run(
                [sys.executable, "-m", "derive", "generate", str(path), "--out", str(out)],
                cwd=REPO, capture_output=True, text=True, check=False,
            )
            wall = time.perf_counter() - started
            if result.returncode != 0 and "needs more than" in result.stderr:
                # The derivation budget (derive/symbolic/budget.py) stops chains beyond its bound.
                report(f"  chain of {joints:2d} joints: stopped by the derivation budget "
                       f"after {wall:.1f} s")
                stopped[joints] = wall
                continue
            if result.returncode != 0:
                raise RuntimeError(f"derive generate {path.name} failed: {result.stderr.strip()}")
            inside = float(re.search(r"rendered in ([0-9.]+) s", result.stdout).group(1))
            files = out / f"chain_{joints}"
            row = {
                "joints": joints, "wall": wall, "inside": inside,
                "numpy_bytes": (files / "kinematics_numpy.py").stat().st_size,
                "casadi_bytes": (files / "kinematics_casadi.py").stat().st_size,
                "latex_bytes": (files / "derivation.tex").stat().st_size,
                "forward_ops": generated_operations(files / "kinematics_numpy.py", "forward"),
                "jacobian_ops": generated_operations(files / "kinematics_numpy.py", "jacobian"),
                "omitted": (files / "derivation.tex").read_text().count("not written out"),
                "simplify": simplified,
            }
            rows.append(row)
            report(f"  chain of {joints:2d} joints: {wall:6.2f} s wall, "
                   f"{row['jacobian_ops']} jacobian operations")
    return rows


def growth(rows: list[dict[str, Any]], key: str) -> float:
    """Exponent k of ``key`` ∝ joints^k, least squares in log–log over chains of ≥ 4 joints."""
    points = [(math.log(row["joints"]), math.log(row[key])) for row in rows if row["joints"] >= 4]
    mean_x = sum(x for x, _ in points) / len(points)
    mean_y = sum(y for _, y in points) / len(points)
    return (sum((x - mean_x) * (y - mean_y) for x, y in points)
            / sum((x - mean_x) ** 2 for x, _ in points))


def plot_scaling(rows: list[dict[str, Any]], path: Path) -> None:
    """Three panels: derivation time, generated operations, generated file sizes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    joints = [row["joints"] for row in rows]
    figure, axes = plt.subplots(1, 3, figsize=(13, 4.2), constrained_layout=True)
    panels = [
        ("Derivation + generation time", "time (s)",
         [("wall, derive generate (incl. start-up)", "wall", "o-"),
          ("in-process", "inside", "s--"),
          ("baseline: SymPy simplify of each H_0^i", "simplify", "x:")]),
        ("Generated NumPy code (after CSE)", "operations per call",
         [("jacobian", "jacobian_ops", "o-"), ("forward", "forward_ops", "s--")]),
        ("Generated file sizes", "size (kB)",
         [("kinematics_numpy.py", "numpy_bytes", "o-"), ("kinematics_casadi.py", "casadi_bytes", "s--"),
          ("derivation.tex", "latex_bytes", "^:")]),
    ]
    for axis, (title, label, series) in zip(axes, panels, strict=True):
        for name, key, style in series:
            scale = 1e-3 if key.endswith("bytes") else 1.0
            measured = [(row["joints"], row[key] * scale) for row in rows if row[key] is not None]
            if measured:
                axis.plot(*zip(*measured, strict=True), style, label=name)
        axis.set_yscale("log")
        axis.set_xticks(joints)
        axis.set_xlabel("joints in the random chain")
        axis.set_ylabel(label)
        axis.set_title(title)
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(fontsize=8)
    axes[0].axhline(60, color="grey", lw=0.8, ls=":")
    axes[0].annotate("targets: 12 and 32 joints ≤ 60 s", (joints[0], 60),
                     textcoords="offset points", xytext=(2, 4), fontsize=8, color="grey")
    axes[0].axhline(15, color="grey", lw=0.8, ls=":")
    axes[0].annotate("target: 16 joints ≤ 15 s", (joints[0], 15), textcoords="offset points",
                     xytext=(2, 4), fontsize=8, color="grey")
    figure.suptitle("derive on seeded random chains without parallel axes "
                    "(numpy, casadi and latex targets; the recursive form from 10 joints on)",
                    fontsize=11)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=150)
    plt.close(figure)


def scaling_markdown(chains: list[dict[str, Any]], stopped: dict[int, float],
                     settings: Settings) -> list[str]:
    """The scaling section: the table of chains, the ones the budget stopped, the growth."""
    lines = ["", "## Scaling with the number of joints", "",
             "Seeded random chains (`random_chain` in `benchmarks/scaling.py`): about one "
             "prismatic row in four, every twist angle in ±(10°, 80°), so no two joint axes are "
             "parallel and nothing folds — the worst case. Operations: arithmetic operations and calls "
             "in the generated NumPy module's block function (after CSE); 'omitted': matrices "
             "the LaTeX write-up gives by their definition (H_0^i = H_0^{i-1} A_i) because an "
             "entry exceeds its print budget. SymPy simplify baseline: the link transforms "
             "multiplied and every entry of each H_0^i `sympy.simplify`-ed, link by link "
             f"(`SIMPLIFY_SCRIPT`; 'timed out': more than {SIMPLIFY_TIMEOUT[settings is QUICK]:.0f} s, "
             "after which longer chains are not tried).", "", "![scaling](../docs/scaling.png)", ""]
    lines += table(["joints", "wall", "in-process", "SymPy simplify baseline", "jacobian ops",
                    "forward ops", "kinematics_numpy.py", "kinematics_casadi.py", "derivation.tex",
                    "omitted"],
                   [[str(row["joints"]), f"{row['wall']:.2f} s", f"{row['inside']:.2f} s",
                     "timed out" if row["simplify"] is None else f"{row['simplify']:.2f} s",
                     str(row["jacobian_ops"]), str(row["forward_ops"]),
                     f"{row['numpy_bytes'] / 1e3:.0f} kB", f"{row['casadi_bytes'] / 1e3:.0f} kB",
                     f"{row['latex_bytes'] / 1e3:.0f} kB", str(row["omitted"])]
                    for row in chains])
    if stopped:
        lines += ["", "Stopped by the derivation budget (`derive/symbolic/budget.py`, exit 2 with one line): "
                  + ", ".join(f"{joints} joints after {wall:.1f} s" for joints, wall in stopped.items())
                  + "."]
    last, before = chains[-1], chains[-2]
    lines += ["", f"Growth (least squares in log–log, chains of 4 joints and more): derivation "
              f"wall time ∝ n^{growth(chains, 'wall'):.1f}, Jacobian operations ∝ "
              f"n^{growth(chains, 'jacobian_ops'):.1f}, NumPy module size ∝ "
              f"n^{growth(chains, 'numpy_bytes'):.1f}. The generated code grows polynomially (CSE "
              "keeps the nested products shared), where the closed forms written out grow "
              "exponentially (each row multiplies every entry's terms by about three). The "
              f"derivation time grows fastest at the long end — from {before['joints']} to "
              f"{last['joints']} joints ×{last['wall'] / before['wall']:.1f} — because SymPy's "
              "constructors still walk parts of those trees in full."]
    return lines
