"""Compiled (numba) population objective of the differential evolution (Eq. 3.17 + 3.18).

:func:`population_eq_3_17` fuses the friction of Eq. 3.18, the torque error and its norm for
every member of a DE population in one pass (no (N, n, k) temporaries); the numpy fallback
(``numba`` absent) computes the same numbers.
"""

from __future__ import annotations

import math

import numpy as np

try:  # pragma: no cover - exercised through AVAILABLE
    import numba
except ImportError:  # pragma: no cover
    numba = None

AVAILABLE = numba is not None


def _population_eq_3_17(tau_id_T: np.ndarray, qd: np.ndarray, phi: np.ndarray,
                        tau: np.ndarray) -> np.ndarray:
    # tau_id_T (k, N n): one member's torques contiguous
    N, n = qd.shape
    k = phi.shape[2]
    out = np.zeros(k)
    half_p2 = np.empty(n)
    p3 = np.empty(n)
    base = np.empty(n)
    half_p1 = np.empty(n)
    for i in range(k):
        for j in range(n):
            half_p1[j] = 0.5 * phi[0, j, i]
            half_p2[j] = 0.5 * phi[1, j, i]
            p3[j] = phi[2, j, i]
            base[j] = math.tanh(half_p2[j] * p3[j])
        total = 0.0
        for t in range(N):
            sq = 0.0
            for j in range(n):
                f = half_p1[j] * (math.tanh(half_p2[j] * (qd[t, j] + p3[j])) - base[j])
                e = tau_id_T[i, t * n + j] + f - tau[t, j]
                sq += e * e
            total += math.sqrt(sq)
        out[i] = total
    return out


if numba is not None:
    try:
        _compiled = numba.njit(cache=True, nogil=True)(_population_eq_3_17)
    except RuntimeError:  # pragma: no cover - no cache locator
        _compiled = numba.njit(cache=False, nogil=True)(_population_eq_3_17)
else:  # pragma: no cover
    _compiled = None


def population_eq_3_17(tau_id: np.ndarray, qd: np.ndarray, phi: np.ndarray,
                       tau: np.ndarray) -> np.ndarray:
    """E(p) of Eq. 3.17 for k members.

    Args:
        tau_id: (N n, k) [N m] rigid-body torques (rows sample-major) incl. tau_fixed.
        qd: (N, n) [rad/s]; tau: (N, n) [N m] measured.
        phi: (3, n, k) Eq. 3.18 parameters of each member.
    Returns:
        (k,) sum over samples of ||tau_id + tau_f - tau||.
    """
    if _compiled is not None:
        return _compiled(np.ascontiguousarray(tau_id.T), np.ascontiguousarray(qd),
                         np.ascontiguousarray(phi), np.ascontiguousarray(tau))
    N, n = qd.shape  # pragma: no cover
    f = phi[0][None] * 0.5 * (np.tanh(0.5 * phi[1][None] * (qd[:, :, None] + phi[2][None]))
                              - np.tanh(0.5 * phi[1] * phi[2])[None])
    e = tau_id.reshape(N, n, -1) + f - tau[:, :, None]
    return np.linalg.norm(e, axis=1).sum(0)
