"""Pure math of the digital twin of a velocity-controlled arm (thesis Sec. 3.2.3).

**Joint model** (the twin's; the emulated robot has Stribeck friction on top, see
:func:`step_joints_stribeck`). Each joint j is a reflected inertia
I_j [kg m^2] driven by the velocity-controlled actuator of PhysX's "implicit actuator" (a
velocity-PD with gain K_j [N m s/rad] on the reference u_j [rad/s]), with viscous damping
zeta_j [N m s/rad] and Coulomb friction mu_j [N m], the two parameters the thesis tunes::

    I v' = K (u - v) - zeta v - mu sign(v)      (|K u| <= mu at rest: the joint sticks)

stepped with implicit Euler over substeps h (:func:`step_joints`): the set-valued friction is
solved exactly (stick when |I v + h K u| <= h mu, else slip), which is stable for every step
and every parameter value of the search range.

**Estimator** (beyond the thesis; it uses SAC/PPO as a black-box optimiser on a GPU): a
recursive prediction-error method (Ljung & Soederstroem 1983), i.e. recursive least squares
on the *log* parameters theta_j = (log10 zeta_j, log10 mu_j) with the output sensitivity
psi = d v_sim / d theta (propagated through the same implicit step, :func:`step_joints`;
exact while the joint slips, a straight-through surrogate for d/d mu while it sticks) as
regressor and the twin-vs-robot velocity error as innovation (:func:`rpem_update`). It is a
Gauss-Newton descent of the squared velocity error, the L2 form of the thesis's loss Eq. 3.20
(reported as the MAE). Chosen because each joint's model has two parameters and a cheap
exact sensitivity: one update costs microseconds on a CPU and converges within seconds of
data, where SAC/PPO needs ~1e6 environment steps. The log parametrisation is Eq. 3.22-3.24
with a_mu = a_zeta = 1 (the value at its upper bound 10^exponent), the exponent in [0, 3]
(values 1 to 1000, "empirically observed in the range [1, 1000]"); :func:`actions_to_parameters`
and :func:`parameters_to_actions` map the thesis's 4-per-joint action space both ways.

**Curriculum** (Eq. 3.19, Table 3.2): :func:`pearson_eq_3_19` over the last T = 200 samples;
a new joint is activated once the median correlation of the active joints reaches rho = 0.90.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Table 3.2: number of signal samples T and correlation threshold rho
T_SAMPLES = 200
RHO = 0.90
#: Eq. 3.22: the log10 exponent range of the parameters (values 10^0 .. 10^3)
EXPONENT_RANGE = (0.0, 3.0)
LN10 = float(np.log(10.0))


def pearson_eq_3_19(sim: np.ndarray, real: np.ndarray) -> np.ndarray:
    """Eq. 3.19 per column: sum(sim real) / sqrt(sum sim^2 sum real^2); (T, n) -> (n,).

    As in the thesis the signals are not mean-centred. A column with no energy gives 0.
    """
    num = np.sum(sim * real, axis=0)
    den = np.sqrt(np.sum(sim**2, axis=0) * np.sum(real**2, axis=0))
    return np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)


def reward_eq_3_20(real: np.ndarray, sim: np.ndarray, active: int) -> float:
    """Eq. 3.20: minus the mean absolute velocity error [rad/s] over the first ``active``
    joints (of one sample (n,), or averaged over samples (T, n))."""
    err = np.abs(np.atleast_2d(real)[:, :active] - np.atleast_2d(sim)[:, :active])
    return -float(np.mean(err))


def actions_to_parameters(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 3.21-3.24: actions (..., 4n) in [-1, 1] -> (mu, zeta), each (..., n).

    The action vector is [a_mu_scale, a_zeta_scale, a_mu, a_zeta] blocks of n entries.
    """
    a = np.clip(np.asarray(a, dtype=float), -1.0, 1.0)
    n = a.shape[-1] // 4
    a_mu_s, a_zeta_s, a_mu, a_zeta = (a[..., k * n:(k + 1) * n] for k in range(4))
    mu_max = 10.0 ** ((a_mu_s + 1) / 2 * 3)  # Eq. 3.22, 3.23
    zeta_max = 10.0 ** ((a_zeta_s + 1) / 2 * 3)
    return (a_mu + 1) / 2 * mu_max, (a_zeta + 1) / 2 * zeta_max  # Eq. 3.24


