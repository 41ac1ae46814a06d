"""Identification of friction and inertial parameters from a recording (thesis Eq. 3.17).

Both methods fit the torque model along the recorded motion::

    tau_sim(t, p) = ID(q(t), qd(t), qdd(t); inertial part of p) + tau_f(qd(t); phi)   (3.16, 3.18)

where ID is Drake's rigid-body inverse dynamics evaluated through its exact linear form
Y pi + tau_fixed (:mod:`.regressor`; equal to ``CalcInverseDynamics`` to rounding, tested), and
qdd is estimated from the recorded qd (:func:`~.data.estimate_acceleration`).

(a) :func:`identify_de`, the thesis's stochastic search: scipy's ``differential_evolution``
    (seeded, no gradient polish) minimises Eq. 3.17, E(p) = sum_t ||tau_sim(t, p) - tau(t)||,
    over a physical parameter vector p: phi_1..3 per joint (bounds :data:`DE_FRICTION_BOUNDS`),
    a payload on the hand (mass, position; :data:`DE_PAYLOAD_BOUNDS`) and a mass scale of every
    identified body (:data:`DE_SCALE_BOUNDS`), i.e. the family the hidden changes come from.
(b) :func:`identify_regressor`, beyond the thesis: the base inertial parameters beta of the
    linear regressor and phi_1 (Eq. 3.18 is linear in phi_1) by linear least squares, nested
    inside scipy's bounded ``least_squares`` over the nonlinear phi_2, phi_3 of every joint
    (variable projection, Golub and Pereyra 1973): each outer residual is the least-squares
    residual of the linear part at those phi_2, phi_3. It minimises the squared form of Eq. 3.17
    (the maximum-likelihood fit under Gaussian torque noise).

Identifiability (what the tests check and what they do not): only the base parameters beta
are identifiable (the standard parameters pi are not); phi_1 and phi_2 separate only where the
excitation's speed saturates the sigmoid (phi_2 |qd| >> 2): with phi_2 = 1.7 s/rad (Table 3.4,
joint 7) over |qd| <= 1 rad/s the sigmoid is nearly linear, and only the viscous slope
phi_1 phi_2 / 4 is identified.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ._kernels import population_eq_3_17
from .data import Recording, estimate_acceleration
from .excitation import apply_inertial_changes
from .friction import TABLE_3_4_OLD, FrictionParameters, sigmoid_friction_basis
from .regressor import BaseParameters, InverseDynamicsModel, base_parameters

#: (lower, upper) of phi_1 [N m], phi_2 [s/rad], phi_3 [rad/s] for both methods
DE_FRICTION_BOUNDS = ((0.0, 5.0), (1.0, 40.0), (-0.1, 0.1))
#: payload mass [kg] and position in the hand frame [m]
DE_PAYLOAD_BOUNDS = ((0.0, 2.0), (-0.1, 0.1), (-0.1, 0.1), (0.0, 0.2))
#: per-body mass scale (m, h, I scaled together)
DE_SCALE_BOUNDS = (0.7, 1.3)


@dataclass(frozen=True)
class IdentificationData:
    """A recording prepared for identification (N samples, n joints, P parameters).

    Attributes:
        qd: (N, n) [rad/s]; tau: (N, n) [N m] measured.
        Y: (N, n, P) regressor at the measured q, qd and estimated qdd; tau_fixed: (N, n).
        base: the base-parameter reduction of the model.
        pi0: (P,) the nominal (model) standard parameters.
        build_seconds: [s] wall time of the acceleration estimate and the regressor build.
    """

    qd: np.ndarray
    tau: np.ndarray
    Y: np.ndarray
    tau_fixed: np.ndarray
    base: BaseParameters
    pi0: np.ndarray
    build_seconds: float

    @property
    def num_joints(self) -> int:
        """n."""
        return self.qd.shape[1]


def model_base(model: InverseDynamicsModel, lower, upper, num: int = 150,
               seed: int = 0) -> BaseParameters:
    """The base-parameter reduction of ``model`` from ``num`` random states in the limits."""
    q, qd, qdd = model.random_states(num, np.random.default_rng(seed), np.asarray(lower),
                                     np.asarray(upper))
    Y, _ = model.regressor(q, qd, qdd)
    return base_parameters(Y)


def prepare(model: InverseDynamicsModel, rec: Recording, base: BaseParameters,
            accel_window_s: float = 0.1) -> IdentificationData:
    """Estimates qdd and builds the regressor of ``rec`` (timed: ``build_seconds``)."""
    start = time.perf_counter()
    qdd = estimate_acceleration(rec, accel_window_s)
    Y, tau_fixed = model.regressor(rec.q, rec.qd, qdd)
    return IdentificationData(rec.qd, rec.tau, Y, tau_fixed, base, model.pi0.copy(),
                              time.perf_counter() - start)


@dataclass(frozen=True)
class IdentificationResult:
    """An identified model.

    Attributes:
        method: "de" or "regressor".
        beta: (r,) base inertial parameters; pi: (P,) standard ones (DE only, else None).
        friction: identified Eq. 3.18 parameters.
        tau_pred: (N, n) [N m] model torques on the data; torque_rmse [N m] vs measured.
        seconds: wall time of the optimisation (the regressor build excluded, see
            ``IdentificationData.build_seconds``); evaluations: objective evaluations.
    """

    method: str
    beta: np.ndarray
    pi: np.ndarray | None
    friction: FrictionParameters
    tau_pred: np.ndarray
    torque_rmse: float
    seconds: float
    evaluations: int


def eq_3_17(tau_sim: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Eq. 3.17: sum over samples of the Euclidean torque error norm; tau_sim (N, n[, k])."""
    if tau_sim.ndim == 3:
        return np.linalg.norm(tau_sim - tau[:, :, None], axis=1).sum(0)
    return float(np.linalg.norm(tau_sim - tau, axis=1).sum())


