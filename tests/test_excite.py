"""derive excite: Fourier-series excitation within the bounds, cond(W) below random trajectories.

The optimiser runs on the committed CasADi module's ``base_regressor`` of the planar arm,
cond(W) is checked again with the NumPy module's.
"""

from __future__ import annotations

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
from tests.conftest import committed_module


def numpy_condition(q, qd, qdd) -> float:
    """cond(W) from the NumPy module's base regressor (the optimiser runs on the CasADi one)."""
    stacked = committed_module("planar_2r").base_regressor(q, qd, qdd)
    return float(np.linalg.cond(stacked.reshape(-1, stacked.shape[-1])))


@pytest.fixture(scope="module")
def excitation():
    return excite(committed_module("planar_2r", "casadi").base_regressor, load_robot("planar_2r"), period=10.0, harmonics=3,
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
