"""A physically consistent π that reproduces estimated base parameters (``derive identify``).

Per body, the 10 standard parameters ``[m, hx, hy, hz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`` (SI,
inertia about the body frame's origin, h = m·c) are those of a real mass distribution exactly
when the 4×4 pseudo-inertia

    J = [[Σ, h], [hᵀ, m]],   Σ = ½ tr(I) 1 − I   (the second moments ∫ x xᵀ dm)

is positive definite (Wensing, Kim & Slotine 2017): m > 0, and the inertia about the centre
of mass positive with the triangle inequality. The search runs over the log-Cholesky
parameters θ = (α, d1, d2, d3, s12, s23, s13, t1, t2, t3) of Rucker & Wensing (2022),

    J = U Uᵀ,   U = e^α [[e^d1, s12, s13, t1], [0, e^d2, s23, t2], [0, 0, e^d3, t3], [0, 0, 0, 1]],

which map all of R¹⁰ one-to-one onto the positive definite J: every iterate is physical, no
constraint is needed for it, and log det J = 2(4α + d1 + d2 + d3) is linear. The drives'
parameters are plain bounded variables: Ia ≥ 0, fv ≥ 0, fcp ≥ 0, fcn ≤ 0.

Why this and not an SDP (cvxpy, Wensing et al.): it needs no new dependency (IPOPT comes with
CasADi), handles the non-quadratic prior below, and is what Rucker & Wensing show converges
reliably; the problem is smooth and small (14 variables per joint).

The objective (IPOPT, exact Hessians from CasADi) is

    ‖R (K π(θ) − β̂)‖² + λ [Σ_k D(J_k, J0_k) + Σ_j ((x_j − x0_j) / s_j)²]

with R the triangular factor of the weighted base regressor (so the first term is the
increase of the weighted torque residual, in units of the noise: a χ²), β̂ the weighted
least-squares estimate, and a small prior (λ = ``prior_weight``, default 1: worth one unit of
χ²) that decides only what the data cannot: the directions of π that K does not see (the
split of ZZ1R into a body's moments, an unexcited link). A least-squares fit rather than the
equality K π = β̂ because a noisy β̂ need not be physical at all. The body prior is the
entropic divergence D(J, J0) = tr(J0⁻¹ J) − log det(J0⁻¹ J) − 4 of Lee & Park (2018): the
Bregman divergence of the PD cone's barrier, independent of units and of the body frame, zero
only at J0. J0 is the file's body, regularised by ``REGULARISATION`` × a reference body
(``m_ref diag(ℓ², ℓ², ℓ², 1)``) so that it is positive definite also where the file gives a
massless or flat body. The drives' prior scales s_j are the file's values or, where those
are small, the value that would make 1 % of the joint's RMS torque.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from derive.studies.opti_setup import IPOPT_QUIET, OptimizationError

BODY_SIZE = 10
DRIVE_SIZE = 4
REGULARISATION = 1e-3
INERTIA_ENTRIES = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))  # Ixx Ixy Iyy Ixz Iyz Izz


@dataclass(frozen=True)
class ConsistentParameters:
    """The result of :func:`consistent_parameters`.

    Attributes:
        pi: (P,) SI, the full parameter vector (bodies including their ``attached`` parts).
        chi2_increase: ‖R (K π − β̂)‖², the weighted residual's increase over β̂'s.
        prior: the prior's value at π (dimensionless).
        iterations: IPOPT's iteration count.
    """

    pi: np.ndarray
    chi2_increase: float
    prior: float
    iterations: int


def pseudo_inertia(body: np.ndarray) -> np.ndarray:
    """(4, 4) J of 10 standard parameters (SI, inertia about the frame origin)."""
    mass, h, inertia = body[0], body[1:4], inertia_matrix(body)
    sigma = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    return np.block([[sigma, h[:, None]], [h[None, :], np.array([[mass]])]])


def inertia_matrix(body: np.ndarray) -> np.ndarray:
    """(3, 3) inertia tensor about the frame origin from 10 standard parameters."""
    matrix = np.zeros((3, 3))
    for value, (row, column) in zip(body[4:10], INERTIA_ENTRIES, strict=True):
        matrix[row, column] = matrix[column, row] = value
    return matrix


def body_parameters(pseudo: np.ndarray) -> np.ndarray:
    """The 10 standard parameters of a (4, 4) pseudo-inertia (inverse of :func:`pseudo_inertia`)."""
    sigma = pseudo[:3, :3]
    inertia = np.trace(sigma) * np.eye(3) - sigma
    return np.array([pseudo[3, 3], *pseudo[:3, 3], *(inertia[r, c] for r, c in INERTIA_ENTRIES)])


def log_cholesky(pseudo: np.ndarray) -> np.ndarray:
    """θ (10,) with J = U(θ) U(θ)ᵀ for a positive definite (4, 4) J (see the module docstring)."""
    flip = np.eye(4)[::-1]
    upper = flip @ np.linalg.cholesky(flip @ pseudo @ flip) @ flip  # J = U Uᵀ, U upper
    scale = upper[3, 3]
    u = upper / scale
    return np.array([np.log(scale), np.log(u[0, 0]), np.log(u[1, 1]), np.log(u[2, 2]),
                     u[0, 1], u[1, 2], u[0, 2], u[0, 3], u[1, 3], u[2, 3]])


def _casadi_pseudo_inertia(casadi, theta):
    alpha, d1, d2, d3, s12, s23, s13, t1, t2, t3 = (theta[i] for i in range(10))
    zero = casadi.SX(0)
    upper = casadi.exp(alpha) * casadi.vertcat(
        casadi.horzcat(casadi.exp(d1), s12, s13, t1),
        casadi.horzcat(zero, casadi.exp(d2), s23, t2),
        casadi.horzcat(zero, zero, casadi.exp(d3), t3),
        casadi.horzcat(zero, zero, zero, 1))
    return upper @ upper.T


def _casadi_body(casadi, pseudo):
    sigma = pseudo[:3, :3]
    inertia = casadi.trace(sigma) * casadi.SX.eye(3) - sigma
    return casadi.vertcat(pseudo[3, 3], pseudo[:3, 3],
                          *(inertia[r, c] for r, c in INERTIA_ENTRIES))


def consistent_parameters(
    *,
    base_map: np.ndarray,
    estimate: np.ndarray,
    information_factor: np.ndarray,
    nominal: np.ndarray,
    attached: np.ndarray,
    drive_scales: np.ndarray,
    reference_mass: float,
    reference_length: float,
    prior_weight: float = 1.0,
) -> ConsistentParameters:
    """The physically consistent π nearest the data and then the file (module docstring).

    Args:
        base_map: (b, P) K, β = K π.
        estimate: (b,) β̂.
        information_factor: (b, b) R with Rᵀ R the information matrix of β̂ (WᵀΣ⁻¹W).
        nominal: (P,) the file's π (n bodies × 10, then n drives × 4; SI).
        attached: (n, 10) the part of each body that is known and kept (fixed rows' bodies
            and the payload, in the body's frame): body k = attached[k] + own(θ_k), and
            only own(θ_k) is searched (so it is physical, and so is the sum).
        drive_scales: (4n,) positive prior scales of the drive parameters.
        reference_mass, reference_length: kg and m of the regularising reference body.
        prior_weight: λ.

    Raises:
        OptimizationError: IPOPT did not converge.
    """
    import casadi

    count = len(attached)
    drives_nominal = nominal[BODY_SIZE * count:]
    reference = reference_mass * np.diag([reference_length**2] * 3 + [1.0])
    theta = casadi.SX.sym("theta", BODY_SIZE, count)
    drives = casadi.SX.sym("drives", DRIVE_SIZE * count)
    bodies, prior, start = [], casadi.SX(0), []
    for k in range(count):
        own_nominal = nominal[BODY_SIZE * k:BODY_SIZE * (k + 1)] - attached[k]
        target = pseudo_inertia(own_nominal) + REGULARISATION * reference
        target_inverse = np.linalg.inv(target)
        start.append(log_cholesky(target))
        pseudo = _casadi_pseudo_inertia(casadi, theta[:, k])
        log_det = 2 * (4 * theta[0, k] + theta[1, k] + theta[2, k] + theta[3, k])
        prior += (casadi.trace(casadi.DM(target_inverse) @ pseudo) - log_det
                  + np.log(np.linalg.det(target)) - 4)
        bodies.append(_casadi_body(casadi, pseudo) + casadi.DM(attached[k]))
    prior += casadi.sumsqr((drives - casadi.DM(drives_nominal)) / casadi.DM(drive_scales))
    pi = casadi.vertcat(*bodies, drives)
    misfit = casadi.DM(information_factor) @ (casadi.DM(base_map) @ pi - casadi.DM(estimate))
    chi2 = casadi.sumsqr(misfit)
    variables = casadi.vertcat(casadi.vec(theta), drives)
    solver = casadi.nlpsol("consistent", "ipopt", {"x": variables, "f": chi2 + prior_weight * prior},
                           {**IPOPT_QUIET, "ipopt.max_iter": 3000, "ipopt.tol": 1e-10,
                            "ipopt.bound_relax_factor": 0.0})
    lower = np.tile([0.0, 0.0, 0.0, -np.inf], count)  # Ia, fv, fcp ≥ 0; fcn ≤ 0
    upper = np.tile([np.inf, np.inf, np.inf, 0.0], count)
    drive_start = np.clip(drives_nominal, lower, upper)
    result = solver(x0=np.concatenate([np.concatenate(start), drive_start]),
                    lbx=np.concatenate([np.full(BODY_SIZE * count, -np.inf), lower]),
                    ubx=np.concatenate([np.full(BODY_SIZE * count, np.inf), upper]))
    stats = solver.stats()
    if not stats["success"]:
        raise OptimizationError(f"the physically consistent fit did not converge "
                                f"(IPOPT: {stats['return_status']})")
    evaluate = casadi.Function("evaluate", [variables], [pi, chi2, prior])
    pi_value, chi2_value, prior_value = evaluate(result["x"])
    return ConsistentParameters(pi=np.asarray(pi_value, dtype=float).ravel(),
                                chi2_increase=float(chi2_value), prior=float(prior_value),
                                iterations=int(stats["iter_count"]))