# --------------------------------------------------------------------------- (a) DE
def _de_layout(n: int, num_bodies: int) -> tuple[list[tuple[float, float]], slice, slice]:
    bounds = [b for b in DE_FRICTION_BOUNDS for _ in range(n)]
    payload = slice(len(bounds), len(bounds) + 4)
    bounds += list(DE_PAYLOAD_BOUNDS)
    scales = slice(len(bounds), len(bounds) + num_bodies)
    bounds += [DE_SCALE_BOUNDS] * num_bodies
    return bounds, payload, scales


def _de_pi(pi0: np.ndarray, p: np.ndarray, payload: slice, scales: slice) -> np.ndarray:
    s = p[scales]
    m, *pos = p[payload]
    return apply_inertial_changes(pi0, dict(enumerate(s)), m, pos)


def _de_torque_basis(data: IdentificationData) -> tuple[np.ndarray, np.ndarray]:
    """(per-body nominal torques (N n, B), the last body's regressor (N n, 10)).

    pi(p) is linear in the body scales s_b and in the payload's (m, m p, m [p]x^T[p]x), so
    Y pi(p) = T s + Y_last payload_pi: the population is evaluated with 18 columns, not P.
    """
    N, n, P = data.Y.shape
    B = P // 10
    Yb = data.Y.reshape(N * n, B, 10)
    T = np.einsum("rbk,bk->rb", Yb, data.pi0.reshape(B, 10))
    return T, Yb[:, -1, :]


def _payload_pi(P: np.ndarray, payload: slice) -> np.ndarray:
    """The payload's 10 standard parameters for every member (10, k)."""
    m, px, py, pz = P[payload]
    return np.stack([m, m * px, m * py, m * pz, m * (py**2 + pz**2), m * (px**2 + pz**2),
                     m * (px**2 + py**2), -m * px * py, -m * px * pz, -m * py * pz])


def identify_de(data: IdentificationData, *, seed: int = 0, maxiter: int = 300,
                popsize: int = 12, tol: float = 1e-7,
                callback: Callable | None = None) -> IdentificationResult:
    """(a) Differential evolution on Eq. 3.17 (module docstring); seeded, reproducible."""
    from scipy.optimize import differential_evolution

    n = data.num_joints
    num_bodies = data.pi0.size // 10
    bounds, payload, scales = _de_layout(n, num_bodies)
    T, Y_last = _de_torque_basis(data)
    T_T, Y_last_T = np.ascontiguousarray(T.T), np.ascontiguousarray(Y_last.T)
    tau_fixed = data.tau_fixed.reshape(1, -1)
    count = [0]

    def objective(P: np.ndarray) -> np.ndarray:  # P (D, k): the population, vectorised
        P = P[:, None] if P.ndim == 1 else P
        count[0] += P.shape[1]
        tau_id_T = P[scales].T @ T_T + _payload_pi(P, payload).T @ Y_last_T
        tau_id_T += tau_fixed
        out = population_eq_3_17(tau_id_T.T, data.qd, P[:3 * n].reshape(3, n, -1), data.tau)
        return out if out.size > 1 else out[0]

    start = time.perf_counter()
    res = differential_evolution(objective, bounds, seed=seed, maxiter=maxiter,
                                 popsize=popsize, tol=tol, polish=False, vectorized=True,
                                 updating="deferred", init="sobol", callback=callback)
    seconds = time.perf_counter() - start
    pi = _de_pi(data.pi0, res.x, payload, scales)
    friction = FrictionParameters(res.x[:3 * n].reshape(3, n))
    tau_pred = (data.Y @ pi + data.tau_fixed + friction.torque(data.qd))
    return IdentificationResult("de", data.base.beta(pi), pi, friction, tau_pred,
                                _rmse(tau_pred, data.tau), seconds, count[0])


