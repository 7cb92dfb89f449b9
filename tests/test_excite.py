"""derive excite: Fourier-series excitation within the bounds, cond(W) below random trajectories.

STAND-IN: until the generated CasADi module has ``base_regressor`` (issue 25), the optimiser
runs on a hand-written base regressor of the planar two-link arm's form (9 columns: inertias,
first moments with gravity, armature, viscous friction); what is tested is the optimiser, the
bounds and the file, not that regressor's physics. Its NumPy twin computes cond(W) independently.
"""

from __future__ import annotations

import casadi
import numpy as np
import pytest

from derive.model.robot import load_robot
from derive.studies.excite import (
    ExcitationError,
    excitation_bounds,
    excite,
    fourier_trajectory,
    write_excitation_csv,
)
from derive.studies.identify_data import read_measurements

GRAVITY = 9.81


def _columns(lib, q, qd, qdd):
    c1, s1, c2, s2 = lib.cos(q[0]), lib.sin(q[0]), lib.cos(q[1]), lib.sin(q[1])
    c12, s12 = lib.cos(q[0] + q[1]), lib.sin(q[0] + q[1])
    both = qdd[0] + qdd[1]
    first = [qdd[0], both,
             (2 * qdd[0] + qdd[1]) * c2 - (2 * qd[0] * qd[1] + qd[1] ** 2) * s2 + GRAVITY * c12,
             -(2 * qdd[0] + qdd[1]) * s2 - (2 * qd[0] * qd[1] + qd[1] ** 2) * c2 - GRAVITY * s12,
             GRAVITY * c1, -GRAVITY * s1, 0 * qdd[0], qd[0], 0 * qd[0]]
    second = [0 * qdd[0], both, qdd[0] * c2 + qd[0] ** 2 * s2 + GRAVITY * c12,
              -qdd[0] * s2 + qd[0] ** 2 * c2 - GRAVITY * s12, 0 * qdd[0], 0 * qdd[0], qdd[1],
              0 * qd[0], qd[1]]
    return first, second


def planar_base_regressor() -> casadi.Function:
    q, qd, qdd = (casadi.SX.sym(name, 2) for name in ("q", "qd", "qdd"))
    first, second = _columns(casadi, q, qd, qdd)
    matrix = casadi.vertcat(casadi.horzcat(*first), casadi.horzcat(*second))
    return casadi.Function("base_regressor", [q, qd, qdd], [matrix], ["q", "qd", "qdd"], ["Yb"])


def numpy_condition(q, qd, qdd) -> float:
    first, second = _columns(np, q.T, qd.T, qdd.T)
    rows = np.stack([np.stack(np.broadcast_arrays(*first), axis=1),
                     np.stack(np.broadcast_arrays(*second), axis=1)], axis=1)
    return float(np.linalg.cond(rows.reshape(-1, 9)))


@pytest.fixture(scope="module")
def excitation():
    return excite(planar_base_regressor(), load_robot("planar_2r"), period=10.0, harmonics=3,
                  velocity_limit=[2.0, 3.0], acceleration_limit=[4.0, 6.0], rate_hz=20.0)


def test_excitation_beats_random_trajectories(excitation):
    q, qd, qdd = excitation.q, excitation.qd, excitation.qdd
    assert excitation.condition_number == pytest.approx(numpy_condition(q, qd, qdd), rel=1e-9)
    assert excitation.condition_number < 0.5 * excitation.random_condition_number


def test_excitation_within_bounds_and_a_fourier_series(excitation):
    q, qd, qdd, t = excitation.q, excitation.qd, excitation.qdd, excitation.t
    assert np.all(np.abs(q) <= np.pi) and np.all(np.abs(qd) <= [2.0, 3.0])
    assert np.all(np.abs(qdd) <= [4.0, 6.0])
    np.testing.assert_allclose(t, np.arange(200) / 20.0)
    # the derivatives are those of q: a fine grid's central differences
    fine = np.linspace(0, 10, 20001)
    q_fine, qd_fine, _ = fourier_trajectory(fine, excitation.q0, excitation.a, excitation.b, 10.0)
    np.testing.assert_allclose(np.gradient(q_fine, fine, axis=0)[1:-1], qd_fine[1:-1], atol=1e-5)
    # periodic: the series at t = T is the series at 0
    end = fourier_trajectory(np.array([10.0]), excitation.q0, excitation.a, excitation.b, 10.0)
    np.testing.assert_allclose(np.concatenate(end, axis=1)[0], np.concatenate([q[0], qd[0], qdd[0]]),
                               atol=1e-12)


def test_csv_columns(excitation, tmp_path):
    path = tmp_path / "excite.csv"
    write_excitation_csv(excitation, path)
    assert path.read_text().splitlines()[0] == "t,q1,q2,qd1,qd2,qdd1,qdd2"
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(data, np.column_stack([excitation.t, excitation.q,
                                                         excitation.qd, excitation.qdd]))
    # with torques appended it is a derive identify data file
    lines = path.read_text().splitlines()
    with_tau = [lines[0] + ",tau1,tau2", *(line + ",0,0" for line in lines[1:])]
    (tmp_path / "data.csv").write_text("\n".join(with_tau) + "\n")
    measured = read_measurements(tmp_path / "data.csv", 2)
    np.testing.assert_array_equal(measured.qdd, excitation.qdd)


def test_bounds_errors():
    robot = load_robot("planar_2r")
    with pytest.raises(ExcitationError, match=r"no velocity limit for theta1, theta2 in the "
                                              r"robot file; give --velocity-limit"):
        excitation_bounds(robot, period=5, harmonics=2)
    with pytest.raises(ExcitationError, match="expected positive velocity limits"):
        excitation_bounds(robot, period=5, harmonics=2, velocity_limit=[1, 0])
    low, _, _, acceleration = excitation_bounds(robot, period=5, harmonics=2, velocity_limit=1.5)
    np.testing.assert_allclose(acceleration, 1.5 * 2 * np.pi * 2 / 5)
    np.testing.assert_allclose(low, -np.pi)
    with pytest.raises(ExcitationError, match="needs limits"):
        excitation_bounds(load_robot("denso_hsr"), period=5, harmonics=2)
