"""``derive excite`` and ``derive identify`` from the command line: an excitation of the planar
arm, its torques simulated by roboticstoolbox-python's ``rne`` on a perturbed copy (2 % noise,
positions only), the identified file against the same tool on a held-out trajectory; the
one-line errors (exit 2) of bad data and of robots without inertial data."""

from __future__ import annotations

import numpy as np
import pytest

from derive.check.oracles import toolbox_dynamics
from derive.cli import main
from derive.model.robot import load_robot
from tests.conftest import DATA
from tests.test_identify import (
    fourier_trajectory,
    noisy,
    perturbed,
    relative_rms_error,
    torques,
    write_csv,
)


@pytest.fixture(scope="module")
def planar_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("identify-cli")
    trajectory = folder / "excite.csv"
    assert main(["excite", "planar_2r", "--period", "10", "--harmonics", "3",
                 "--velocity-limit", "2", "--acceleration-limit", "6", "--rate", "200",
                 "-o", str(trajectory)]) == 0
    data = np.loadtxt(trajectory, delimiter=",", skiprows=1)
    t, q, qd, qdd = data[:, 0], data[:, 1:3], data[:, 3:5], data[:, 5:7]
    rng = np.random.default_rng(2)
    robot = load_robot("planar_2r")
    truth = perturbed(robot, rng, add_friction=True)
    oracle = toolbox_dynamics(truth)
    write_csv(folder / "data.csv", t, q, noisy(rng, torques(oracle, q, qd, qdd)))
    out, plot = folder / "planar_identified.toml", folder / "fit.png"
    code = main(["identify", "planar_2r", str(folder / "data.csv"), "-o", str(out),
                 "--plot", str(plot)])
    return {"code": code, "robot": robot, "oracle": oracle, "out": out, "plot": plot,
            "trajectory": data}


def test_excite_writes_a_trajectory_within_the_bounds(planar_run):
    data = planar_run["trajectory"]
    assert data.shape == (2000, 7)
    assert np.all(np.abs(data[:, 3:5]) <= 2 + 1e-9) and np.all(np.abs(data[:, 5:7]) <= 6 + 1e-9)


def test_identified_file_predicts_a_held_out_trajectory(planar_run, capsys):
    assert planar_run["code"] == 0
    identified = toolbox_dynamics(load_robot(planar_run["out"]))
    _, q, qd, qdd = fourier_trajectory(np.random.default_rng(8), planar_run["robot"], 10.0, 100.0)
    measured = torques(planar_run["oracle"], q, qd, qdd)
    assert np.all(relative_rms_error(torques(identified, q, qd, qdd), measured) < 0.03)
    from matplotlib.image import imread

    assert imread(planar_run["plot"]).shape[1] > 600


def test_excite_and_identify_print_their_summaries(tmp_path, capsys):
    assert main(["excite", "planar_2r", "--period", "4", "--harmonics", "2",
                 "--velocity-limit", "1", "-o", str(tmp_path / "e.csv")]) == 0
    printed = capsys.readouterr().out
    assert "cond(W) = " in printed and "random trajectories of the same bounds" in printed
    assert f"wrote {tmp_path / 'e.csv'}" in printed


@pytest.mark.parametrize(("arguments", "message"), [
    (["excite", "stanford_arm", "--period", "5", "--harmonics", "2", "-o", "x.csv"],
     "no velocity limit for"),
    (["excite", "planar_2r", "--period", "0", "--harmonics", "2", "-o", "x.csv"], None),
    (["identify", "planar_2r", "missing.csv", "-o", "x.toml"], "missing.csv"),
])
def test_bad_input_is_one_line_and_exit_2(arguments, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    if message is None:
        with pytest.raises(SystemExit) as exit_code:  # argparse: --period must be > 0
            main(arguments)
        assert exit_code.value.code == 2
        return
    assert main(arguments) == 2
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1 and not list(tmp_path.iterdir())


def test_identify_data_errors_are_one_line(tmp_path, capsys):
    data = tmp_path / "log.csv"
    data.write_text("t,q1,q2,tau1\n0,0,0,0\n")
    assert main(["identify", "planar_2r", str(data), "-o", str(tmp_path / "out.toml")]) == 2
    error = capsys.readouterr().err
    assert "missing tau2" in error and error.count("\n") == 1
    assert not (tmp_path / "out.toml").exists()


def test_a_robot_without_inertial_data_is_refused(tmp_path, capsys):
    robot = DATA / "robots" / "two_links.toml"
    assert not load_robot(robot).has_dynamics
    assert main(["excite", str(robot), "--period", "5", "--harmonics", "2", "--velocity-limit",
                 "1", "-o", str(tmp_path / "x.csv")]) == 2
    assert "derive excite needs a robot file with inertial data" in capsys.readouterr().err
    data = tmp_path / "log.csv"
    data.write_text("t,q1,q2,tau1,tau2\n")
    assert main(["identify", str(robot), str(data), "-o", str(tmp_path / "x.toml")]) == 2
    assert "derive identify needs a robot file with inertial data" in capsys.readouterr().err
    assert sorted(path.name for path in tmp_path.iterdir()) == ["log.csv"]
