"""Measured joint data for ``derive identify``: the CSV file, checked, and its derivatives.

The file (comma-separated, one header line, then one row per sample):

- ``t``: time in seconds, strictly increasing;
- ``q1 … qn``: joint positions in the robot file's units (rad for revolute joints, the file's
  length unit for prismatic ones), numbered 1 … n over the *moving* joints in table order
  (fixed rows have no column; joint names are not used, so a column is never ambiguous);
- ``tau1 … taun``: joint torques (N·m) and forces (N), SI, as derive's ``inverse_dynamics``;
- optionally ``qd1 … qdn`` and ``qdd1 … qddn`` together: velocities and accelerations in the
  file's units per s and per s².

Columns may come in any order and the names may have surrounding spaces; any other column,
a missing or repeated one, a cell that is not a finite number, a non-increasing time, or too
few samples is an :class:`IdentificationDataError` (one line naming the file and what was
expected).

Without velocities and accelerations the positions are differentiated: q passes a zero-phase
Butterworth low-pass filter (``scipy.signal.butter`` + ``filtfilt``: forwards and backwards,
so no delay), and q̇ and q̈ are central differences (``numpy.gradient``) of the filtered q.
That needs uniform sampling (every step within ``UNIFORM_TOLERANCE`` of the median step).
The regressor built from them and the measured τ are then both passed through the same filter
(:meth:`Measurements.band`, Gautier's parallel filtering): since τ = Y π is linear in π, the
filtered τ is the filtered Y times the same π, so both sides see the same delay-free band —
also where the Coulomb friction switches sign, which a filter on τ alone would smear against
a sharp regressor. Each filtering pads the ends by ``edge_samples`` (odd extension) and
drops that many samples at each end afterwards, where the start-up transients are.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

UNIFORM_TOLERANCE = 0.01  # relative deviation of a time step from the median step
FILTER_ORDER = 4  # Butterworth order; filtfilt doubles it (and squares the response)
DEFAULT_CUTOFF_HZ = 10.0  # low-pass cut-off when differentiating, capped at 0.4 × Nyquist
MAX_DATA_BYTES = 1 << 30


class IdentificationDataError(ValueError):
    """The measured data cannot be used; the one-line message names the file and the reason."""


@dataclass(frozen=True)
class Measurements:
    """Samples of one trajectory (K of them), ready for the regressor.

    Attributes:
        path: the file they came from (for messages).
        t: (K,) s.
        q, qd, qdd: (K, DOF) file units (rad, length unit) per s⁰, s¹, s²; q low-pass
            filtered when it was differentiated.
        tau: (K, DOF) N·m / N, as measured.
        cutoff_hz: the filter's cut-off, None when the file gave q̇ and q̈.
        filter: the filter's (b, a) coefficients, None without one.
        edge: samples :meth:`band` drops at each end.
    """

    path: str
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    cutoff_hz: float | None
    filter: tuple[np.ndarray, np.ndarray] | None = None
    edge: int = 0

    def band(self, samples: np.ndarray) -> np.ndarray:
        """(K − 2·edge, ...): ``samples`` (K, ...) through the low-pass filter (zero-phase,
        along the first axis) without the edges; unchanged without a filter."""
        if self.filter is None:
            return samples
        from scipy.signal import filtfilt

        b, a = self.filter
        return filtfilt(b, a, samples, axis=0, padlen=self.edge)[self.edge:len(samples) - self.edge]

    @property
    def used(self) -> int:
        """Number of samples :meth:`band` keeps."""
        return len(self.t) - 2 * self.edge

    @property
    def used_t(self) -> np.ndarray:
        """(used,) s: the times of the samples :meth:`band` keeps."""
        return self.t[self.edge:len(self.t) - self.edge]


def column_names(dof: int, *, derivatives: bool) -> list[str]:
    """The header of a data file: ``t, q1…qn, tau1…taun`` (plus ``qd…, qdd…``)."""
    names = ["t", *(f"q{i}" for i in range(1, dof + 1))]
    if derivatives:
        names += [f"qd{i}" for i in range(1, dof + 1)] + [f"qdd{i}" for i in range(1, dof + 1)]
    return names + [f"tau{i}" for i in range(1, dof + 1)]


def read_measurements(path: str | Path, dof: int, *, cutoff_hz: float | None = None,
                      minimum_samples: int = 1) -> Measurements:
    """The samples of ``path`` for a robot with ``dof`` moving joints (format: module docstring).

    Args:
        path: the CSV file.
        dof: number of moving joints.
        cutoff_hz: low-pass cut-off used when q̇, q̈ are not in the file (default
            ``DEFAULT_CUTOFF_HZ``, at most 0.4 × the Nyquist frequency); refused when they are.
        minimum_samples: fewest samples (after the filter's edges are dropped) to accept.

    Raises:
        IdentificationDataError: the file cannot be read or its data are unusable.
    """
    shown = str(path)
    header, rows = _read_table(Path(path), shown)
    columns = _columns(header, dof, shown)
    data = _numbers(rows, len(header), shown, header)
    t = data[:, columns["t"]]
    q = data[:, [columns[f"q{i}"] for i in range(1, dof + 1)]]
    tau = data[:, [columns[f"tau{i}"] for i in range(1, dof + 1)]]
    if len(t) < 3:
        raise IdentificationDataError(f"{shown}: expected at least 3 samples, got {len(t)}")
    steps = np.diff(t)
    if not np.all(steps > 0):
        row = int(np.argmax(steps <= 0)) + 2
        raise IdentificationDataError(f"{shown}: expected strictly increasing t, but row {row + 1} "
                                      f"has t = {t[row - 1]:g} after {t[row - 2]:g}")
    if "qd1" in columns:
        if cutoff_hz is not None:
            raise IdentificationDataError(f"{shown}: the file gives qd and qdd, so nothing is "
                                          "differentiated and a cut-off does not apply")
        qd = data[:, [columns[f"qd{i}"] for i in range(1, dof + 1)]]
        qdd = data[:, [columns[f"qdd{i}"] for i in range(1, dof + 1)]]
        measured = Measurements(shown, t, q, qd, qdd, tau, None)
    else:
        measured = _differentiated(shown, t, q, tau, cutoff_hz)
    if measured.used < minimum_samples:
        raise IdentificationDataError(
            f"{shown}: expected at least {minimum_samples} samples for the base parameters, got "
            f"{measured.used}" + (" after the filter's edges" if measured.cutoff_hz else ""))
    return measured


def edge_samples(sample_rate_hz: float, cutoff_hz: float) -> int:
    """Samples dropped at each end after filtering: two periods of the cut-off frequency."""
    return math.ceil(2 * sample_rate_hz / cutoff_hz)


def _differentiated(shown: str, t: np.ndarray, q: np.ndarray, tau: np.ndarray,
                    cutoff_hz: float | None) -> Measurements:
    from scipy.signal import butter, filtfilt

    steps = np.diff(t)
    step = float(np.median(steps))
    worst = int(np.argmax(np.abs(steps - step)))
    if abs(steps[worst] - step) > UNIFORM_TOLERANCE * step:
        raise IdentificationDataError(
            f"{shown}: expected uniform sampling to differentiate q (steps within "
            f"{UNIFORM_TOLERANCE:.0%} of {step:g} s), but row {worst + 3} is {steps[worst]:g} s "
            "after the previous one; resample, or give qd and qdd columns")
    rate = 1.0 / step
    cutoff = min(DEFAULT_CUTOFF_HZ, 0.4 * rate / 2) if cutoff_hz is None else float(cutoff_hz)
    if not 0 < cutoff < rate / 2:
        raise IdentificationDataError(f"{shown}: expected a cut-off between 0 and the Nyquist "
                                      f"frequency {rate / 2:g} Hz, got {cutoff:g} Hz")
    b, a = butter(FILTER_ORDER, cutoff / (rate / 2))
    edge = edge_samples(rate, cutoff)
    if len(t) <= 2 * edge + 3 * max(len(a), len(b)):
        raise IdentificationDataError(
            f"{shown}: expected more than {2 * edge + 3 * max(len(a), len(b))} samples to filter "
            f"at {cutoff:g} Hz and drop its edges, got {len(t)}")
    q_filtered = filtfilt(b, a, q, axis=0, padlen=edge)
    qd = np.gradient(q_filtered, step, axis=0)
    qdd = np.gradient(qd, step, axis=0)
    return Measurements(shown, t, q_filtered, qd, qdd, tau, cutoff, (b, a), edge)


def _read_table(path: Path, shown: str) -> tuple[list[str], list[list[str]]]:
    try:
        with path.open(newline="", encoding="utf-8") as file:
            text = file.read(MAX_DATA_BYTES + 1)
    except OSError as error:
        raise IdentificationDataError(f"{shown}: cannot read the data file "
                                      f"({error.strerror or error})") from None
    except UnicodeDecodeError:
        raise IdentificationDataError(f"{shown}: expected a CSV text file (UTF-8)") from None
    if len(text) > MAX_DATA_BYTES:
        raise IdentificationDataError(f"{shown}: expected at most {MAX_DATA_BYTES} bytes")
    lines = [row for row in csv.reader(text.splitlines()) if row and any(cell.strip() for cell in row)]
    if not lines:
        raise IdentificationDataError(f"{shown}: empty; expected a header t, q1…, tau1… and rows")
    return [cell.strip() for cell in lines[0]], lines[1:]


def _columns(header: list[str], dof: int, shown: str) -> dict[str, int]:
    with_derivatives = any(name.startswith("qd") for name in header)
    expected = column_names(dof, derivatives=with_derivatives)
    seen: dict[str, int] = {}
    for index, name in enumerate(header):
        if name in seen:
            raise IdentificationDataError(f"{shown}: column {name!r} appears twice")
        seen[name] = index
    missing = [name for name in expected if name not in seen]
    unknown = [name for name in header if name not in expected]
    if missing or unknown:
        problems = ([f"missing {', '.join(missing)}"] if missing else []) + (
            [f"unknown {', '.join(repr(name) for name in unknown)}"] if unknown else [])
        raise IdentificationDataError(
            f"{shown}: {'; '.join(problems)}; expected the columns t, q1…q{dof}, tau1…tau{dof} "
            f"and optionally qd1…qd{dof} with qdd1…qdd{dof} (moving joints in table order)")
    return seen


def _numbers(rows: list[list[str]], width: int, shown: str, header: list[str]) -> np.ndarray:
    data = np.empty((len(rows), width))
    for number, row in enumerate(rows, start=2):
        if len(row) != width:
            raise IdentificationDataError(f"{shown}: row {number} has {len(row)} cells, "
                                          f"expected {width} as the header")
        for column, cell in enumerate(row):
            try:
                value = float(cell)
            except ValueError:
                raise IdentificationDataError(f"{shown}: row {number}, column {header[column]}: "
                                              f"expected a number, got {cell.strip()!r}") from None
            if not math.isfinite(value):
                raise IdentificationDataError(f"{shown}: row {number}, column {header[column]}: "
                                              f"expected a finite number, got {cell.strip()}")
            data[number - 2, column] = value
    return data