def parameters_to_actions(mu: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    """An action (4n,) that Eq. 3.21-3.24 map to (mu, zeta) in [0, 1000]: the exponent is
    log10 of the value (>= 0) and the linear action selects the value within 10^exponent."""
    def split(p):
        p = np.clip(np.asarray(p, dtype=float), 0.0, 1e3)
        e = np.clip(np.log10(np.maximum(p, 1.0)), *EXPONENT_RANGE)
        return e / 1.5 - 1.0, 2.0 * p / 10.0**e - 1.0

    mu_s, mu_a = split(mu)
    zeta_s, zeta_a = split(zeta)
    return np.concatenate([mu_s, zeta_s, mu_a, zeta_a])


@dataclass(frozen=True)
class JointDrive:
    """The known part of the joint model (module docstring); arrays (n,).

    Attributes:
        inertia: I [kg m^2]; gain: K [N m s/rad].
    """

    inertia: np.ndarray
    gain: np.ndarray

    def __post_init__(self) -> None:
        I = np.asarray(self.inertia, dtype=float).reshape(-1)
        K = np.broadcast_to(np.asarray(self.gain, dtype=float), I.shape).copy()
        if np.any(I <= 0) or np.any(K < 0):
            raise ValueError("inertia must be > 0 and gain >= 0")
        object.__setattr__(self, "inertia", I)
        object.__setattr__(self, "gain", K)


def step_joints(drive: JointDrive, v: np.ndarray, u: np.ndarray, zeta: np.ndarray,
                mu: np.ndarray, dt: float, substeps: int,
                S: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """Implicit-Euler steps of the joint model over ``dt`` [s] in ``substeps`` (module
    docstring), with the reference ``u`` [rad/s] held.

    Args:
        v: (n,) [rad/s] velocities; zeta, mu: (n,) parameters.
        S: optional (n, 2) sensitivities d v / d (log10 zeta, log10 mu), propagated too.
    Returns:
        (v after dt, S after dt or None).
    """
    I, K = drive.inertia, drive.gain
    h = dt / substeps
    D = I + h * (K + zeta)
    for _ in range(substeps):
        p = I * v + h * K * u  # momentum before friction
        slip = np.abs(p) > h * mu
        s = np.sign(p)
        v_new = np.where(slip, (p - h * mu * s) / D, 0.0)
        if S is not None:
            # slip: dv+/dv = I/D, dv+/dzeta = -h v+/D, dv+/dmu = -h s/D (exact). Stick: the
            # exact derivatives are 0, which would freeze a twin stuck by too high a mu
            # forever; dv+/dmu keeps the slip branch's -h s/D there (a straight-through
            # surrogate: the direction that frees the joint), the others are exact (0)
            dv = np.where(slip, I / D, 0.0)
            dz = -h * v_new / D * zeta * LN10
            dm = -h * s / D * mu * LN10
            S = np.column_stack([dv * S[:, 0] + dz, dv * S[:, 1] + dm])
        v = v_new
    return v, S


def stribeck_level(v: np.ndarray, mu: np.ndarray, mu_static: np.ndarray,
                   v_stribeck: np.ndarray) -> np.ndarray:
    """The Stribeck friction magnitude [N m] mu + (mu_s - mu) exp(-(v / v_s)^2) at ``v``."""
    return mu + (mu_static - mu) * np.exp(-(np.asarray(v, float) / v_stribeck) ** 2)


def step_joints_stribeck(drive: JointDrive, v: np.ndarray, u: np.ndarray, zeta: np.ndarray,
                         mu: np.ndarray, mu_static: np.ndarray, v_stribeck: np.ndarray,
                         dt: float, substeps: int) -> np.ndarray:
    """The emulated ROBOT's joints (not the twin's model): the joint model of the module
    docstring with Stribeck friction instead of Coulomb, stepped over ``dt`` [s] in
    ``substeps``: a joint at rest breaks away only when |I v + h K u| > h mu_s (static
    friction ``mu_static`` [N m] > mu), and while slipping the friction level is
    :func:`stribeck_level` at the substep's starting velocity (explicit in the level,
    implicit in the damping). ``v_stribeck`` [rad/s]: the Stribeck velocity. Returns v (n,).
    """
    I, K = drive.inertia, drive.gain
    h = dt / substeps
    D = I + h * (K + zeta)
    for _ in range(substeps):
        p = I * v + h * K * u
        level = stribeck_level(v, mu, mu_static, v_stribeck)
        slip = np.abs(p) > h * level
        v = np.where(slip, (p - h * level * np.sign(p)) / D, 0.0)
    return v


def rpem_update(theta: np.ndarray, P: np.ndarray, psi: np.ndarray, e: np.ndarray,
                active: np.ndarray, *, forgetting: float = 0.995, noise_var: float = 1e-3,
                max_step: float = 0.1, p_max: float = 1.0,
                p_min: float = 1e-7) -> tuple[np.ndarray, np.ndarray]:
    """One recursive Gauss-Newton (RLS) step per joint on theta (n, 2) [log10 units].

    Args:
        P: (n, 2, 2) covariances; psi: (n, 2) sensitivities [rad/s per decade];
        e: (n,) velocity errors real - sim [rad/s]; active: (n,) bool (masked joints keep
        theta and P).
        forgetting: lambda; noise_var: [(rad/s)^2] the innovation variance floor;
        max_step: [decades] bound on one update; p_min, p_max: [decades^2] bounds on the
        eigenvalues of P (no loss of definiteness, no wind-up).
    Returns:
        (theta, P) updated, theta within :data:`EXPONENT_RANGE`.
    """
    Ppsi = np.einsum("jab,jb->ja", P, psi)
    denom = forgetting * noise_var + np.einsum("ja,ja->j", psi, Ppsi)
    gain = Ppsi / denom[:, None]
    step = np.clip(gain * e[:, None], -max_step, max_step)
    P_new = (P - np.einsum("ja,jb->jab", gain, Ppsi)) / forgetting
    # keep P symmetric positive definite with eigenvalues in [p_min, p_max]: the plain RLS
    # update loses definiteness by rounding after ~1e4 steps of poor excitation (a sticking
    # joint), and forgetting winds it up; either makes the estimate jump off (both seen)
    w, V = np.linalg.eigh(0.5 * (P_new + np.swapaxes(P_new, 1, 2)))
    w = np.clip(w, p_min, p_max)
    P_new = np.einsum("jab,jb,jcb->jac", V, w, V)
    on = np.asarray(active, dtype=bool)
    theta_new = np.where(on[:, None], np.clip(theta + step, *EXPONENT_RANGE), theta)
    return theta_new, np.where(on[:, None, None], P_new, P)
