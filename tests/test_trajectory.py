"""derive.studies.trajectory against TRAJECTORY.md's semantics, hand-computed trapezoids and calculus.

Expected numbers come from ../shared/reference/TRAJECTORY.md (an independent implementation
of the seed's MATLAB ``trapveltraj`` call), from seed_step15.json, or from the trapezoid
relations written out by hand in each test; never from the code under test.
"""

from __future__ import annotations

import ast
import doctest
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import derive.studies.trajectory as trajectory
from derive.studies.trajectory import (
    JointSweep,
    Sinusoid,
    TrajectoryError,
    joint_sweep,
    sample_times,
    seed_sweep,
    trapveltraj,
)


def reference_trapezoid(
    t: np.ndarray, w0: float, w1: float, tf: float, ta: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One rest-to-rest trapezoid written out from the textbook relations (right-continuous)."""
    sign = math.copysign(1.0, w1 - w0)
    v = abs(w1 - w0) / (tf - ta)
    a = v / ta
    accel, decel = t < ta, t >= tf - ta
    cruise = ~accel & ~decel
    q = np.where(accel, w0 + sign * a * t**2 / 2, 0.0)
    q = np.where(cruise, w0 + sign * (a * ta**2 / 2 + v * (t - ta)), q)
    q = np.where(decel, w1 - sign * a * (tf - t) ** 2 / 2, q)
    qd = sign * np.where(accel, a * t, np.where(decel, a * (tf - t), v))
    qdd = sign * np.where(accel, a, np.where(decel, -a, 0.0))
    end = t >= tf
    return np.where(end, w1, q), np.where(end, 0.0, qd), np.where(end, 0.0, qdd)


@pytest.fixture(scope="module")
def seed_waypoints() -> np.ndarray:
    """The seed's W = [phis; thetas], 2 x 101."""
    return seed_sweep().q[:, :2].T


# --- the seed's case: TRAJECTORY.md "Numbers to check against" ---------------------------


def test_seed_segment_one_displacement(seed_waypoints: np.ndarray) -> None:
    assert seed_waypoints.shape == (2, 101)
    delta = seed_waypoints[:, 1] - seed_waypoints[:, 0]
    np.testing.assert_allclose(delta, [-0.049315558717, 0.196872982908], rtol=0, atol=1e-9)


def test_seed_501_samples_index_1(seed_waypoints: np.ndarray) -> None:
    q, qd, qdd, t = trapveltraj(seed_waypoints, 501)
    assert t[1] == pytest.approx(0.2, abs=1e-12)
    np.testing.assert_allclose(q[:, 1], [-0.004438400285, 0.017718568462], rtol=0, atol=1e-9)
    np.testing.assert_allclose(qd[:, 1], [-0.044384002845, 0.177185684617], rtol=0, atol=1e-9)
    np.testing.assert_allclose(qdd[:, 1], [-0.221920014227, 0.885928423087], rtol=0, atol=1e-9)


def test_seed_102_samples_index_1(seed_waypoints: np.ndarray) -> None:
    q, qd, _, t = trapveltraj(seed_waypoints, 102)
    assert t[1] == pytest.approx(100 / 101, abs=1e-12)
    np.testing.assert_allclose(q[:, 1], [-0.049304681351, 0.196829559301], rtol=0, atol=1e-9)
    np.testing.assert_allclose(qd[:, 1], [-0.002197227864, 0.008771568545], rtol=0, atol=1e-9)


def test_seed_501_samples_every_fifth_is_a_waypoint(seed_waypoints: np.ndarray) -> None:
    q, qd, qdd, t = trapveltraj(seed_waypoints, 501)
    delta = np.diff(seed_waypoints, axis=1)
    assert q.shape == qd.shape == qdd.shape == (2, 501) and t.shape == (501,)
    assert t[0] == 0.0 and t[-1] == 100.0  # p - 1 segments of 1 s
    np.testing.assert_array_equal(t[::5], np.arange(101.0))
    np.testing.assert_array_equal(q[:, ::5], seed_waypoints)
    np.testing.assert_array_equal(qd[:, ::5], 0.0)
    # Right-continuous: on waypoint k the sample already belongs to segment k + 1 (qdd = +a).
    np.testing.assert_allclose(qdd[:, :-1:5], 4.5 * delta, rtol=1e-12, atol=0)
    np.testing.assert_allclose(qdd[:, 0], 4.5 * delta[:, 0], rtol=1e-12, atol=0)
    np.testing.assert_array_equal(q[:, -1], seed_waypoints[:, -1])
    np.testing.assert_array_equal(qd[:, -1], 0.0)
    np.testing.assert_array_equal(qdd[:, -1], 0.0)


def test_seed_true_time_base(seed_waypoints: np.ndarray) -> None:
    """end_time=0.01: the sweep lasts 1 s, v = 1.5Δ/0.01, a = 4.5Δ/0.01², waypoints still hit."""
    q, qd, qdd, t = trapveltraj(seed_waypoints, 501, end_time=0.01)
    delta = np.diff(seed_waypoints, axis=1)
    assert t[-1] == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(q[:, ::5], seed_waypoints, rtol=0, atol=1e-12)
    np.testing.assert_allclose(qd[:, ::5], 0.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(qdd[:, :-1:5], 4.5 * delta / 0.01**2, rtol=1e-9, atol=0)
    assert np.max(np.abs(qd)) <= 1.5 * np.max(np.abs(delta)) / 0.01 * (1 + 1e-12)


def test_docstring_examples() -> None:
    result = doctest.testmod(trajectory, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0


def test_module_imports_numpy_only() -> None:
    tree = ast.parse(open(trajectory.__file__, encoding="utf-8").read())
    imported = {
        name.split(".")[0]
        for node in ast.walk(tree)
        if isinstance(node, ast.Import | ast.ImportFrom)
        for name in (
            [alias.name for alias in node.names] if isinstance(node, ast.Import) else [node.module]
        )
    }
    assert imported <= {"__future__", "collections", "dataclasses", "math", "numbers", "numpy"}


# --- calculus: qd integrates to q, qdd integrates to qd ----------------------------------


def test_derivatives_integrate_back() -> None:
    w = np.array([[0.0, 1.0, -0.5, 2.0], [0.3, 0.3, 1.0, -1.0]])
    q, qd, qdd, t = trapveltraj(w, 30001)
    h = 3.0 / 30000
    dt = np.diff(t)

    def cumulative_trapezoid(f: np.ndarray) -> np.ndarray:
        steps = (f[:, 1:] + f[:, :-1]) / 2 * dt
        return np.concatenate([np.zeros((f.shape[0], 1)), np.cumsum(steps, axis=1)], axis=1)

    # Hand bound: a <= 4.5*2.5 = 11.25; per segment the slope of qd jumps by at most 4a in
    # total, so 3 segments give at most 135. A kink costs the trapezoid rule <= jump*h²/8 on
    # q; a jump of qdd costs <= jump*h/2 on qd.
    jumps = 3 * 4 * 4.5 * 2.5
    q_tol = jumps * h**2 / 8 + 1e-12  # ≈ 1.7e-7
    qd_tol = jumps * h / 2 + 1e-12  # ≈ 6.8e-3, against |qd| up to 11.25
    np.testing.assert_allclose(q[:, :1] + cumulative_trapezoid(qd), q, rtol=0, atol=q_tol)
    np.testing.assert_allclose(qd[:, :1] + cumulative_trapezoid(qdd), qd, rtol=0, atol=qd_tol)


# --- every option pair and single option against hand-computed trapezoids ----------------

# d = 3 in 2 s with 0.5 s ramps: v = 3/(2 - 0.5) = 2, a = 2/0.5 = 4. Every pair of options
# taken from this profile must reproduce it.
PAIR_PROFILE = {"end_time": 2.0, "accel_time": 0.5, "peak_velocity": 2.0, "acceleration": 4.0}
# One option, default rule v*tF = 1.5 d: tF = 2, tA = 2/3, v = 1.5*3/2 = 2.25,
# a = 2.25/(2/3) = 3.375.
SINGLE_PROFILE = {
    "end_time": 2.0,
    "accel_time": 2 / 3,
    "peak_velocity": 2.25,
    "acceleration": 3.375,
}
# Rows: +3 and -3, so the sign is applied after the magnitudes.
W_PM3 = np.array([[0.0, 3.0], [5.0, 2.0]])


def check_against_reference(
    options: dict[str, float], tf: float, ta: float, v: float, a: float
) -> None:
    q, qd, qdd, t = trapveltraj(W_PM3, 401, **options)
    assert t[0] == 0.0
    assert t[-1] == pytest.approx(tf, rel=1e-12)
    np.testing.assert_allclose(np.max(np.abs(qd), axis=1), [v, v], rtol=1e-12)
    np.testing.assert_allclose(qdd[:, 0], [a, -a], rtol=1e-12)
    np.testing.assert_array_equal(q[:, -1], [3.0, 2.0])
    for row in range(2):
        ref_q, ref_qd, ref_qdd = reference_trapezoid(t, W_PM3[row, 0], W_PM3[row, 1], tf, ta)
        np.testing.assert_allclose(q[row], ref_q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(qd[row], ref_qd, rtol=0, atol=1e-12)
        away = np.min(np.abs(t[:, None] - np.array([ta, tf - ta, tf])), axis=1) > 1e-9
        np.testing.assert_allclose(qdd[row, away], ref_qdd[away], rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "pair",
    [
        ("end_time", "accel_time"),
        ("end_time", "peak_velocity"),
        ("end_time", "acceleration"),
        ("accel_time", "peak_velocity"),
        ("accel_time", "acceleration"),
        ("peak_velocity", "acceleration"),
    ],
)
def test_option_pairs(pair: tuple[str, str]) -> None:
    options = {name: PAIR_PROFILE[name] for name in pair}
    check_against_reference(options, tf=2.0, ta=0.5, v=2.0, a=4.0)


@pytest.mark.parametrize("name", ["end_time", "accel_time", "peak_velocity", "acceleration"])
def test_single_options(name: str) -> None:
    check_against_reference({name: SINGLE_PROFILE[name]}, tf=2.0, ta=2 / 3, v=2.25, a=3.375)


def test_default_profile() -> None:
    # tF = 1, v = 1.5*3 = 4.5, tA = 1/3, a = 4.5*3 = 13.5.
    check_against_reference({}, tf=1.0, ta=1 / 3, v=4.5, a=13.5)


def test_triangular_profile_at_the_upper_bound() -> None:
    # v = 2d/tF exactly: tA = tF/2, peak 3 at the midpoint, q(1) = 1.5.
    q, qd, _, t = trapveltraj([0.0, 3.0], 201, end_time=2.0, peak_velocity=3.0)
    assert t[100] == 1.0
    assert q[0, 100] == pytest.approx(1.5, abs=1e-12)
    assert np.max(qd) == pytest.approx(3.0, rel=1e-12)


def test_upper_bound_accepts_rounded_triangular_profile() -> None:
    # The triangular v = 2d/tF for d = 0.2, tF = 0.5 is 0.8; but 0.3 - 0.1 is one ulp below
    # 0.2, so v exceeds 2d/tF by round-off only and must still be accepted.
    _, qd, _, t = trapveltraj([0.1, 0.3], 301, end_time=0.5, peak_velocity=0.8)
    assert t[-1] == 0.5
    assert np.max(qd) == pytest.approx(0.8, rel=1e-9)


def test_samples_on_rounded_waypoint_times_belong_to_next_segment() -> None:
    # Ten 0.1 s segments: the summed waypoint times (0.30000000000000004, ...) and the sample
    # times (0.3, ...) differ by round-off; each sample still starts its segment: q = w,
    # qd = 0, qdd = +a = 4.5*1/0.1² = 450.
    w = np.arange(11.0)
    q, qd, qdd, t = trapveltraj(w, 11, end_time=0.1)
    np.testing.assert_allclose(t, np.linspace(0.0, 1.0, 11), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(q[0], w)
    np.testing.assert_array_equal(qd[0], 0.0)
    np.testing.assert_allclose(qdd[0, :-1], 450.0, rtol=1e-12)
    assert qdd[0, -1] == 0.0


def test_last_sample_is_exactly_the_total() -> None:
    # 3 * 0.1 / 3 != 0.1 in floats, yet the last sample is the end time itself.
    _, _, _, t = trapveltraj([0.0, 1.0], 4, end_time=0.1)
    assert t[0] == 0.0 and t[-1] == 0.1


def test_end_time_with_acceleration_takes_the_short_ramp() -> None:
    # a*tA*(tF - tA) = d with tF = 4, a = 1, d = 3: tA² - 4tA + 3 = 0, roots 1 and 3.
    # The ramp is the short root: tA = 1, v = 1.
    q, qd, qdd, t = trapveltraj([[0.0, 3.0]], 401, end_time=4.0, acceleration=1.0)
    assert t[-1] == 4.0
    assert np.max(qd) == pytest.approx(1.0, rel=1e-12)
    assert q[0, 100] == pytest.approx(0.5, abs=1e-12)  # end of the ramp: a*tA²/2
    assert qdd[0, 99] == 1.0 and qdd[0, 100] == 0.0


# --- zero-length segments ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("options", "hold", "total"),
    [
        ({}, 1.0, 2.0),  # default: 1 s, then tF = 1
        ({"accel_time": 0.25}, 1.0, 1.75),  # only tA: 1 s (not 3tA); moving tF = 3tA
        ({"end_time": 0.5}, 0.5, 1.0),  # tF given: tF
        ({"end_time": 0.5, "accel_time": 0.2}, 0.5, 1.0),
        ({"peak_velocity": 2.0, "acceleration": 8.0}, 0.25, 1.0),  # v/a; moving: 1/2 + 1/4
        ({"accel_time": 0.25, "peak_velocity": 2.0}, 0.25, 1.0),  # tA; moving: 1/2 + 1/4
        ({"accel_time": 0.25, "acceleration": 8.0}, 0.25, 1.0),  # tA; v = 2, 1/2 + 1/4
        ({"peak_velocity": 3.0}, 1.0, 1.5),  # 1 s; moving tF = 1.5/3
        ({"acceleration": 2.0}, 1.0, 2.5),  # 1 s; moving tA = sqrt(1/4), tF = 1.5
    ],
)
def test_zero_length_segment_holds(options: dict[str, float], hold: float, total: float) -> None:
    q, qd, qdd, t = trapveltraj([[0.0, 0.0, 1.0]], 1001, **options)
    assert t[-1] == pytest.approx(total, rel=1e-12)
    held = t < hold - 1e-9
    assert held.sum() > 0
    np.testing.assert_array_equal(q[0, held], 0.0)
    np.testing.assert_array_equal(qd[0, held], 0.0)
    np.testing.assert_array_equal(qdd[0, held], 0.0)
    moving = (t > hold + 1e-9) & (t < total - 1e-9)
    assert np.all(qd[0, moving] > 0)
    assert q[0, -1] == 1.0


def test_zero_length_segment_is_exempt_from_bounds() -> None:
    # v = 2 with tF = 2 is fine for d = 3 (1.5 < 2 <= 3) and meaningless for d = 0.
    q, qd, _, t = trapveltraj([0.0, 0.0, 3.0], 9, end_time=2.0, peak_velocity=2.0)
    assert t[-1] == 4.0
    np.testing.assert_array_equal(q[0, t < 2.0], 0.0)
    assert np.max(qd) == pytest.approx(2.0, rel=1e-12)


# --- per-row and per-segment options ---------------------------------------------------------


def test_rows_with_different_durations_hold_their_end() -> None:
    # Row 0: d = 1 in 1 s; row 1: d = 2 in 2 s (v = 1.5*2/2 = 1.5).
    w = [[0.0, 1.0], [0.0, 2.0]]
    q, qd, qdd, t = trapveltraj(w, 201, end_time=[1.0, 2.0])
    assert t[-1] == 2.0
    after = t >= 1.0
    np.testing.assert_array_equal(q[0, after], 1.0)
    np.testing.assert_array_equal(qd[0, after], 0.0)
    np.testing.assert_array_equal(qdd[0, after], 0.0)
    assert q[1, 100] == pytest.approx(1.0, abs=1e-12)  # midpoint of row 1
    assert np.max(qd[1]) == pytest.approx(1.5, rel=1e-12)
    assert np.max(qd[0]) == pytest.approx(1.5, rel=1e-12)  # 1.5*1/1
    assert q[1, -1] == 2.0


def test_per_segment_matrix_and_single_row_vector() -> None:
    # Segments of 1 s and 4 s: total 5; segment 2 (d = 2): a = 4.5*2/4² = 0.5625.
    w = [0.0, 1.0, 3.0]
    by_matrix = trapveltraj(w, 51, end_time=[[1.0, 4.0]])
    by_vector = trapveltraj(w, 51, end_time=[1.0, 4.0])
    for q, qd, qdd, t in (by_matrix, by_vector):
        assert t[-1] == 5.0 and t[10] == 1.0
        assert q[0, 10] == 1.0 and qd[0, 10] == 0.0
        assert qdd[0, 10] == pytest.approx(0.5625, rel=1e-12)
        assert q.shape == (1, 51)


# --- errors name the option and what was expected -----------------------------------------


@pytest.mark.parametrize(
    ("waypoints", "options", "pattern"),
    [
        ([0.0, 3.0], {"end_time": 1, "accel_time": 0.2, "peak_velocity": 5}, "at most two"),
        ([0.0, 3.0], {"end_time": -1.0}, "end_time: expected positive"),
        ([0.0, 3.0], {"accel_time": 0.0}, "accel_time: expected positive"),
        ([0.0, 3.0], {"acceleration": math.nan}, "acceleration: expected positive"),
        ([0.0, 3.0], {"peak_velocity": math.inf}, "peak_velocity: expected positive"),
        (
            np.zeros((2, 101)),
            {"end_time": [1.0, 2.0, 3.0]},
            r"end_time: expected a positive finite scalar, a vector of 2 or a 2x100 matrix, "
            r"got shape \(3,\)",
        ),
        ([[0.0, 1.0], [0.0, 2.0]], {"peak_velocity": [[1.0, 1.0]]}, r"peak_velocity.*\(1, 2\)"),
        ([0.0, 3.0], {"end_time": "fast"}, "end_time: expected"),
        # d = 3, tF = 2: need 1.5 < v <= 3.
        ([0.0, 3.0], {"end_time": 2.0, "peak_velocity": 1.5}, "lower bound.*peak_velocity"),
        ([0.0, 3.0], {"end_time": 2.0, "peak_velocity": 3.5}, "upper bound.*peak_velocity"),
        ([0.0, 3.0], {"end_time": 2.0, "accel_time": 1.5}, "upper bound.*accel_time"),
        # a < 4d/tF², v*tA > d, a*tA² > d, v² > a*d:
        ([0.0, 3.0], {"end_time": 2.0, "acceleration": 2.9}, "upper bound.*acceleration"),
        ([0.0, 3.0], {"accel_time": 2.0, "peak_velocity": 2.0}, "upper bound.*peak_velocity"),
        ([0.0, 3.0], {"accel_time": 1.0, "acceleration": 4.0}, "upper bound.*acceleration"),
        ([0.0, 3.0], {"peak_velocity": 2.0, "acceleration": 1.0}, "upper bound.*acceleration"),
        ([0.0, math.nan], {}, "waypoints: expected finite"),
        ([[0.0, 1.0], [0.0, math.inf]], {}, "waypoints: expected finite.*row 1, column 1"),
        ([1.0], {}, "waypoints: expected at least 2"),
        ([[1.0], [2.0]], {}, "waypoints: expected at least 2"),
        (np.zeros((2, 2, 2)), {}, "waypoints: expected shape"),
        ([["a", "b"]], {}, "waypoints: expected a real array"),
    ],
)
def test_bad_input_raises(waypoints: object, options: dict[str, object], pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern):
        trapveltraj(waypoints, 11, **options)


def test_bound_error_locates_the_segment() -> None:
    # tF = 1, v = 4: d = 3 gives 3 < 4 <= 6 (fine); only row 1, segment 2 (d = 4) has v <= d/tF.
    w = [[0.0, 3.0, 6.0, 9.0], [0.0, 3.0, 6.0, 10.0]]
    with pytest.raises(TrajectoryError, match=r"lower bound.*row 1, segment 2 \(d=4\)"):
        trapveltraj(w, 5, end_time=1.0, peak_velocity=4.0)


@pytest.mark.parametrize("num_samples", [1, 0, -5, 2.5, 501.0, "10", True, None])
def test_bad_num_samples(num_samples: object) -> None:
    with pytest.raises(ValueError, match="num_samples: expected an integer >= 2"):
        trapveltraj([0.0, 1.0], num_samples)


def test_outputs_are_fresh_writable_arrays() -> None:
    w = np.array([[0.0, 1.0]])
    q, qd, qdd, t = trapveltraj(w, 5)
    for arr in (q, qd, qdd, t):
        assert arr.flags.writeable
    q[0, 0] = 99.0
    assert w[0, 0] == 0.0


# --- property: random finite waypoints ---------------------------------------------------


@settings(max_examples=80, deadline=None)
@given(data=st.data())
def test_random_waypoints(data: st.DataObject) -> None:
    n = data.draw(st.integers(1, 3), label="n")
    p = data.draw(st.integers(2, 6), label="p")
    w = data.draw(
        arrays(np.float64, (n, p), elements=st.floats(-1e3, 1e3, allow_subnormal=False)),
        label="waypoints",
    )
    num = data.draw(st.integers(2, 300), label="num_samples")
    q, qd, qdd, t = trapveltraj(w, num)
    assert q.shape == qd.shape == qdd.shape == (n, num) and t.shape == (num,)
    assert t[0] == 0.0 and t[-1] == p - 1
    assert np.all(np.diff(t) > 0)
    # Every sample lies on segment floor(t) (the default tF is 1 s) between its endpoints,
    # moving monotonically from one to the other.
    seg = np.minimum(np.floor(t).astype(int), p - 2)
    start, end = w[:, seg], w[:, seg + 1]
    tol = 1e-12 * (1 + np.max(np.abs(w)))
    assert np.all(q >= np.minimum(start, end) - tol) and np.all(q <= np.maximum(start, end) + tol)
    assert np.all(qd * np.sign(end - start) >= 0)
    same = seg[1:] == seg[:-1]
    steps = np.diff(q, axis=1) * np.sign(end - start)[:, 1:]
    assert np.all(steps[:, same] >= -tol)
    on_waypoint = t == np.round(t)
    np.testing.assert_array_equal(q[:, on_waypoint], w[:, np.round(t[on_waypoint]).astype(int)])
    np.testing.assert_array_equal(qd[:, on_waypoint], 0.0)
    # With N = m(p - 1) + 1 every m-th sample is a waypoint.
    m = data.draw(st.integers(1, 299 // (p - 1)), label="m")
    q, qd, qdd, t = trapveltraj(w, m * (p - 1) + 1)
    np.testing.assert_array_equal(t[::m], np.arange(p, dtype=float))
    np.testing.assert_array_equal(q[:, ::m], w)
    np.testing.assert_array_equal(qd[:, ::m], 0.0)
    np.testing.assert_allclose(qdd[:, :-1:m], 4.5 * np.diff(w, axis=1), rtol=1e-12, atol=0)


# --- joint sweeps ------------------------------------------------------------------------


def test_sample_times_colon_grid() -> None:
    t = sample_times(0.0, 1.0, 0.01)
    assert t.shape == (101,)
    assert t[-1] == 1.0
    np.testing.assert_array_equal(t[:-1], np.arange(100) * 0.01)
    assert sample_times(0.0, 0.3, 0.1).tolist() == [0.0, 0.1, 0.2, 0.3]  # 3*0.1 != 0.3 in floats
    np.testing.assert_allclose(sample_times(0.0, 1.0, 0.3), [0, 0.3, 0.6, 0.9], rtol=0, atol=1e-15)
    assert sample_times(1.0, 0.0, -0.25).tolist() == [1.0, 0.75, 0.5, 0.25, 0.0]
    assert sample_times(2.0, 2.0, 0.5).tolist() == [2.0]
    assert sample_times(1.0, 0.0, 0.1).shape == (0,)  # empty, as MATLAB's 1:0.1:0


@pytest.mark.parametrize(
    ("start", "stop", "step"), [(0.0, 1.0, 0.0), (0.0, math.nan, 0.1), (0.0, 1.0, math.inf)]
)
def test_sample_times_rejects_bad_grids(start: float, stop: float, step: float) -> None:
    with pytest.raises(ValueError, match="sample_times"):
        sample_times(start, stop, step)


def test_sinusoid_derivatives_match_finite_differences() -> None:
    s = Sinusoid(amplitude=0.7, frequency=1.3, phase=0.4, offset=-0.2)
    t = np.linspace(0.0, 2.0, 41)
    h = 1e-5
    # Central differences: truncation A*ω³*h²/6 ≈ 6e-9 (velocity), A*ω⁴*h²/6 ≈ 5e-8.
    velocity = (s.position(t + h) - s.position(t - h)) / (2 * h)
    acceleration = (s.velocity(t + h) - s.velocity(t - h)) / (2 * h)
    np.testing.assert_allclose(velocity, s.velocity(t), rtol=0, atol=1e-7)
    np.testing.assert_allclose(acceleration, s.acceleration(t), rtol=0, atol=1e-6)
    assert s.position(0.0) == pytest.approx(-0.2 + 0.7 * math.sin(0.4), abs=1e-15)
    assert s.position(t).shape == t.shape


def test_sinusoid_rejects_non_finite() -> None:
    with pytest.raises(ValueError, match="Sinusoid.frequency"):
        Sinusoid(1.0, math.nan)


def test_joint_sweep_held_joints_and_layout() -> None:
    t = np.array([0.0, 0.125, 0.25])
    sweep = joint_sweep(t, [Sinusoid(2.0, 1.0), 0.5])
    assert sweep.q.shape == sweep.qd.shape == sweep.qdd.shape == (3, 2)
    np.testing.assert_allclose(sweep.q[:, 0], 2.0 * np.sin(2 * np.pi * t), atol=1e-15)
    np.testing.assert_array_equal(sweep.q[:, 1], 0.5)
    np.testing.assert_array_equal(sweep.qd[:, 1], 0.0)
    np.testing.assert_array_equal(sweep.qdd[:, 1], 0.0)
    with pytest.raises(ValueError, match=r"profiles\[1\]"):
        joint_sweep(t, [Sinusoid(1.0, 1.0), "theta"])
    with pytest.raises(ValueError, match="profiles"):
        joint_sweep(t, [])


def test_joint_sweep_record_is_read_only() -> None:
    sweep = joint_sweep([0.0, 1.0], [1.0])
    for arr in (sweep.t, sweep.q, sweep.qd, sweep.qdd):
        with pytest.raises(ValueError):
            arr[0] = 1.0
    with pytest.raises(ValueError, match="JointSweep.qd"):
        JointSweep(t=[0.0, 1.0], q=np.zeros((2, 3)), qd=np.zeros((2, 2)), qdd=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="JointSweep.q"):
        JointSweep(t=[0.0, 1.0], q=np.zeros(2), qd=np.zeros(2), qdd=np.zeros(2))


def test_seed_sweep() -> None:
    sweep = seed_sweep()
    assert sweep.t.shape == (101,)
    assert sweep.q.shape == sweep.qd.shape == sweep.qdd.shape == (101, 4)
    assert sweep.t[0] == 0.0 and sweep.t[-1] == 1.0
    assert sweep.t[14] == pytest.approx(0.14, abs=1e-15)  # the seed's step 15
    # seed_step15.json: phi(0.14) as printed by the report; theta(0.14) = π/2·sin(0.56π).
    assert sweep.q[14, 0] == pytest.approx(-0.6051596857495171, abs=1e-12)
    assert sweep.q[14, 1] == pytest.approx(1.5429732053, abs=1e-9)
    np.testing.assert_array_equal(sweep.q[:, 2:], 0.0)
    np.testing.assert_array_equal(sweep.qd[:, 2:], 0.0)
    # d/dt at t = 0: phi' = -π/4·2π = -π²/2, theta' = π/2·4π = 2π².
    np.testing.assert_allclose(sweep.qd[0, :2], [-np.pi**2 / 2, 2 * np.pi**2], rtol=1e-14)
    # d²/dt² at t = 1/8: phi'' = π/4·(2π)²·sin(π/4), theta'' = -π/2·(4π)²·sin(π/2).
    np.testing.assert_allclose(
        joint_sweep([0.125], [Sinusoid(-np.pi / 4, 1.0), Sinusoid(np.pi / 2, 2.0)]).qdd[0],
        [np.pi**3 * math.sin(math.pi / 4), -8 * np.pi**3],
        rtol=1e-14,
    )
