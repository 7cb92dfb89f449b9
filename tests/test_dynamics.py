"""The generated dynamics against mathematics and roboticstoolbox-python.

Robots are drawn at random (seeded): both DH conventions, m and mm files, revolute and
prismatic joints, fixed rows, rotated bases, payloads, drives with armature and friction,
and physically valid inertias (boxes of random size and orientation). Each is checked with
identities that hold for any correct rigid-body model — M = ∂τ/∂q̈, C q̇ + g = τ(q, q̇, 0) −
friction, Ṁ − 2C skew, ∂²T/∂q̇² = M and ∂V/∂q = g by CasADi's automatic differentiation,
energy conserved along a free motion integrated with forward_dynamics — and, where the
toolbox can model the robot (no base, no payload), against its ``rne``, ``inertia``,
``coriolis``, ``gravload`` and ``accel``.
"""

from __future__ import annotations

from types import ModuleType

import casadi
import numpy as np
import pytest
import roboticstoolbox as rtb

from derive.output.render import import_generated, render_robot
from derive.model.robot import Robot, load_robot, parse_robot

SEEDS = range(6)


def _box_inertia(rng: np.random.Generator, mass: float, size: float) -> np.ndarray:
    """Inertia about the centre of a box of random sides (≤ size), randomly rotated."""
    a, b, c = rng.uniform(0.2, 1.0, 3) * size
    principal = mass / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return rotation @ principal @ rotation.T


def random_robot_text(seed: int, *, base: bool = True, payload: bool = True,
                      fixed: bool = True) -> str:
    """A robot file of 2–5 rows drawn from ``seed`` (see the module docstring)."""
    rng = np.random.default_rng(seed)
    convention = ("standard", "modified")[seed % 2]
    unit, scale = (("m", 1.0), ("mm", 1000.0))[(seed // 2) % 2]
    lines = [f'name = "random_{seed}"', f'convention = "{convention}"', 'angle_unit = "deg"',
             f'length_unit = "{unit}"']
    rows = int(rng.integers(2, 6))
    kinds = ["revolute", "prismatic", "revolute", "fixed", "revolute"][:rows]
    rng.shuffle(kinds)
    if kinds[0] == "fixed" or not fixed:
        kinds = ["revolute" if kind == "fixed" else kind for kind in kinds]
    for index, kind in enumerate(kinds):
        lines += ["[[joints]]", f'name = "j{index + 1}"', f'type = "{kind}"']
        if kind != "revolute":
            lines.append(f"theta = {rng.uniform(-90, 90):.3f}")
        if kind != "prismatic":
            lines.append(f"d = {rng.uniform(-0.3, 0.3) * scale:.4f}")
        lines += [f"a = {rng.uniform(0, 0.4) * scale:.4f}",
                  f"alpha = {rng.choice([-90, 0, 90, 37, -61])}"]
        mass = rng.uniform(0.5, 5)
        inertia = _box_inertia(rng, mass, 0.3) * scale**2
        com = rng.uniform(-0.1, 0.1, 3) * scale
        lines += [f"mass = {mass:.4f}", "com = [" + ", ".join(f"{c:.4f}" for c in com) + "]",
                  "inertia = { " + ", ".join(
                      f"{key} = {float(inertia[i, j])!r}"
                      for key, (i, j) in zip(("xx", "yy", "zz", "xy", "xz", "yz"),
                                             ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)),
                                             strict=True)) + " }"]
        if kind != "fixed":
            lines += [f"motor_inertia = {rng.uniform(1e-5, 3e-4):.6g}",
                      f"gear_ratio = {rng.choice([-1, 1]) * rng.uniform(5, 100):.4f}",
                      f"viscous_friction = {rng.uniform(0, 2e-3):.6g}",
                      f"coulomb_friction = [{rng.uniform(0, 0.3):.4f}, {-rng.uniform(0, 0.3):.4f}]"]
    if base:
        lines += ["[base]", "xyz = [" + ", ".join(f"{v * scale:.3f}" for v in rng.uniform(-1, 1, 3)) + "]",
                  "rpy = [" + ", ".join(f"{v:.2f}" for v in rng.uniform(-60, 60, 3)) + "]"]
    if payload:
        lines += ["[tool]", f"xyz = [0, 0, {0.05 * scale:.3f}]", "rpy = [0, 90, 0]",
                  "mass = 0.7", f"com = [0, {0.01 * scale:.3f}, {0.02 * scale:.3f}]",
                  f"inertia = {{ xx = {1e-3 * scale**2}, yy = {2e-3 * scale**2}, zz = {2.5e-3 * scale**2} }}"]
    lines += ["[dynamics]", f"gravity = [{rng.uniform(-2, 2):.3f}, {rng.uniform(-2, 2):.3f}, -9.81]"]
    return "\n".join(lines) + "\n"


