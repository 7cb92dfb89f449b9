"""A physically consistent π that reproduces estimated base parameters (``derive identify``).

Per body, the 10 standard parameters ``[m, hx, hy, hz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`` (SI,
inertia about the body frame's origin, h = m·c) are those of a real mass distribution exactly
when the 4×4 pseudo-inertia

    J = [[Σ, h], [hᵀ, m]],   Σ = ½ tr(I) 1 − I   (the second moments ∫ x xᵀ dm)

is positive definite (Wensing, Kim & Slotine 2017): m > 0, and the inertia about the centre
of mass positive with the triangle inequality.

The objective is

    ‖R (K π − β̂)‖² + λ [Σ_k D(J_k, J0_k) + Σ_j ((x_j − x0_j) / s_j)²]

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
are small, the value that would make 1 % of the joint's RMS torque; their signs (Ia, fv,
fcp ≥ 0, fcn ≤ 0) are kept by a logarithmic barrier.

How it is solved: π is linear in the entries of the J_k, so in those variables the objective
is a quadratic plus linear terms plus −log det J_k: convex, and the −log det J_k are
self-concordant barriers of the PD cone. A path-following interior-point method (Boyd &
Vandenberghe, ch. 11) adds s·Φ, Φ = −Σ log det J_k − Σ log(±drive), with s falling from the
objective's scale to ``BARRIER_FINAL``; its damped Newton steps, shortened until every J_k has
a Cholesky factor, stay physical, and the path keeps them off the cone's boundary where the
data pull the bodies towards it. An earlier IPOPT search over the log-Cholesky parameters of Rucker & Wensing
(2022) needed the same 10 variables per body but is not convex in them: on 10,000 samples
(a χ² of 3·10⁸ at the file's π) it crawled along a curved valley past 3,000 iterations,
where these Newton steps take a few dozen. An SDP solver (cvxpy, Wensing et al.) would need a
new dependency and could not take the entropic prior as it stands.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from derive.studies.opti_setup import OptimizationError

BODY_SIZE = 10
DRIVE_SIZE = 4
DRIVE_SIGNS = (1.0, 1.0, 1.0, -1.0)  # Ia, fv, fcp ≥ 0; fcn ≤ 0
REGULARISATION = 1e-3
INERTIA_ENTRIES = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))  # Ixx Ixy Iyy Ixz Iyz Izz
PSEUDO_ENTRIES = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2), (0, 3), (1, 3), (2, 3), (3, 3))
INTERIOR_SHARE = 1e-3     # a drive parameter on its bound starts this share of its scale inside
BARRIER_FALL, BARRIER_FINAL = 10.0, 1e-9  # the path-following barrier's weight (χ² units)
NEWTON_TOLERANCE = 1e-12  # half the squared Newton decrement, relative to the objective
MAX_NEWTON_STEPS = 200    # per barrier weight


@dataclass(frozen=True)
class ConsistentParameters:
    """The result of :func:`consistent_parameters`.

    Attributes:
        pi: (P,) SI, the full parameter vector (bodies including their ``attached`` parts).
        chi2_increase: ‖R (K π − β̂)‖², the weighted residual's increase over β̂'s.
        prior: the prior's value at π (dimensionless).
        iterations: Newton steps taken.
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


def _unit_pseudo_inertias() -> np.ndarray:
    """(10, 4, 4) the symmetric unit matrices E_a of the free entries of J (PSEUDO_ENTRIES)."""
    units = np.zeros((len(PSEUDO_ENTRIES), 4, 4))
    for a, (row, column) in enumerate(PSEUDO_ENTRIES):
        units[a, row, column] = units[a, column, row] = 1.0
    return units


UNIT_PSEUDO_INERTIAS = _unit_pseudo_inertias()


def _body_map() -> np.ndarray:
    """(10, 10) B with the 10 standard parameters = B · (the free entries of J)."""
    return np.column_stack([body_parameters(unit) for unit in UNIT_PSEUDO_INERTIAS])