# --------------------------------------------------------------------- (b) regressor
def _linear_part(data: IdentificationData, Yb: np.ndarray, phi2: np.ndarray,
                 phi3: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A, b, coefficients of the linear LS [beta, phi_1] at given phi_2, phi_3."""
    N, n = data.qd.shape
    F = np.zeros((N, n, n))
    idx = np.arange(n)
    F[:, idx, idx] = sigmoid_friction_basis(data.qd, phi2, phi3)
    A = np.concatenate([Yb, F], axis=2).reshape(N * n, -1)
    b = (data.tau - data.tau_fixed).reshape(-1)
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    coef, *_ = np.linalg.lstsq(A / scale, b, rcond=None)
    return A, b, coef / scale


def identify_regressor(data: IdentificationData, *,
                       phi_init: np.ndarray | None = None,
                       max_nfev: int = 100) -> IdentificationResult:
    """(b) Base-parameter least squares with variable projection over phi_2, phi_3."""
    from scipy.optimize import least_squares

    n = data.num_joints
    init = TABLE_3_4_OLD[:, :n] if phi_init is None else np.asarray(phi_init)
    Yb = data.base.reduce(data.Y)
    (lo2, hi2), (lo3, hi3) = DE_FRICTION_BOUNDS[1], DE_FRICTION_BOUNDS[2]
    x0 = np.clip(np.concatenate([init[1], init[2]]), np.r_[[lo2] * n, [lo3] * n],
                 np.r_[[hi2] * n, [hi3] * n])

    def residual(x: np.ndarray) -> np.ndarray:
        A, b, coef = _linear_part(data, Yb, x[:n], x[n:])
        return A @ coef - b

    start = time.perf_counter()
    res = least_squares(residual, x0, bounds=(np.r_[[lo2] * n, [lo3] * n],
                                              np.r_[[hi2] * n, [hi3] * n]),
                        x_scale=np.r_[[5.0] * n, [0.02] * n], max_nfev=max_nfev,
                        diff_step=1e-4)
    A, b, coef = _linear_part(data, Yb, res.x[:n], res.x[n:])
    seconds = time.perf_counter() - start
    r = data.base.rank
    friction = FrictionParameters(np.vstack([coef[r:], res.x[:n], res.x[n:]]))
    tau_pred = (A @ coef).reshape(data.tau.shape) + data.tau_fixed
    return IdentificationResult("regressor", coef[:r], None, friction, tau_pred,
                                _rmse(tau_pred, data.tau), seconds, int(res.nfev))


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


def parameter_errors(result: IdentificationResult, beta_true: np.ndarray,
                     friction_true: FrictionParameters,
                     joints: Sequence[int] | None = None) -> dict[str, float]:
    """Errors of an identification against the hidden truth.

    ``beta_rel_error``: ||beta - beta_true|| / ||beta_true|| (the base parameters mix kg,
    kg m and kg m^2, so this is dominated by the larger ones); ``phi*_max_abs_error``: over
    ``joints`` (default all); ``slope_max_rel_error``: of phi_1 phi_2 / 4 (all joints).
    """
    joints = list(range(friction_true.num_joints)) if joints is None else list(joints)
    est, tru = result.friction.phi, friction_true.phi
    slope = lambda p: p[0] * p[1] / 4.0  # noqa: E731
    return {
        "beta_rel_error": float(np.linalg.norm(result.beta - beta_true)
                                / np.linalg.norm(beta_true)),
        "phi1_max_abs_error": float(np.max(np.abs(est[0, joints] - tru[0, joints]))),
        "phi2_max_rel_error": float(np.max(np.abs(est[1, joints] / tru[1, joints] - 1))),
        "phi3_max_abs_error": float(np.max(np.abs(est[2, joints] - tru[2, joints]))),
        "slope_max_rel_error": float(np.max(np.abs(slope(est) / slope(tru) - 1))),
    }
