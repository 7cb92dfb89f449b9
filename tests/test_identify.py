"""derive identify: data simulated by roboticstoolbox-python's ``rne`` and Pinocchio's ``rnea``
(friction and armature added as the toolbox's ``Link`` defines them) on perturbed robots, the
base parameters recovered, the consistent robot file written, loaded and checked against the
same tools on a held-out trajectory; the data file's errors; the robot file's round trip.

The dynamics model identified is the committed generated NumPy module; the truth's π comes
from Pinocchio (:func:`pinocchio_parameters`), its torques from the toolbox or Pinocchio.
"""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest
import scipy.linalg
import sympy as sp

from derive.check.oracles import PinocchioOracle, pinocchio_dynamics, toolbox_dynamics
from derive.check.urdf_export import link_name, urdf_from_robot
from derive.model.robot import Drive, RobotFileError, builtin_robot_names, load_robot
from derive.studies.identify import identify, plot_identification, report
from derive.studies.identify_data import IdentificationDataError, column_names, read_measurements
from derive.studies.identify_file import identified_robot_text, toml_text
from derive.studies.identify_physical import pseudo_inertia
from tests.conftest import DATA, committed_module

BODY = ("m", "mx", "my", "mz", "XX", "XY", "YY", "XZ", "YZ", "ZZ")
INERTIA_ENTRIES = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))