def _free_entries(pseudo: np.ndarray) -> np.ndarray:
    return np.array([pseudo[row, column] for row, column in PSEUDO_ENTRIES])


def _log_det(pseudo: np.ndarray) -> float | None:
    """log det J, or None where J is not positive definite."""
    try:
        factor = np.linalg.cholesky(pseudo)
    except np.linalg.LinAlgError:
        return None
    return 2.0 * float(np.sum(np.log(np.diag(factor))))


@dataclass(frozen=True)
class _Problem:
    """The objective of :func:`consistent_parameters` in x = (free entries of J_1…J_n, drives),
    plus s·Φ(x), Φ = −Σ log det J_k − Σ log(±drive), the path-following barrier of weight s."""

    misfit_map: np.ndarray      # (b, 14n) G: R K π(x) − R β̂ = G x − h
    misfit_offset: np.ndarray   # (b,) h
    misfit_gram: np.ndarray     # (14n, 14n) Gᵀ G
    targets: np.ndarray         # (n, 4, 4) J0_k
    target_inverses: np.ndarray
    target_log_dets: np.ndarray  # (n,) log det J0_k
    drives_nominal: np.ndarray  # (4n,)
    drive_scales: np.ndarray    # (4n,)
    drive_signs: np.ndarray     # (4n,) +1 for ≥ 0, −1 for ≤ 0
    prior_weight: float

    @property
    def barrier_parameter(self) -> int:
        """ν of Φ: 4 per log det of a 4×4 J, 1 per drive bound."""
        return 4 * len(self.targets) + len(self.drive_signs)

    def pseudo_inertias(self, x: np.ndarray) -> np.ndarray:
        count = len(self.targets)
        return np.einsum("ka,aij->kij", x[:BODY_SIZE * count].reshape(count, BODY_SIZE),
                         UNIT_PSEUDO_INERTIAS)

    def terms(self, x: np.ndarray, barrier: float) -> tuple[float, float, float] | None:
        """(χ², prior, χ² + λ·prior + s·Φ), None outside the domain."""
        count = len(self.targets)
        drives = x[BODY_SIZE * count:]
        slack = self.drive_signs * drives
        if np.any(slack <= 0):
            return None
        prior = float(np.sum(((drives - self.drives_nominal) / self.drive_scales) ** 2))
        log_dets = 0.0
        for pseudo, target_log_det, inverse in zip(self.pseudo_inertias(x), self.target_log_dets,
                                                   self.target_inverses, strict=True):
            log_det = _log_det(pseudo)
            if log_det is None:
                return None
            prior += float(np.sum(inverse * pseudo)) - log_det + target_log_det - 4.0
            log_dets += log_det
        chi2 = float(np.sum((self.misfit_map @ x - self.misfit_offset) ** 2))
        barrier_value = -log_dets - float(np.sum(np.log(slack)))
        return chi2, prior, chi2 + self.prior_weight * prior + barrier * barrier_value

    def newton_step(self, x: np.ndarray, barrier: float) -> tuple[np.ndarray, float]:
        """The Newton direction of the total at x and the squared Newton decrement."""
        count = len(self.targets)
        drives = x[BODY_SIZE * count:]
        units = UNIT_PSEUDO_INERTIAS
        log_det_weight = self.prior_weight + barrier
        gradient = 2.0 * self.misfit_map.T @ (self.misfit_map @ x - self.misfit_offset)
        hessian = 2.0 * self.misfit_gram
        for k, (pseudo, inverse) in enumerate(zip(self.pseudo_inertias(x), self.target_inverses,
                                                  strict=True)):
            block = slice(BODY_SIZE * k, BODY_SIZE * (k + 1))
            pseudo_inverse = np.linalg.inv(pseudo)
            gradient[block] += np.einsum("aij,ij->a", units, self.prior_weight * inverse
                                         - log_det_weight * pseudo_inverse)
            turned = np.einsum("ij,ajk->aik", pseudo_inverse, units)  # J⁻¹ E_a
            hessian[block, block] += log_det_weight * np.einsum("aij,bji->ab", turned, turned)
        tail = slice(BODY_SIZE * count, None)
        gradient[tail] += (2.0 * self.prior_weight * (drives - self.drives_nominal) / self.drive_scales**2
                           - barrier / drives)
        hessian[tail, tail] += np.diag(2.0 * self.prior_weight / self.drive_scales**2
                                       + barrier / drives**2)
        direction = -np.linalg.solve(hessian, gradient)
        return direction, float(-gradient @ direction)


