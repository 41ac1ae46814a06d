"""Excitation trajectories and a "real" robot with hidden parameters, for identification tests.

* :func:`fourier_excitation`: the finite Fourier series of Swevers et al. (1997), per joint::

      q_j(t) = q0_j + sum_{l=1..L} a_jl / (l w_f) sin(l w_f t) - b_jl / (l w_f) cos(l w_f t)

  with w_f = 2 pi f_0; q, qd, qdd are analytic. Random coefficients (seeded) are scaled so
  that each joint's speed stays below ``qd_max`` [rad/s] and its excursion below ``q_range``
  [rad] around q0 (inside the limits).
* :class:`HiddenTruth`: what the "real" robot has and the identification does not know: the
  friction of Eq. 3.18 per joint, a payload (point mass in the hand frame) and mass scalings
  of some links (their m, h, I scaled together).
* :func:`record_real_robot`: an ALGEBRAIC recording: torques by the identification's own
  inverse-dynamics model of the hidden robot along the excitation plus the friction function
  plus Gaussian sensor noise; q and qd with encoder-level noise. The data then lie exactly in
  the fitted family (an "inverse crime"): use it only for plumbing tests (e.g. distributing the
  search); accuracy tests and ``ura bench real2sim`` use the forward-simulated recording of
  :func:`~.forward.simulate_real_robot`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .data import Recording
from .friction import TABLE_3_4_NEW, FrictionParameters
from .regressor import PARAMS_PER_BODY, InverseDynamicsModel, add_point_mass


def fourier_excitation(
    t: np.ndarray, q0: np.ndarray, *, harmonics: int = 5, f0: float = 0.2,
    qd_max: float = 1.0, q_range: float = 0.8, seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, qd, qdd) (N, n) of a seeded finite Fourier series (module docstring)."""
    rng = np.random.default_rng(seed)
    t = np.asarray(t, dtype=float)[:, None, None]
    q0 = np.asarray(q0, dtype=float)
    n, L = q0.size, int(harmonics)
    a, b = rng.normal(size=(2, n, L))
    w = 2 * np.pi * f0 * np.arange(1, L + 1)
    arg = w * t  # (N, 1, L)
    s, c = np.sin(arg), np.cos(arg)
    qd = (a * c + b * s).sum(-1)
    q_off = ((a * s - b * c) / w).sum(-1)
    # scale per joint: speed bound and excursion bound (from the series' own extrema)
    scale = np.minimum(qd_max / np.abs(qd).max(0),
                       q_range / np.maximum(np.abs(q_off).max(0), 1e-9))
    qdd = (w * (-a * s + b * c)).sum(-1)
    return q0 + scale * q_off, scale * qd, scale * qdd


@dataclass(frozen=True)
class HiddenTruth:
    """The hidden parameters of the emulated real robot (SI).

    Attributes:
        friction: Eq. 3.18 parameters (default: the thesis's identified Table 3.4 values).
        payload_kg, payload_p: a point mass [kg] at [m] in the last body's frame (the hand).
        link_scale: {body index in the model's body list: factor} on m, h and I.
    """

    friction: FrictionParameters = field(
        default_factory=lambda: FrictionParameters(TABLE_3_4_NEW))
    payload_kg: float = 0.6
    payload_p: tuple[float, float, float] = (0.0, 0.02, 0.08)
    link_scale: dict[int, float] = field(default_factory=lambda: {3: 1.10, 5: 0.90})

    def pi(self, model: InverseDynamicsModel) -> np.ndarray:
        """The hidden standard inertial parameters (P,)."""
        return apply_inertial_changes(model.pi0, self.link_scale, self.payload_kg,
                                      self.payload_p)


def apply_inertial_changes(pi0: np.ndarray, link_scale: dict[int, float], payload_kg: float,
                           payload_p) -> np.ndarray:
    """pi0 with bodies scaled and a payload on the last body (see :class:`HiddenTruth`)."""
    pi = np.array(pi0, dtype=float).reshape(-1, PARAMS_PER_BODY)
    for b, s in link_scale.items():
        pi[b] *= s
    pi[-1] = add_point_mass(pi[-1], payload_kg, payload_p)
    return pi.reshape(-1)


def record_real_robot(
    model: InverseDynamicsModel, truth: HiddenTruth, t: np.ndarray, q: np.ndarray,
    qd: np.ndarray, qdd: np.ndarray, *, tau_noise: float = 0.05, qd_noise: float = 1e-3,
    q_noise: float = 1e-5, seed: int = 1,
) -> Recording:
    """The algebraic recording of the hidden robot along (q, qd, qdd) (module docstring: the
    model being fitted made it; not for accuracy claims).

    Noise standard deviations: ``tau_noise`` [N m], ``qd_noise`` [rad/s], ``q_noise`` [rad].
    """
    rng = np.random.default_rng(seed)
    tau = model.inverse_dynamics(q, qd, qdd, truth.pi(model)) + truth.friction.torque(qd)
    model.set_parameters(model.pi0)
    return Recording(
        t, q + q_noise * rng.standard_normal(q.shape),
        qd + qd_noise * rng.standard_normal(qd.shape),
        tau + tau_noise * rng.standard_normal(tau.shape),
        model.joint_names, source="emulated real robot")
