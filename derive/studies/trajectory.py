"""Joint trajectories: MATLAB-style trapezoidal velocity profiles and analytic joint sweeps (NumPy only)."""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

# Relative slack on the bounds d/tF < v <= 2*d/tF: an exactly triangular profile
# (tA = tF/2) given through rounded numbers is accepted, and one within round-off of the
# lower bound (tA -> 0, a -> inf) is rejected instead of dividing by a vanishing tA.
_BOUND_RTOL = 1e-12
# A sample closer than this (relative to the total duration) to a waypoint time counts as
# on it, so round-off in summed segment times cannot flip qdd from +a to -a.
_TIME_RTOL = 8 * np.finfo(float).eps
_OPTION_NAMES = ("end_time", "accel_time", "peak_velocity", "acceleration")
_SWEEP_FIELDS = ("t", "q", "qd", "qdd")


class TrajectoryError(ValueError):
    """Invalid waypoints, sample count, options, or an infeasible trapezoid segment."""


def trapveltraj(
    waypoints: ArrayLike,
    num_samples: int,
    *,
    end_time: ArrayLike | None = None,
    accel_time: ArrayLike | None = None,
    peak_velocity: ArrayLike | None = None,
    acceleration: ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Sample rest-to-rest trapezoidal velocity profiles through waypoints.

    Named after, and computing the same as, ``trapveltraj`` of the MATLAB Robotics System
    Toolbox, so that MATLAB users (and the seed report, section VI-2) find it. Each segment
    ``w[:, j] -> w[:, j+1]`` of each row is an independent rest-to-rest trapezoid: the
    velocity is exactly 0 at every waypoint (no blending). With signed displacement
    ``Δ = w[j+1] - w[j]`` and ``d = |Δ|``, a segment lasting ``tF`` accelerates with ``a`` on
    ``[0, tA]``, cruises at peak velocity ``v`` on ``[tA, tF - tA]`` and decelerates on
    ``[tF - tA, tF]``, with ``v = a·tA`` and ``d = v·(tF - tA)``; the sign of ``Δ`` is applied
    afterwards.

    Defaults, and with one option the missing ones, follow ``v·tF = 1.5·d`` and ``tA = tF/3``
    (no option: ``tF = 1 s``, ``v = 1.5·Δ``, ``a = 4.5·Δ``). Given two options, the others
    follow from the relations above (e.g. ``end_time`` and ``accel_time``:
    ``v = d/(tF - tA)``; ``end_time`` and ``acceleration`` take the short ramp,
    ``tA <= tF/2``); a pair that violates ``d/tF < v <= 2·d/tF`` on a moving segment raises,
    naming the bound that failed (up to a relative round-off of 1e-12). A segment with ``Δ = 0`` holds its position (``qd = qdd = 0``) for ``tF`` if
    ``end_time`` is given, else ``v/a`` if ``peak_velocity`` and ``acceleration`` are, else
    ``tA`` if ``accel_time`` is given with one of them, else 1 s (so with ``accel_time`` alone
    it lasts 1 s, not ``3·tA``).

    Segments are laid end to end; each row runs on its own timeline and holds its last
    waypoint until the longest row ends. ``num_samples`` times are evenly spaced on
    ``[0, total]`` (first exactly 0, last exactly ``total``). Sampling is right-continuous: a
    sample on an interior waypoint time belongs to the next segment, so there ``q`` is the
    waypoint, ``qd = 0`` and ``qdd = +a`` of the next segment; the first sample has ``qdd`` of
    segment 1 and the last is the hold (``q`` = last waypoint, ``qd = qdd = 0``). A sample
    within ``8·eps·total`` of a waypoint time counts as on it.

    Seed pitfall: by default every segment lasts 1 s, so the seed's 101 waypoints of a 1 s
    sweep (``t = 0:0.01:1``) give a 100 s trajectory. With ``num_samples = 102`` the spacing
    is 100/101 s, about one sample per segment at a drifting phase: ``qd[:, k]`` is not the
    velocity at waypoint ``k`` and its unit is "per segment", 100 times the per-second
    velocity of the sweep. Pass ``end_time=0.01`` for the sweep's true time base.

    Args:
        waypoints: shape (n, p), rows = joints, columns = waypoints (the toolbox layout), in
            rad or length units; a 1-D array of p waypoints is one row. p >= 2, all finite.
        num_samples: N >= 2, the number of time samples.
        end_time: tF, segment duration in s.
        accel_time: tA, acceleration phase duration in s.
        peak_velocity: v, cruise speed magnitude in units/s.
        acceleration: a, acceleration magnitude in units/s².
            Each option is a positive finite scalar, a per-row vector of shape (n,) or a
            per-row-and-segment matrix of shape (n, p - 1) (for a single row also a vector of
            shape (p - 1,)); at most two options may be given.

    Returns:
        ``(q, qd, qdd, t)``: positions (units), velocities (units/s) and accelerations
        (units/s²), each of shape (n, N), and the sample times ``t`` in s, shape (N,). All
        are new arrays owned by the caller.

    Raises:
        TrajectoryError: (a ``ValueError``) for non-finite or too few waypoints, a bad
            ``num_samples``, more than two options, an option of the wrong shape or with
            non-positive values, or a segment that violates ``d/tF < v <= 2·d/tF``.

    Example:
        One joint from 0 to 3 in 2 s with 0.5 s ramps: ``v = 3/(2 - 0.5) = 2``, ``a = 4``.

        >>> q, qd, qdd, t = trapveltraj([0.0, 3.0], 5, end_time=2.0, accel_time=0.5)
        >>> t
        array([0. , 0.5, 1. , 1.5, 2. ])
        >>> q
        array([[0. , 0.5, 1.5, 2.5, 3. ]])
        >>> qd
        array([[0., 2., 2., 2., 0.]])
        >>> qdd
        array([[ 4.,  0.,  0., -4.,  0.]])
    """
    w = _as_waypoints(waypoints)
    n, p = w.shape
    integral = isinstance(num_samples, numbers.Integral) and not isinstance(num_samples, bool)
    if not integral or num_samples < 2:
        raise TrajectoryError(f"num_samples: expected an integer >= 2, got {num_samples!r}")
    values = dict(zip(_OPTION_NAMES, (end_time, accel_time, peak_velocity, acceleration), strict=True))
    given = {
        name: _as_option(name, value, n, p - 1)
        for name, value in values.items()
        if value is not None
    }
    if len(given) > 2:
        raise TrajectoryError(
            f"at most two of {', '.join(_OPTION_NAMES)} may be given, "
            f"got {len(given)}: {', '.join(given)}"
        )

    delta = np.diff(w, axis=1)
    tf, ta, v, a = _segment_profiles(np.abs(delta), given)
    starts = np.zeros((n, p))
    np.cumsum(tf, axis=1, out=starts[:, 1:])
    total = float(starts[:, -1].max())
    t = np.arange(num_samples) * total / (num_samples - 1)
    t[-1] = total
    q, qd, qdd = _sample(w, starts, ta, np.sign(delta) * v, np.sign(delta) * a, t)
    return q, qd, qdd, t


def _sample(
    w: FloatArray,
    starts: FloatArray,
    ta: FloatArray,
    v: FloatArray,
    a: FloatArray,
    t: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Evaluate the trapezoids at times ``t``.

    Args:
        w: waypoints, shape (n, p).
        starts: waypoint times per row in s, shape (n, p); ``starts[:, -1]`` is each row's end.
        ta: acceleration times in s, shape (n, p - 1).
        v: signed peak velocities, shape (n, p - 1).
        a: signed accelerations, shape (n, p - 1).
        t: sample times in s, shape (N,), ending at the longest row's end.

    Returns:
        ``(q, qd, qdd)``, each of shape (n, N).
    """
    n, p = w.shape
    # Segment of every sample per row (right-continuous); p - 1 means after the last waypoint.
    snap = _TIME_RTOL * t[-1]
    seg = np.stack([np.searchsorted(row, t + snap, side="right") - 1 for row in starts])
    hold = seg == p - 1
    seg = np.minimum(seg, p - 2)
    rows = np.arange(n)[:, None]
    tau = t - starts[rows, seg]
    tau = np.where(tau <= snap, 0.0, tau)  # within snap of the waypoint time: on it
    left = starts[rows, seg + 1] - starts[rows, seg] - tau
    seg_ta, seg_v, seg_a = ta[rows, seg], v[rows, seg], a[rows, seg]
    w0, w1 = w[rows, seg], w[rows, seg + 1]

    accel = tau < seg_ta
    decel = ~accel & (left <= seg_ta)
    q = np.where(
        accel,
        w0 + 0.5 * seg_a * tau**2,
        np.where(decel, w1 - 0.5 * seg_a * left**2, w0 + seg_v * (tau - 0.5 * seg_ta)),
    )
    qd = np.where(accel, seg_a * tau, np.where(decel, seg_a * left, seg_v))
    qdd = np.where(accel, seg_a, np.where(decel, -seg_a, 0.0))
    return (
        np.where(hold, w[:, -1:], q),
        np.where(hold, 0.0, qd),
        np.where(hold, 0.0, qdd),
    )


def _as_waypoints(waypoints: ArrayLike) -> FloatArray:
    """Validated float copy of the waypoints, shape (n, p)."""
    try:
        w = np.array(waypoints, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TrajectoryError(
            f"waypoints: expected a real array of shape (n, p), got {waypoints!r}"
        ) from exc
    if w.ndim == 1:
        w = w[None, :]
    if w.ndim != 2 or w.shape[0] == 0:
        raise TrajectoryError(
            "waypoints: expected shape (n, p) with rows = joints, or (p,) for one row, "
            f"got shape {np.shape(waypoints)}"
        )
    if w.shape[1] < 2:
        raise TrajectoryError(
            f"waypoints: expected at least 2 waypoints (columns), got {w.shape[1]}"
        )
    bad = np.argwhere(~np.isfinite(w))
    if bad.size:
        i, j = bad[0]
        raise TrajectoryError(
            f"waypoints: expected finite values, got {w[i, j]} at row {i}, column {j}"
        )
    return w


def _as_option(name: str, value: ArrayLike, n: int, segments: int) -> FloatArray:
    """One option broadcast to shape (n, segments), checked positive and finite."""
    expected = f"a positive finite scalar, a vector of {n} or a {n}x{segments} matrix"
    if n == 1:
        expected += f" (or a vector of {segments})"
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TrajectoryError(f"{name}: expected {expected}, got {value!r}") from exc
    if arr.ndim == 0 or arr.shape == (n, segments):
        out = np.broadcast_to(arr, (n, segments))
    elif arr.shape == (n,):
        out = np.broadcast_to(arr[:, None], (n, segments))
    elif n == 1 and arr.shape == (segments,):
        out = arr[None, :]
    else:
        raise TrajectoryError(f"{name}: expected {expected}, got shape {arr.shape}")
    bad = out[~(np.isfinite(out) & (out > 0))]
    if bad.size:
        raise TrajectoryError(f"{name}: expected positive finite values, got {bad[0]}")
    return out


def _segment_profiles(
    d: FloatArray, given: dict[str, FloatArray]
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Per-segment (tF, tA, v, a) magnitudes, each (n, p - 1), from d = |Δ| and the options.

    Raises:
        TrajectoryError: when a moving segment violates d/tF < v <= 2·d/tF.
    """
    moving = d > 0
    dm = np.where(moving, d, 1.0)  # stand-in for held segments, which are replaced below
    tf = given.get("end_time")
    ta = given.get("accel_time")
    v = given.get("peak_velocity")
    a = given.get("acceleration")

    def check(lower: bool, name: str, value: FloatArray, relation: str, label: str,
              limit: FloatArray) -> None:
        """Raise unless ``value`` relates to ``limit`` as ``relation`` says, up to rounding."""
        slack = 1 + _BOUND_RTOL
        if relation == "exceed":
            failed = value <= limit * slack
        elif relation == "be at most":
            failed = value > limit * slack
        else:  # "be at least"
            failed = value * slack < limit
        failed &= moving
        if failed.any():
            i, j = np.argwhere(failed)[0]
            bound = "lower bound d/tF < v" if lower else "upper bound v <= 2*d/tF"
            others = int(failed.sum()) - 1
            more = f" (and {others} more failing segment{'s' * (others > 1)})" if others else ""
            raise TrajectoryError(
                f"{' and '.join(given)}: the {bound} failed at row {i}, segment {j} "
                f"(d={d[i, j]:.6g}): {name}={value[i, j]:.6g} must {relation} "
                f"{label}={limit[i, j]:.6g}{more}"
            )

    key = frozenset(given)
    if not key:
        tf = np.ones_like(d)
        v, ta = 1.5 * dm / tf, tf / 3
    elif key == {"end_time"}:
        v, ta = 1.5 * dm / tf, tf / 3
    elif key == {"peak_velocity"}:
        tf = 1.5 * dm / v
        ta = tf / 3
    elif key == {"acceleration"}:
        ta = np.sqrt(dm / (2 * a))
        tf, v = 3 * ta, a * ta
    elif key == {"accel_time"}:
        tf, v = 3 * ta, dm / (2 * ta)
    elif key == {"end_time", "accel_time"}:
        check(False, "accel_time", ta, "be at most", "end_time/2", tf / 2)
        v = dm / (tf - ta)
    elif key == {"end_time", "peak_velocity"}:
        check(True, "peak_velocity", v, "exceed", "d/end_time", dm / tf)
        check(False, "peak_velocity", v, "be at most", "2*d/end_time", 2 * dm / tf)
        ta = tf - dm / v
    elif key == {"end_time", "acceleration"}:
        check(False, "acceleration", a, "be at least", "4*d/end_time**2", 4 * dm / tf**2)
        # Smaller root of a·tA² - a·tF·tA + d = 0 (the larger one has tA > tF/2), written
        # in the cancellation-free form.
        ta = 2 * dm / (a * (tf + np.sqrt(np.maximum(tf**2 - 4 * dm / a, 0.0))))
        v = a * ta
    elif key == {"accel_time", "peak_velocity"}:
        check(False, "peak_velocity", v, "be at most", "d/accel_time", dm / ta)
        tf = dm / v + ta
    elif key == {"accel_time", "acceleration"}:
        check(False, "acceleration", a, "be at most", "d/accel_time**2", dm / ta**2)
        v = a * ta
        tf = dm / v + ta
    else:  # peak_velocity and acceleration
        check(False, "acceleration", a, "be at least", "peak_velocity**2/d", v**2 / dm)
        ta = v / a
        tf = dm / v + ta

    if "end_time" in given:
        hold = given["end_time"]
    elif key == {"peak_velocity", "acceleration"}:
        hold = given["peak_velocity"] / given["acceleration"]
    elif "accel_time" in given and len(given) == 2:
        hold = given["accel_time"]
    else:
        hold = np.ones_like(d)
    tf = np.where(moving, tf, hold)
    # A held segment is one null acceleration phase: q = w0 and qd = qdd = 0 throughout.
    ta = np.where(moving, ta, tf)
    v = np.where(moving, v, 0.0)
    return tf, ta, v, v / ta


def sample_times(start: float, stop: float, step: float) -> FloatArray:
    """The MATLAB colon grid ``start:step:stop``, inclusive of ``stop`` up to rounding.

    ``t[k] = start + k*step`` for every k with ``t[k]`` not past ``stop`` by more than
    ``4·eps·max(|start|, |stop|)``; a last sample within that tolerance of ``stop`` is set to
    ``stop`` exactly (as MATLAB does). An empty range (``stop`` before ``start`` in the
    direction of ``step``) gives an empty array, as in MATLAB.

    Args:
        start: first time, s.
        stop: last time, s.
        step: spacing, s; nonzero (negative for a decreasing grid).

    Returns:
        A new array of times in s, shape (N,).

    Example:
        >>> sample_times(0.0, 0.3, 0.1)
        array([0. , 0.1, 0.2, 0.3])
        >>> len(sample_times(0.0, 1.0, 0.01))
        101
    """
    if not all(math.isfinite(x) for x in (start, stop, step)) or step == 0:
        raise TrajectoryError(
            "sample_times: expected finite start and stop and a finite nonzero step, "
            f"got {start}, {stop}, {step}"
        )
    tol = 4 * np.finfo(float).eps * max(abs(start), abs(stop))
    count = math.floor((stop - start) / step + tol / abs(step)) + 1
    t = start + np.arange(max(count, 0)) * step
    if t.size and abs(t[-1] - stop) <= tol:
        t[-1] = stop
    return t


def _is_finite_real(value: object) -> bool:
    """True for a finite real number that is not a bool."""
    return (
        isinstance(value, numbers.Real)
        and not isinstance(value, bool)
        and math.isfinite(value)
    )


@dataclass(frozen=True)
class Sinusoid:
    """A joint motion ``q(t) = offset + amplitude·sin(2π·frequency·t + phase)``.

    Attributes:
        amplitude: rad (revolute) or length unit (prismatic).
        frequency: Hz.
        phase: rad.
        offset: same unit as ``amplitude``.

    Example:
        The seed's theta joint, ``π/2·sin(4πt)``, at its first peak t = 1/8 s:

        >>> float(Sinusoid(math.pi / 2, 2.0).position(0.125))
        1.5707963267948966
    """

    amplitude: float
    frequency: float
    phase: float = 0.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        for name in ("amplitude", "frequency", "phase", "offset"):
            value = getattr(self, name)
            if not _is_finite_real(value):
                raise TrajectoryError(
                    f"Sinusoid.{name}: expected a finite real number, got {value!r}"
                )

    @property
    def angular_frequency(self) -> float:
        """ω = 2π·frequency, rad/s."""
        return 2 * math.pi * self.frequency

    def _angle(self, t: ArrayLike) -> FloatArray:
        return self.angular_frequency * np.asarray(t, dtype=float) + self.phase

    def position(self, t: ArrayLike) -> FloatArray:
        """``offset + A·sin(ωt + phase)`` at times ``t`` (s, any shape), same shape."""
        return self.offset + self.amplitude * np.sin(self._angle(t))

    def velocity(self, t: ArrayLike) -> FloatArray:
        """Exact derivative ``A·ω·cos(ωt + phase)`` (unit/s) at times ``t`` (s, any shape)."""
        return self.amplitude * self.angular_frequency * np.cos(self._angle(t))

    def acceleration(self, t: ArrayLike) -> FloatArray:
        """Exact second derivative ``-A·ω²·sin(ωt + phase)`` (unit/s²) at times ``t`` (s)."""
        return -self.amplitude * self.angular_frequency**2 * np.sin(self._angle(t))


@dataclass(frozen=True, eq=False)
class JointSweep:
    """Joint positions and their time derivatives on a time grid, time along axis 0.

    The (N, DOF) layout matches generated kinematics modules, which take ``q`` of shape
    (..., DOF): ``jacobian(sweep.q)`` gives one Jacobian per sample. The record is frozen and
    holds read-only float copies of its arrays; compared by identity.

    Attributes:
        t: times in s, shape (N,).
        q: positions, rad (revolute) or length unit (prismatic), shape (N, DOF).
        qd: velocities, per s, shape (N, DOF).
        qdd: accelerations, per s², shape (N, DOF).
    """

    t: FloatArray
    q: FloatArray
    qd: FloatArray
    qdd: FloatArray

    def __post_init__(self) -> None:
        arrays = {name: np.array(getattr(self, name), dtype=float) for name in _SWEEP_FIELDS}
        if arrays["t"].ndim != 1:
            raise TrajectoryError(f"JointSweep.t: expected shape (N,), got {arrays['t'].shape}")
        n = arrays["t"].size
        shape = arrays["q"].shape
        if len(shape) != 2 or shape[0] != n:
            raise TrajectoryError(f"JointSweep.q: expected shape ({n}, DOF), got {shape}")
        for name in ("qd", "qdd"):
            if arrays[name].shape != shape:
                raise TrajectoryError(
                    f"JointSweep.{name}: expected the shape of q, {shape}, "
                    f"got {arrays[name].shape}"
                )
        for name, arr in arrays.items():
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)


def joint_sweep(t: ArrayLike, profiles: Sequence[Sinusoid | float]) -> JointSweep:
    """Evaluate analytic joint motions on a time grid.

    Args:
        t: times in s, shape (N,).
        profiles: one entry per joint, in joint order: a ``Sinusoid``, or a plain number for
            a joint held at that value (``qd = qdd = 0``).

    Returns:
        A ``JointSweep`` with ``q``, ``qd`` and ``qdd`` of shape (N, len(profiles)).

    Example:
        >>> sweep = joint_sweep([0.0, 0.25], [Sinusoid(1.0, 1.0), 2.0])
        >>> sweep.q
        array([[0., 2.],
               [1., 2.]])
    """
    times = np.asarray(t, dtype=float)
    if times.ndim != 1 or not np.all(np.isfinite(times)):
        raise TrajectoryError(f"t: expected a 1-D array of finite times, got shape {times.shape}")
    if len(profiles) == 0:
        raise TrajectoryError("profiles: expected one entry per joint, got none")
    columns = []
    for index, profile in enumerate(profiles):
        if isinstance(profile, Sinusoid):
            columns.append(
                (profile.position(times), profile.velocity(times), profile.acceleration(times))
            )
        elif _is_finite_real(profile):
            zeros = np.zeros_like(times)
            columns.append((np.full_like(times, float(profile)), zeros, zeros))
        else:
            raise TrajectoryError(
                f"profiles[{index}]: expected a Sinusoid or a finite number (a held joint), "
                f"got {profile!r}"
            )
    q, qd, qdd = (np.stack(parts, axis=1) for parts in zip(*columns, strict=True))
    return JointSweep(t=times, q=q, qd=qd, qdd=qdd)


SEED_PROFILES = (Sinusoid(-math.pi / 4, 1.0), Sinusoid(math.pi / 2, 2.0))
"""The seed's joint functions of time: phi = -π/4·sin 2πt and theta = π/2·sin 4πt."""


def seed_sweep(dof: int = 4) -> JointSweep:
    """The seed report's Denso HSR sweep (section VI-1), 101 samples.

    Joints ``(phi, theta, d1, psi) = (-π/4·sin 2πt, π/2·sin 4πt, 0, 0)`` on
    ``t = 0:0.01:1`` s (MATLAB's ``range = 0:0.01:1.0``). The seed's trapezoid waypoints are
    the phi and theta columns transposed: ``trapveltraj(seed_sweep().q[:, :2].T, 501)``.
    For another arm, ``dof`` joints: the first two move like phi and theta, the rest stay 0.

    Returns:
        A ``JointSweep`` with ``t`` of shape (101,) and ``q``, ``qd``, ``qdd`` of shape
        (101, dof) (rad, rad/s, rad/s² for revolute joints; length unit for prismatic ones).

    Example:
        Step 15 of the seed (t = 0.14 s):

        >>> float(seed_sweep().q[14, 0])
        -0.6051596857495171
    """
    if isinstance(dof, bool) or not isinstance(dof, int) or dof < 1:
        raise TrajectoryError(f"dof: expected a positive integer, got {dof!r}")
    profiles = (*SEED_PROFILES, *(0.0,) * max(0, dof - len(SEED_PROFILES)))
    return joint_sweep(sample_times(0.0, 1.0, 0.01), profiles[:dof])