def _minimise(problem: _Problem, x: np.ndarray) -> tuple[np.ndarray, int]:
    """Path following: damped Newton steps (shortened until x stays in the domain) on
    χ² + λ·prior + s·Φ, s starting at the objective's value over ν and falling by BARRIER_FALL
    to BARRIER_FINAL; (x, Newton steps taken)."""
    steps = 0
    barrier = max(problem.terms(x, 0.0)[2] / problem.barrier_parameter, BARRIER_FINAL)
    while True:
        for _ in range(MAX_NEWTON_STEPS):
            direction, decrement = problem.newton_step(x, barrier)
            current = problem.terms(x, barrier)[2]
            if decrement / 2.0 <= NEWTON_TOLERANCE * max(1.0, abs(current)):
                break
            length = 1.0
            while True:
                trial = problem.terms(x + length * direction, barrier)
                if trial is not None and trial[2] <= current - 0.25 * length * decrement:
                    break
                length *= 0.5
                if length < 1e-14:
                    raise OptimizationError("the physically consistent fit stalled (no Newton "
                                            "step decreases the objective inside the PD cone)")
            x = x + length * direction
            steps += 1
        else:
            raise OptimizationError(f"the physically consistent fit did not converge in "
                                    f"{MAX_NEWTON_STEPS} Newton steps")
        if barrier <= BARRIER_FINAL:
            return x, steps
        barrier = max(barrier / BARRIER_FALL, BARRIER_FINAL)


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
        OptimizationError: the Newton iteration did not converge.
    """
    count = len(attached)
    reference = reference_mass * np.diag([reference_length**2] * 3 + [1.0])
    targets = np.array([pseudo_inertia(nominal[BODY_SIZE * k:BODY_SIZE * (k + 1)] - attached[k])
                        + REGULARISATION * reference for k in range(count)])
    to_pi = np.zeros((len(nominal), (BODY_SIZE + DRIVE_SIZE) * count))
    body_map = _body_map()
    for k in range(count):
        to_pi[BODY_SIZE * k:BODY_SIZE * (k + 1), BODY_SIZE * k:BODY_SIZE * (k + 1)] = body_map
    to_pi[BODY_SIZE * count:, BODY_SIZE * count:] = np.eye(DRIVE_SIZE * count)
    offset = np.concatenate([attached.ravel(), np.zeros(DRIVE_SIZE * count)])  # π = A x + offset
    drives_nominal = nominal[BODY_SIZE * count:]
    signs = np.tile(DRIVE_SIGNS, count)
    misfit_map = information_factor @ base_map @ to_pi
    problem = _Problem(
        misfit_map=misfit_map,
        misfit_offset=information_factor @ (estimate - base_map @ offset),
        misfit_gram=misfit_map.T @ misfit_map,
        targets=targets, target_inverses=np.linalg.inv(targets),
        target_log_dets=np.array([_log_det(target) for target in targets]),
        drives_nominal=drives_nominal, drive_scales=drive_scales, drive_signs=signs,
        prior_weight=prior_weight)
    interior = signs * np.maximum(signs * drives_nominal, INTERIOR_SHARE * drive_scales)
    start = np.concatenate([*(_free_entries(target) for target in targets), interior])
    x, steps = _minimise(problem, start)
    chi2, prior, _ = problem.terms(x, 0.0)
    return ConsistentParameters(pi=to_pi @ x + offset, chi2_increase=chi2, prior=prior,
                                iterations=steps)