def _parameter_transform(rotation: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """(10, 10) T with π_joint = T π_frame for a body frame placed at (R, p) in the joint frame
    (x_joint = R x + p): m, h' = R h + m p, I' = R I Rᵀ + 2(pᵀRh)1 − (Rh pᵀ + p (Rh)ᵀ)
    + m(|p|²1 − p pᵀ) (the parallel-axis theorem for inertia about the origin)."""
    result = np.zeros((10, 10))
    for column in range(10):
        unit = np.zeros(10)
        unit[column] = 1
        mass, h = unit[0], unit[1:4]
        inertia = np.zeros((3, 3))
        for value, (r, c) in zip(unit[4:], INERTIA_ENTRIES, strict=True):
            inertia[r, c] = inertia[c, r] = value
        turned = rotation @ h
        moved = (rotation @ inertia @ rotation.T + 2 * (origin @ turned) * np.eye(3)
                 - np.outer(turned, origin) - np.outer(origin, turned)
                 + mass * (origin @ origin * np.eye(3) - np.outer(origin, origin)))
        result[:, column] = [mass, *(turned + mass * origin), *(moved[r, c] for r, c in INERTIA_ENTRIES)]
    return result


def pinocchio_parameters(robot) -> np.ndarray:
    """π (14·DOF,) of ``robot`` in derive's layout from Pinocchio, not from derive: its
    joint-frame body parameters (``toDynamicParameters`` on derive's URDF export) mapped by the
    constant placement of ``link_k`` to bodies about frame k's origin, then the drives
    [G² Jm, G² B, |G| Tc+, |G| Tc−] from the file."""
    import pinocchio

    oracle = PinocchioOracle(robot)
    model = oracle.model
    bodies = []
    for joint, pin_joint in zip(robot.moving_joints, oracle.joints, strict=True):
        frame = model.frames[model.getFrameId(link_name(joint.index), pinocchio.FrameType.BODY)]
        assert frame.parentJoint == pin_joint.id
        transform = _parameter_transform(frame.placement.rotation, frame.placement.translation)
        bodies.append(np.linalg.solve(transform, model.inertias[pin_joint.id].toDynamicParameters()))
    drives = []
    for joint in robot.moving_joints:
        gear = float(joint.drive.gear_ratio)
        positive, negative = (float(value) for value in joint.drive.coulomb_friction)
        drives += [gear**2 * float(joint.drive.motor_inertia),
                   gear**2 * float(joint.drive.viscous_friction),
                   abs(gear) * positive, abs(gear) * negative]
    return np.concatenate([*bodies, drives])


@pytest.mark.parametrize("name", ["puma560", "denso_hsr", "panda"])
def test_the_modules_dynamic_parameters_are_pinocchios(name):
    """The committed module's π constant against Pinocchio's parameters of the same file."""
    expected = pinocchio_parameters(load_robot(name))
    np.testing.assert_allclose(committed_module(name).DYNAMIC_PARAMETERS, expected, rtol=1e-12,
                               atol=1e-12 * np.max(np.abs(expected)))


# -- data ---------------------------------------------------------------------------------

def fourier_trajectory(rng, robot, seconds: float, hz: float, harmonics: int = 5):
    """A random periodic Fourier-series trajectory (Swevers) within half the joint limits:
    t (K,), q, q̇, q̈ (K, DOF), file units (prismatic joints in the file's length unit)."""
    dof = robot.dof
    omega = 2 * np.pi / seconds
    k = np.arange(1, harmonics + 1)
    centre, amplitude = np.zeros(dof), np.full(dof, 1.2)
    for j, joint in enumerate(robot.moving_joints):
        if joint.limits is not None:
            low, high = joint.limits
            centre[j], amplitude[j] = (low + high) / 2, min(1.2, 0.25 * (high - low))
        elif joint.type.value == "prismatic":
            centre[j], amplitude[j] = 100.0, 60.0
    a = rng.normal(size=(dof, harmonics)) / harmonics
    b = rng.normal(size=(dof, harmonics)) / harmonics
    t = np.arange(0, seconds, 1 / hz)
    sine, cosine = np.sin(omega * np.outer(t, k)), np.cos(omega * np.outer(t, k))
    q = sine @ (a / (omega * k)).T - cosine @ (b / (omega * k)).T
    qd = cosine @ a.T + sine @ b.T
    qdd = -sine @ (a * omega * k).T + cosine @ (b * omega * k).T
    peak = np.max(np.abs(q - q.mean(axis=0)), axis=0)
    factor = amplitude / peak
    return t, centre + (q - q.mean(axis=0)) * factor, qd * factor, qdd * factor


def torques(oracle, q, qd, qdd) -> np.ndarray:
    return np.array([oracle.inverse_dynamics(*sample) for sample in zip(q, qd, qdd, strict=True)])


def write_csv(path, t, q, tau, qd=None, qdd=None) -> None:
    dof = q.shape[1]
    columns = [t, q] + ([qd, qdd] if qd is not None else []) + [tau]
    np.savetxt(path, np.column_stack(columns), delimiter=",", comments="",
               header=",".join(column_names(dof, derivatives=qd is not None)))


def perturbed(robot, rng, *, add_friction: bool = False):
    """The robot with every mass, centre of mass, inertia and drive value changed by 20–50 %
    (up or down; inertias scaled as a whole so they stay physical); with ``add_friction`` every
    moving joint gets viscous and Coulomb friction the file does not have."""
    def factor() -> sp.Float:
        return sp.Float(1 + rng.choice([-1, 1]) * rng.uniform(0.2, 0.5))

    joints = []
    for joint in robot.joints:
        body, drive = joint.body, joint.drive
        if body is not None:
            scale = factor()
            body = dataclasses.replace(
                body, mass=body.mass * factor(), com=tuple(value * factor() for value in body.com),
                inertia=tuple(value * scale for value in body.inertia))
        if joint.is_moving:
            if add_friction:
                drive = Drive(motor_inertia=sp.Float(rng.uniform(1e-5, 1e-4)),
                              gear_ratio=sp.Integer(50),
                              viscous_friction=sp.Float(rng.uniform(1e-5, 1e-4)),
                              coulomb_friction=(sp.Float(rng.uniform(1e-3, 5e-3)),
                                                sp.Float(-rng.uniform(1e-3, 5e-3))))
            else:
                drive = dataclasses.replace(
                    drive, motor_inertia=drive.motor_inertia * factor(),
                    viscous_friction=drive.viscous_friction * factor(),
                    coulomb_friction=tuple(value * factor() for value in drive.coulomb_friction))
        joints.append(dataclasses.replace(joint, body=body, drive=drive))
    return dataclasses.replace(robot, joints=tuple(joints))


def relative_rms_error(predicted: np.ndarray, measured: np.ndarray) -> np.ndarray:
    """(DOF,) RMS of the error per joint over the RMS of the measured torque."""
    return np.sqrt(np.mean((predicted - measured) ** 2, axis=0) / np.mean(measured**2, axis=0))


def noisy(rng, tau: np.ndarray, share: float = 0.02) -> np.ndarray:
    """τ plus white noise of ``share`` of each joint's RMS torque."""
    return tau + rng.normal(size=tau.shape) * share * np.sqrt(np.mean(tau**2, axis=0))


# -- the Puma: the toolbox's rne, positions only, noisy, 100 Hz -----------------------------

@pytest.fixture(scope="module")
def puma_case(tmp_path_factory):
    rng = np.random.default_rng(2512)
    robot = load_robot("puma560")
    truth = perturbed(robot, rng)
    oracle = toolbox_dynamics(truth)
    folder = tmp_path_factory.mktemp("identify-puma")
    t, q, qd, qdd = fourier_trajectory(rng, robot, 10.0, 100.0)
    write_csv(folder / "data.csv", t, q, noisy(rng, torques(oracle, q, qd, qdd)))
    model = committed_module("puma560")
    result = identify(model, robot, folder / "data.csv")
    out = folder / "identified.toml"
    out.write_text(identified_robot_text(robot, result.pi, "identified in a test"))
    held_out = fourier_trajectory(np.random.default_rng(99), robot, 10.0, 100.0)
    return {"robot": robot, "truth": truth, "oracle": oracle, "model": model, "result": result,
            "out": out, "held_out": held_out}


def test_puma_perturbed_file_recovered_on_held_out_trajectory(puma_case):
    """The identified file, simulated by the toolbox, predicts another trajectory's torques
    within 2 % of their RMS on every joint (the nominal file misses by 15–40 %)."""
    identified = toolbox_dynamics(load_robot(puma_case["out"]))
    _, q, qd, qdd = puma_case["held_out"]
    measured = torques(puma_case["oracle"], q, qd, qdd)
    nominal = relative_rms_error(torques(toolbox_dynamics(puma_case["robot"]), q, qd, qdd), measured)
    error = relative_rms_error(torques(identified, q, qd, qdd), measured)
    assert np.all(nominal > 0.1), nominal
    assert np.all(error < 0.02), error


def test_puma_base_parameters_match_the_truth(puma_case):
    """β̂ against K π of the perturbed robot (Pinocchio's parameters of it): every well-determined
    base parameter (relative σ below 2 %) within 4 σ, and the fit's residual at the noise level
    (2 % of the RMS, about 1 % after the 10 Hz low-pass)."""
    result, model = puma_case["result"], puma_case["model"]
    true_beta = model.base_parameters(pinocchio_parameters(puma_case["truth"]))
    sure = result.relative_std_percent < 2
    assert np.sum(sure) >= 15
    assert np.all(np.abs(result.beta - true_beta)[sure] < 4 * result.beta_std[sure])
    assert np.all(result.residual_rms < 0.02 * result.torque_rms)
    assert np.all(result.consistent_residual_rms < 0.02 * result.torque_rms)
    assert 1 < result.condition_number < 1e6


def test_puma_identified_parameters_are_physical(puma_case):
    """Every body's pseudo-inertia positive definite, friction and armature of the right sign,
    in π and in the written file, which derive loads (its loader checks the same rules)."""
    result = puma_case["result"]
    dof = puma_case["robot"].dof
    for k in range(dof):
        assert np.min(np.linalg.eigvalsh(pseudo_inertia(result.pi[10 * k:10 * k + 10]))) > 0
    drives = result.pi[10 * dof:].reshape(dof, 4)
    assert np.all(drives[:, :3] >= 0) and np.all(drives[:, 3] <= 0)
    loaded = load_robot(puma_case["out"])
    assert all(float(joint.body.mass) > 0 for joint in loaded.joints)


def _fit_objective(pi, case) -> float:
    """χ² + λ·prior of identify_physical's docstring, written here from its definition."""
    chi2 = np.sum((case["information_factor"] @ (case["base_map"] @ pi - case["estimate"])) ** 2)
    count = len(case["attached"])
    reference = case["reference_mass"] * np.diag([case["reference_length"] ** 2] * 3 + [1.0])
    prior = np.sum(((pi[10 * count:] - case["nominal"][10 * count:]) / case["drive_scales"]) ** 2)
    for k in range(count):
        own = slice(10 * k, 10 * k + 10)
        target = pseudo_inertia(case["nominal"][own] - case["attached"][k]) + 1e-3 * reference
        ratio = np.linalg.solve(target, pseudo_inertia(pi[own] - case["attached"][k]))
        prior += np.trace(ratio) - np.log(np.linalg.det(ratio)) - 4
    return chi2 + prior


def test_consistent_fit_is_the_optimum():
    """A noisy, unphysical β̂ of two bodies and two drives, one body light and nearly flat:
    the returned π is physical and no physical perturbation of it (bodies in every direction,
    drives away from their bounds) lowers the objective, to second order in the step."""
    from derive.studies.identify_physical import consistent_parameters

    rng = np.random.default_rng(25)
    bodies = [np.array([2.0, 0.1, 0.0, 0.05, 0.04, 0.0, 0.05, 0.0, 0.0, 0.02]),
              np.array([0.2, 0.0, 0.0, 0.0, 2e-4, 0.0, 2e-4, 0.0, 0.0, 1e-6])]
    nominal = np.concatenate([*bodies, [0.1, 0.5, 0.2, -0.2], [0.0, 0.1, 0.0, 0.0]])
    base_map = rng.normal(size=(20, 28))
    case = {"base_map": base_map, "information_factor": np.diag(rng.uniform(50, 500, 20)),
            "estimate": base_map @ (nominal * rng.uniform(0.5, 1.5, 28)) + rng.normal(0, 0.2, 20),
            "nominal": nominal, "attached": np.zeros((2, 10)),
            "drive_scales": np.array([0.1, 0.5, 0.2, 0.2, 1.0, 0.1, 1.0, 1.0]),
            "reference_mass": 1.1, "reference_length": 0.1}
    result = consistent_parameters(**case)
    pi = result.pi
    for k in range(2):
        assert np.min(np.linalg.eigvalsh(pseudo_inertia(pi[10 * k:10 * k + 10]))) > 0
    drives = pi[20:].reshape(2, 4)
    assert np.all(drives[:, :3] >= 0) and np.all(drives[:, 3] <= 0)
    best = _fit_objective(pi, case)
    assert best == pytest.approx(result.chi2_increase + result.prior, rel=1e-9)
    free = np.ones(28, dtype=bool)
    free[20:] = np.abs(pi[20:]) > 1e-6  # drives on their bounds move one way only
    for _ in range(200):
        step = rng.normal(size=28) * free * np.maximum(np.abs(pi), 1e-4) * 1e-5
        for sign in (1, -1):
            trial = pi + sign * step
            physical = all(np.min(np.linalg.eigvalsh(pseudo_inertia(trial[10 * k:10 * k + 10]))) > 0
                           for k in range(2))
            if physical:
                assert _fit_objective(trial, case) >= best - 1e-9 * abs(best)


def test_puma_written_file_round_trip(puma_case):
    """The written file keeps the geometry and limits, and its π (Pinocchio's parameters of
    its URDF export, drives from the file) is the identified π."""
    original = tomllib.loads((DATA.parent.parent / "derive" / "robots" / "puma560.toml").read_text())
    written = tomllib.loads(puma_case["out"].read_text())
    for before, after in zip(original["joints"], written["joints"], strict=True):
        for key in ("name", "type", "d", "a", "alpha", "limits", "gear_ratio"):
            assert after[key] == before[key]
    regenerated = pinocchio_parameters(load_robot(puma_case["out"]))
    np.testing.assert_allclose(regenerated, puma_case["result"].pi, rtol=1e-9,
                               atol=1e-12 * np.max(np.abs(regenerated)))


def test_puma_report_and_plot(puma_case, tmp_path):
    result = puma_case["result"]
    text = report(result)
    assert f"cond(W) = {result.condition_number:.4g}" in text
    for name in result.base_names:
        assert name in text
    path = tmp_path / "fit.png"
    plot_identification(result, path)
    from matplotlib.image import imread

    image = imread(path)
    assert image.shape[0] > 400 and image.shape[1] > 1000
    assert np.std(image[..., :3]) > 0.05  # drawn, not blank


# -- the HSR: a prismatic joint in mm, Pinocchio's rnea, friction the file does not have ----

def test_hsr_prismatic_mm_with_friction_added(tmp_path):
    """The HSR (mm, prismatic d1, no drives in the file) against Pinocchio with friction and
    armature added to the truth: identification finds them, and the written file predicts a
    held-out trajectory within 3 % of the RMS torque of every joint; d1's gravity and its
    Coulomb offset are reported as not separable (the prior splits them)."""
    rng = np.random.default_rng(48)
    robot = load_robot("denso_hsr")
    truth = perturbed(robot, rng, add_friction=True)
    oracle = pinocchio_dynamics(truth)
    t, q, qd, qdd = fourier_trajectory(rng, robot, 10.0, 200.0)
    write_csv(tmp_path / "data.csv", t, q, noisy(rng, torques(oracle, q, qd, qdd)))
    result = identify(committed_module(robot.name), robot, tmp_path / "data.csv")
    # d1 never rests: its Coulomb pair's constant part and m3 g are one constant force.
    assert set(result.inseparable) == {"m3R", "fcp3", "fcn3"}
    assert "not separable on this trajectory" in report(result)
    out = tmp_path / "hsr.toml"
    out.write_text(identified_robot_text(robot, result.pi, "identified"))
    identified = pinocchio_dynamics(load_robot(out))
    _, q, qd, qdd = fourier_trajectory(np.random.default_rng(5), robot, 10.0, 100.0)
    measured = torques(oracle, q, qd, qdd)
    assert np.all(relative_rms_error(torques(identified, q, qd, qdd), measured) < 0.03)
    assert np.all(relative_rms_error(torques(pinocchio_dynamics(robot), q, qd, qdd), measured) > 0.05)


def test_exact_derivatives_give_the_exact_base_parameters(tmp_path):
    """With q̇, q̈ in the file and noise-free torques (the toolbox's rne), β̂ = K π of the
    perturbed robot to 1e-7 of each parameter's scale: the least squares are exact."""
    rng = np.random.default_rng(11)
    robot = load_robot("puma560")
    truth = perturbed(robot, rng)
    t, q, qd, qdd = fourier_trajectory(rng, robot, 4.0, 50.0)
    write_csv(tmp_path / "data.csv", t, q, torques(toolbox_dynamics(truth), q, qd, qdd), qd, qdd)
    model = committed_module("puma560")
    result = identify(model, robot, tmp_path / "data.csv")
    expected = model.base_parameters(pinocchio_parameters(truth))
    scale = np.abs(expected) + result.beta_std.clip(max=np.abs(expected).max())
    np.testing.assert_array_less(np.abs(result.beta - expected), 1e-7 * np.maximum(scale, 1e-6))
    assert result.measurements.cutoff_hz is None
    np.testing.assert_array_less(result.residual_rms, 1e-8 * result.torque_rms)


@pytest.mark.exhaustive
def test_puma_1000_hz_positions_only(tmp_path):
    """10 s at 1000 Hz, positions only, 2 % noise: the held-out error stays within 2 %."""
    rng = np.random.default_rng(1000)
    robot = load_robot("puma560")
    truth = perturbed(robot, rng)
    oracle = toolbox_dynamics(truth)
    t, q, qd, qdd = fourier_trajectory(rng, robot, 10.0, 1000.0)
    write_csv(tmp_path / "data.csv", t, q, noisy(rng, torques(oracle, q, qd, qdd)))
    result = identify(committed_module(robot.name), robot, tmp_path / "data.csv")
    out = tmp_path / "puma.toml"
    out.write_text(identified_robot_text(robot, result.pi, "identified"))
    _, q, qd, qdd = fourier_trajectory(np.random.default_rng(3), robot, 10.0, 100.0)
    error = relative_rms_error(torques(toolbox_dynamics(load_robot(out)), q, qd, qdd),
                               torques(oracle, q, qd, qdd))
    assert np.all(error < 0.02), error


# -- the robot file: rewriting with the file's own π gives the file's values ----------------

@pytest.mark.parametrize("name", ["dyn_fixed_rows", "dyn_joint_form_mm"])
def test_rewrite_with_the_files_own_parameters(name, tmp_path):
    """π of the file itself (Pinocchio's, which lumps fixed rows and the payload its own way)
    written back: fixed rows' bodies and the payload are kept, the moving rows get their own
    bodies again (mm, kg·mm², expressions of [parameters] as numbers), and the file loads."""
    path = DATA / "robots" / f"{name}.toml"
    robot = load_robot(path)
    pi = pinocchio_parameters(robot)
    out = tmp_path / f"{name}.toml"
    out.write_text(identified_robot_text(robot, pi, "round trip"))
    loaded = load_robot(out)
    defaults = {parameter.symbol: parameter.value for parameter in robot.parameters}
    for before, after in zip(robot.joints, loaded.joints, strict=True):
        if before.body is None:
            continue
        for field in ("mass", "com", "inertia"):
            old, new = getattr(before.body, field), getattr(after.body, field)
            old = np.array([float(sp.sympify(v).xreplace(defaults)) for v in np.atleast_1d(old)])
            new = np.array([float(v) for v in np.atleast_1d(new)])
            np.testing.assert_allclose(new, old, rtol=1e-9, atol=1e-9 * np.max(np.abs(old)))
    assert loaded.payload == robot.payload
    np.testing.assert_allclose(pinocchio_parameters(loaded), pi, rtol=1e-9,
                               atol=1e-12)


@pytest.mark.parametrize("name", builtin_robot_names())
def test_toml_text_reads_back_as_the_same_data(name):
    text = (DATA.parent.parent / "derive" / "robots" / f"{name}.toml").read_text()
    document = tomllib.loads(text)
    assert tomllib.loads(toml_text(document)) == document


def test_urdf_is_refused_for_writing(tmp_path):
    robot = load_robot(DATA / "robots" / "dyn_fixed_rows.toml")
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(urdf_from_robot(robot))
    from_urdf = load_robot(urdf)
    with pytest.raises(RobotFileError, match=r"arm\.urdf: derive identify writes a robot file"):
        identified_robot_text(from_urdf, np.zeros(14 * from_urdf.dof), "x")


# -- the data file's errors: one line naming the file ---------------------------------------

def _data(tmp_path, header: str, rows: list[str]):
    path = tmp_path / "log.csv"
    path.write_text("\n".join([header, *rows]) + "\n")
    return path


HEADER = "t,q1,q2,tau1,tau2"


def _rows(count: int, step: float = 0.01, late: int | None = None) -> list[str]:
    """Samples of q = (sin t, cos t); sample ``late`` is taken half a step late."""
    times = [k * step + (step / 2 if k == late else 0) for k in range(count)]
    return [f"{t:.6f},{np.sin(t):.9f},{np.cos(t):.9f},1,2" for t in times]


@pytest.mark.parametrize(("header", "rows", "message"), [
    ("t,q1,tau1,tau2", [], r"missing q2; expected the columns t, q1…q2, tau1…tau2"),
    ("t,q1,q2,tau1,tau2,current1", [], r"unknown 'current1'"),
    ("t,q1,q2,qd1,qd2,tau1,tau2", [], r"missing qdd1, qdd2"),
    ("t,q1,q1,tau1,tau2", [], r"column 'q1' appears twice"),
    (HEADER, ["0,1,2,3"], r"row 2 has 4 cells, expected 5"),
    (HEADER, ["0,1,nan,3,4"], r"row 2, column q2: expected a finite number, got nan"),
    (HEADER, ["0,1,x,3,4"], r"row 2, column q2: expected a number, got 'x'"),
    (HEADER, ["0,0,0,0,0", "0.01,0,0,0,0", "0.005,0,0,0,0"], r"strictly increasing t, but row 4"),
    (HEADER, _rows(300, late=150), r"row 152 is 0.015 s after the previous one"),
    (HEADER, _rows(40), r"expected more than \d+ samples to filter at 10 Hz"),
])
def test_bad_data_one_line(tmp_path, header, rows, message):
    path = _data(tmp_path, header, rows)
    with pytest.raises(IdentificationDataError, match=message) as error:
        read_measurements(path, 2)
    assert str(error.value).startswith(f"{path}: ") and "\n" not in str(error.value)


def test_too_few_samples_for_the_base_parameters(tmp_path):
    path = _data(tmp_path, HEADER, _rows(400))
    with pytest.raises(IdentificationDataError, match=r"at least 500 samples for the base "
                                                      r"parameters, got \d+ after the filter"):
        read_measurements(path, 2, minimum_samples=500)


def test_cutoff_checks(tmp_path):
    path = _data(tmp_path, HEADER, _rows(400))
    with pytest.raises(IdentificationDataError, match=r"between 0 and the Nyquist frequency 50 Hz"):
        read_measurements(path, 2, cutoff_hz=60)
    measured = read_measurements(path, 2, cutoff_hz=5)
    assert measured.cutoff_hz == 5 and measured.used == 400 - 2 * 40
    # sin and cos differentiated: the filter passes 0.16 Hz untouched
    inner = slice(measured.edge, 400 - measured.edge)
    np.testing.assert_allclose(measured.qd[inner, 0], np.cos(measured.t[inner]), atol=2e-4)
    np.testing.assert_allclose(measured.qdd[inner, 1], -np.cos(measured.t[inner]), atol=5e-3)


def test_rank_deficient_trajectory_is_refused(tmp_path):
    """A trajectory that moves only joint 1 leaves most base parameters unexcited."""
    robot = load_robot("denso_hsr")
    model = committed_module("denso_hsr")
    t = np.arange(0, 20, 0.01)
    q = np.zeros((len(t), 4))
    q[:, 0] = np.sin(t)
    path = tmp_path / "one_joint.csv"
    write_csv(path, t, q, np.zeros_like(q))
    with pytest.raises(IdentificationDataError, match=r"one_joint\.csv: the trajectory does not excite"):
        identify(model, robot, path)