def modules(text: str) -> tuple[Robot, ModuleType, ModuleType]:
    """The robot of ``text`` and its NumPy and CasADi modules, rendered once in memory."""
    robot = parse_robot(text.encode(), "random.toml")
    files = render_robot(robot, targets=["numpy", "casadi"]).files
    loaded = []
    for stem in ("kinematics_numpy", "kinematics_casadi"):
        module = ModuleType(stem)
        exec(compile(files[f"{robot.name}/{stem}.py"], stem, "exec"), module.__dict__)
        loaded.append(module)
    return robot, loaded[0], loaded[1]


def random_state(module, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, q̇, q̈ of moderate size in the file's units (prismatic ones scaled back from SI)."""
    scale = np.asarray(module.SI_SCALE)
    q, qd, qdd = (rng.uniform(-1, 1, module.DOF) / scale for _ in range(3))
    return q, qd, qdd


@pytest.fixture(scope="module", params=[  # seed 5 by default; the others with -m exhaustive
    seed if seed == 5 else pytest.param(seed, marks=pytest.mark.exhaustive) for seed in SEEDS])
def random_arm(request):
    return modules(random_robot_text(request.param))


def test_the_mass_matrix_is_the_derivative_of_tau_by_qdd(random_arm):
    robot, arm, _ = random_arm
    rng = np.random.default_rng(1)
    scale = np.asarray(arm.SI_SCALE)
    for _ in range(3):
        q, qd, qdd = random_state(arm, rng)
        mass = arm.mass_matrix(q)
        base = arm.inverse_dynamics(q, qd, qdd)
        columns = [(arm.inverse_dynamics(q, qd, qdd + np.eye(arm.DOF)[j] / scale[j]) - base)
                   for j in range(arm.DOF)]
        np.testing.assert_allclose(np.array(columns).T, mass, atol=1e-9 * np.abs(mass).max())
        np.testing.assert_allclose(mass, mass.T, atol=1e-12 * np.abs(mass).max())
        assert np.linalg.eigvalsh(mass).min() > 0


def test_coriolis_and_gravity_give_the_bias_torque(random_arm):
    robot, arm, _ = random_arm
    rng = np.random.default_rng(2)
    scale = np.asarray(arm.SI_SCALE)
    for _ in range(3):
        q, qd, _ = random_state(arm, rng)
        bias = arm.inverse_dynamics(q, qd, np.zeros(arm.DOF)) - arm.friction(qd)
        expected = arm.coriolis(q, qd) @ (scale * qd) + arm.gravity(q)
        np.testing.assert_allclose(bias, expected, atol=1e-9 * (1 + np.abs(bias).max()))


def test_mass_matrix_derivative_minus_twice_coriolis_is_skew(random_arm):
    robot, arm, _ = random_arm
    rng = np.random.default_rng(3)
    step = 1e-6
    for _ in range(3):
        q, qd, _ = random_state(arm, rng)
        mass_rate = (arm.mass_matrix(q + step * qd) - arm.mass_matrix(q - step * qd)) / (2 * step)
        skew = mass_rate - 2 * arm.coriolis(q, qd)
        np.testing.assert_allclose(skew, -skew.T, atol=1e-6 * (1 + np.abs(mass_rate).max()))


def test_forward_dynamics_inverts_inverse_dynamics(random_arm):
    robot, arm, _ = random_arm
    rng = np.random.default_rng(4)
    q, qd, qdd = (np.array([random_state(arm, rng)[k] for _ in range(50)]) for k in range(3))
    tau = arm.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(arm.forward_dynamics(q, qd, tau), qdd, rtol=1e-8, atol=1e-8 * np.abs(qdd).max())


def test_numpy_and_casadi_modules_agree(random_arm):
    robot, arm, arm_casadi = random_arm
    rng = np.random.default_rng(5)
    q, qd, qdd = random_state(arm, rng)
    tau = arm.inverse_dynamics(q, qd, qdd)
    pairs = [
        (tau, arm_casadi.inverse_dynamics(q, qd, qdd)),
        (arm.mass_matrix(q), arm_casadi.mass_matrix(q)),
        (arm.coriolis(q, qd), arm_casadi.coriolis(q, qd)),
        (arm.gravity(q), arm_casadi.gravity(q)),
        (arm.friction(qd), arm_casadi.friction(qd)),
        (arm.forward_dynamics(q, qd, tau), arm_casadi.forward_dynamics(q, qd, tau)),
        (arm.kinetic_energy(q, qd), arm_casadi.kinetic_energy(q, qd)),
        (arm.potential_energy(q), arm_casadi.potential_energy(q)),
    ]
    for numpy_value, casadi_value in pairs:
        casadi_array = np.asarray(casadi_value).reshape(np.shape(numpy_value))
        np.testing.assert_allclose(numpy_value, casadi_array, rtol=1e-12,
                                   atol=1e-12 * (1 + np.abs(numpy_value).max()))


def test_automatic_differentiation_of_the_energies_gives_mass_matrix_and_gravity(random_arm):
    robot, arm, arm_casadi = random_arm
    q_symbol, qd_symbol = casadi.SX.sym("q", arm.DOF), casadi.SX.sym("qd", arm.DOF)
    kinetic = arm_casadi.kinetic_energy(q_symbol, qd_symbol)
    hessian = casadi.Function("h", [q_symbol, qd_symbol], [casadi.hessian(kinetic, qd_symbol)[0]])
    potential = arm_casadi.potential_energy(q_symbol)
    slope = casadi.Function("s", [q_symbol], [casadi.gradient(potential, q_symbol)])
    rng = np.random.default_rng(6)
    scale = np.asarray(arm.SI_SCALE)
    for _ in range(3):
        q, qd, _ = random_state(arm, rng)
        mass = arm.mass_matrix(q)
        # T = ½ (s∘q̇)ᵀ M (s∘q̇) and V's slope along the file coordinate is s∘g.
        np.testing.assert_allclose(np.asarray(hessian(q, qd)), np.outer(scale, scale) * mass,
                                   atol=1e-10 * np.abs(mass).max())
        np.testing.assert_allclose(np.asarray(slope(q)).ravel(), scale * arm.gravity(q),
                                   atol=1e-10 * (1 + np.abs(arm.gravity(q)).max()))


def test_energy_is_conserved_in_free_motion(random_arm):
    """RK4 on q̈ = forward_dynamics(q, q̇, friction(q̇)) (the motors cancel friction, so the
    arm moves freely under gravity): T + V stays constant."""
    _, arm, _ = random_arm
    rng = np.random.default_rng(7)
    q, qd, _ = random_state(arm, rng)
    state = np.concatenate([q, 0.5 * qd])

    def rate(x: np.ndarray) -> np.ndarray:
        q, qd = x[:arm.DOF], x[arm.DOF:]
        return np.concatenate([qd, arm.forward_dynamics(q, qd, arm.friction(qd))])

    def energy(x: np.ndarray) -> float:
        return float(arm.kinetic_energy(x[:arm.DOF], x[arm.DOF:]) + arm.potential_energy(x[:arm.DOF]))

    start, step = energy(state), 2e-4
    for _ in range(2500):  # 0.5 s
        k1 = rate(state)
        k2 = rate(state + step / 2 * k1)
        k3 = rate(state + step / 2 * k2)
        k4 = rate(state + step * k3)
        state = state + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    moved = np.abs(state[:arm.DOF] - q).max()
    assert moved > 1e-3 * np.abs(1 / np.asarray(arm.SI_SCALE)).min()  # the arm really moved
    kinetic_scale = max(abs(start), float(arm.kinetic_energy(state[:arm.DOF], state[arm.DOF:])), 1.0)
    assert abs(energy(state) - start) < 1e-6 * kinetic_scale


def toolbox_model(robot) -> rtb.DHRobot:
    """The toolbox's DHRobot of a robot file in metres without base or payload."""
    links = []
    for joint in robot.joints:
        body, drive = joint.body, joint.drive
        common = dict(
            a=float(joint.a), alpha=float(joint.alpha), m=float(body.mass),
            r=[float(c) for c in body.com],
            I=np.array(body.inertia_matrix().tolist(), dtype=float),
            Jm=float(drive.motor_inertia), G=float(drive.gear_ratio),
            B=float(drive.viscous_friction), Tc=[float(c) for c in drive.coulomb_friction])
        kind = joint.type.value
        modified = robot.convention.value == "modified"
        if kind == "revolute":
            link = (rtb.RevoluteMDH if modified else rtb.RevoluteDH)(d=float(joint.d), offset=float(joint.offset), **common)
        else:
            link = (rtb.PrismaticMDH if modified else rtb.PrismaticDH)(theta=float(joint.theta), offset=float(joint.offset), **common)
        links.append(link)
    return rtb.DHRobot(links, gravity=[float(g) for g in robot.gravity])


@pytest.mark.parametrize("seed", [seed if seed == 1 else pytest.param(seed, marks=pytest.mark.exhaustive)
                                  for seed in (0, 1, 4, 5)])
def test_generated_dynamics_match_the_toolbox(seed):
    text = random_robot_text(seed, base=False, payload=False, fixed=False)
    text = text.replace('length_unit = "mm"', 'length_unit = "m"')  # the toolbox is SI
    robot, arm, _ = modules(text)
    toolbox = toolbox_model(robot)
    rng = np.random.default_rng(8)
    for _ in range(3):
        q, qd, qdd = random_state(arm, rng)
        tau = toolbox.rne(q, qd, qdd)
        scale = 1 + np.abs(tau).max()
        np.testing.assert_allclose(arm.inverse_dynamics(q, qd, qdd), tau, atol=1e-9 * scale)
        np.testing.assert_allclose(arm.mass_matrix(q), toolbox.inertia(q), atol=1e-9 * scale)
        np.testing.assert_allclose(arm.coriolis(q, qd), toolbox.coriolis(q, qd), atol=1e-9 * scale)
        np.testing.assert_allclose(arm.gravity(q), toolbox.gravload(q), atol=1e-9 * scale)
        np.testing.assert_allclose(arm.friction(qd), -toolbox.friction(qd), atol=1e-12 * scale)
        np.testing.assert_allclose(arm.forward_dynamics(q, qd, tau), toolbox.accel(q, qd, tau),
                                   atol=1e-7 * (1 + np.abs(qdd).max()))


def test_planar_2r_mass_matrix_and_gravity_are_the_textbooks():
    """Spong, Hutchinson & Vidyasagar (2006), ch. 7, two-link planar arm, at other parameter
    values than the file's: M and g in closed form, gravity along −y0."""
    robot = load_robot("planar_2r")
    arm = import_generated(robot, "numpy")
    values = {"a1": 1.2, "a2": 0.9, "m1": 2.0, "m2": 1.5, "lc1": 0.4, "lc2": 0.3, "I1": 0.2, "I2": 0.1}
    params = [values[name] for name in arm.PARAMETER_NAMES]
    a1, m1, m2, lc1, lc2, i1, i2 = (values[k] for k in ("a1", "m1", "m2", "lc1", "lc2", "I1", "I2"))
    for q in np.random.default_rng(9).uniform(-np.pi, np.pi, (5, 2)):
        c2 = np.cos(q[1])
        m11 = m1 * lc1**2 + m2 * (a1**2 + lc2**2 + 2 * a1 * lc2 * c2) + i1 + i2
        m12 = m2 * (lc2**2 + a1 * lc2 * c2) + i2
        m22 = m2 * lc2**2 + i2
        np.testing.assert_allclose(arm.mass_matrix_parametric(q, params), [[m11, m12], [m12, m22]], rtol=1e-12)
        g1 = (m1 * lc1 + m2 * a1) * 9.81 * np.cos(q[0]) + m2 * lc2 * 9.81 * np.cos(q[0] + q[1])
        g2 = m2 * lc2 * 9.81 * np.cos(q[0] + q[1])
        np.testing.assert_allclose(arm.gravity_parametric(q, params), [g1, g2], rtol=1e-12)


def test_hsr_prismatic_joint_carries_the_weight_beyond_it_in_newtons():
    """The HSR's d1 (mm) slides along z2, which points down: it holds the shaft and the
    flange (the file's masses beyond it) against gravity with −m g newtons, at any q."""
    robot = load_robot("denso_hsr")
    arm = import_generated(robot, "numpy")
    carried = sum(float(joint.body.mass) for joint in robot.joints[2:])
    assert arm.SI_SCALE == (1.0, 1.0, 0.001, 1.0)
    for q in np.random.default_rng(10).uniform(-1, 1, (5, 4)) * [3, 3, 100, 3]:
        np.testing.assert_allclose(arm.gravity(q), [0, 0, -carried * 9.81, 0], atol=1e-12)
        # 1 m/s² along d1 is 1000 mm/s² in the file's units: it takes the carried mass in N.
        qdd = np.array([0, 0, 1000.0, 0])
        step = arm.inverse_dynamics(q, np.zeros(4), qdd) - arm.inverse_dynamics(q, np.zeros(4), np.zeros(4))
        assert step[2] == pytest.approx(carried, rel=1e-12)
        assert arm.mass_matrix(q)[2, 2] == pytest.approx(carried, rel=1e-12)


def test_coriolis_from_the_recursion_is_the_christoffel_one(random_arm, monkeypatch):
    """Long chains take C column by column from the recursion (derive/symbolic/coriolis.py):
    forced on a short arm (with a base, a payload, fixed and prismatic rows), the same C as
    the Christoffel symbols of M give."""
    import derive.symbolic.dynamics as dynamics

    robot, arm, _ = random_arm
    monkeypatch.setattr(dynamics, "CORIOLIS_RECURSION_MIN_DOF", 1)
    files = render_robot(robot, targets=["numpy"]).files
    recursive = ModuleType("recursive_coriolis")
    exec(compile(files[f"{robot.name}/kinematics_numpy.py"], "recursive", "exec"),
         recursive.__dict__)
    rng = np.random.default_rng(4)
    for _ in range(3):
        q, qd, _ = random_state(arm, rng)
        expected = arm.coriolis(q, qd)
        np.testing.assert_allclose(recursive.coriolis(q, qd), expected,
                                   rtol=1e-12, atol=1e-12 * (1 + np.abs(expected).max()))
