"""Numba kernels of the POE kinematics (Eq. 3.89-3.91): body Jacobian and Yoshikawa's m.

Twists and screws are ordered (omega, v) [rad/s, m/s] (Lynch & Park's convention, and
Drake's SpatialVelocity order). ``screws`` (n, 6) are the space-frame screw axes S_i,
``home`` (4, 4) the tool pose at q = 0, both in the model base frame.
"""

from __future__ import annotations

import math
import os

# Before numba's OpenMP pool starts (at its first parallel call): idle pool threads sleep
# instead of spinning. Spinning threads on an oversubscribed machine (2 cores, load ~5)
# cost ~0.1 s per parallel call with 2 threads (0.06 ms passive; issue 16 profile). A value
# the user set is kept; a pool already started by an earlier parallel call is not changed.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numba as nb  # noqa: E402
import numpy as np

CHUNK = 256  # solutions per parallel work item


@nb.njit(cache=True)
def _exp6(s, th, out):
    """out (4, 4) = exp([S] th) for a unit-rotation screw s (6,) (Rodrigues, Lynch & Park 3.88)."""
    wx, wy, wz, vx, vy, vz = s[0], s[1], s[2], s[3], s[4], s[5]
    c, si = math.cos(th), math.sin(th)
    vc = 1.0 - c
    # R = I + sin th [w] + (1 - cos th) [w]^2
    out[0, 0] = c + wx * wx * vc
    out[0, 1] = wx * wy * vc - wz * si
    out[0, 2] = wx * wz * vc + wy * si
    out[1, 0] = wy * wx * vc + wz * si
    out[1, 1] = c + wy * wy * vc
    out[1, 2] = wy * wz * vc - wx * si
    out[2, 0] = wz * wx * vc - wy * si
    out[2, 1] = wz * wy * vc + wx * si
    out[2, 2] = c + wz * wz * vc
    # p = (I th + (1 - cos th) [w] + (th - sin th) [w]^2) v
    ts = th - si
    g00, g01, g02 = th + ts * (wx * wx - 1.0), -vc * wz + ts * wx * wy, vc * wy + ts * wx * wz
    g10, g11, g12 = vc * wz + ts * wy * wx, th + ts * (wy * wy - 1.0), -vc * wx + ts * wy * wz
    g20, g21, g22 = -vc * wy + ts * wz * wx, vc * wx + ts * wz * wy, th + ts * (wz * wz - 1.0)
    out[0, 3] = g00 * vx + g01 * vy + g02 * vz
    out[1, 3] = g10 * vx + g11 * vy + g12 * vz
    out[2, 3] = g20 * vx + g21 * vy + g22 * vz
    out[3, 0], out[3, 1], out[3, 2], out[3, 3] = 0.0, 0.0, 0.0, 1.0


@nb.njit(cache=True)
def _matmul4(a, b, out):
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for k in range(4):
                acc += a[i, k] * b[k, j]
            out[i, j] = acc


@nb.njit(cache=True)
def _rigidmul(a, b, out):
    """out = a b for rigid transforms (last rows [0, 0, 0, 1]): the top 3 x 4 block only."""
    for i in range(3):
        for j in range(4):
            acc = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]
            out[i, j] = acc + a[i, 3] if j == 3 else acc
    out[3, 0], out[3, 1], out[3, 2], out[3, 3] = 0.0, 0.0, 0.0, 1.0


@nb.njit(cache=True)
def _ad(T, s, out):
    """out (6,) = Ad_T s: omega' = R omega, v' = p x (R omega) + R v."""
    w0 = T[0, 0] * s[0] + T[0, 1] * s[1] + T[0, 2] * s[2]
    w1 = T[1, 0] * s[0] + T[1, 1] * s[1] + T[1, 2] * s[2]
    w2 = T[2, 0] * s[0] + T[2, 1] * s[1] + T[2, 2] * s[2]
    v0 = T[0, 0] * s[3] + T[0, 1] * s[4] + T[0, 2] * s[5]
    v1 = T[1, 0] * s[3] + T[1, 1] * s[4] + T[1, 2] * s[5]
    v2 = T[2, 0] * s[3] + T[2, 1] * s[4] + T[2, 2] * s[5]
    px, py, pz = T[0, 3], T[1, 3], T[2, 3]
    out[0], out[1], out[2] = w0, w1, w2
    out[3] = py * w2 - pz * w1 + v0
    out[4] = pz * w0 - px * w2 + v1
    out[5] = px * w1 - py * w0 + v2


@nb.njit(cache=True)
def body_jacobian_one(q, screws, home, J, T, E, tmp, col, Tinv):
    """J (6, n) body Jacobian (Eq. 3.90) and T (4, 4) tool pose (Eq. 3.89) at q (n,).

    E, tmp, Tinv: (4, 4) scratch; col: (2, 6) scratch.
    """
    n = q.shape[0]
    for i in range(4):
        for j in range(4):
            T[i, j] = 1.0 if i == j else 0.0
    for i in range(n):
        _ad(T, screws[i], col[0])  # space Jacobian column: Ad_{prod_{k<i} e^[S_k] q_k} S_i
        for r in range(6):
            J[r, i] = col[0, r]
        _exp6(screws[i], q[i], E)
        _matmul4(T, E, tmp)
        T[:, :] = tmp
    _matmul4(T, home, tmp)
    T[:, :] = tmp
    # Tinv = T^-1, then J_b = Ad_{T^-1} J_s
    for i in range(3):
        for j in range(3):
            Tinv[i, j] = T[j, i]
        Tinv[i, 3] = -(T[0, i] * T[0, 3] + T[1, i] * T[1, 3] + T[2, i] * T[2, 3])
        Tinv[3, i] = 0.0
    Tinv[3, 3] = 1.0
    for i in range(n):
        for r in range(6):
            col[1, r] = J[r, i]
        _ad(Tinv, col[1], col[0])
        for r in range(6):
            J[r, i] = col[0, r]


@nb.njit(cache=True)
def _det6(A):
    """Determinant of a 6x6 matrix (Gaussian elimination with partial pivoting; A overwritten)."""
    det = 1.0
    for k in range(6):
        piv, best = k, abs(A[k, k])
        for i in range(k + 1, 6):
            if abs(A[i, k]) > best:
                piv, best = i, abs(A[i, k])
        if best == 0.0:
            return 0.0
        if piv != k:
            for j in range(6):
                A[k, j], A[piv, j] = A[piv, j], A[k, j]
            det = -det
        det *= A[k, k]
        for i in range(k + 1, 6):
            f = A[i, k] / A[k, k]
            for j in range(k, 6):
                A[i, j] -= f * A[k, j]
    return det


@nb.njit(cache=True)
def _space_jacobian(q, screws, J, T, E, tmp, col):
    """J (6, n) = Ad_{e^-[S_1] q_1} J_s(q): the space Jacobian (column i = Ad_{prod_{k<i}
    e^[S_k] q_k} S_i) seen from the frame turned with joint 1, i.e. joint 1's exponential
    left out (S_1 is invariant under its own exponential). Same det(J J^T) as J_s and J_b
    (det Ad = 1), one exponential fewer."""
    n = q.shape[0]
    for i in range(4):
        for j in range(4):
            T[i, j] = 1.0 if i == j else 0.0
    for i in range(n):
        _ad(T, screws[i], col)
        for r in range(6):
            J[r, i] = col[r]
        if 0 < i < n - 1:
            _exp6(screws[i], q[i], E)
            _rigidmul(T, E, tmp)
            T[:, :] = tmp


@nb.njit(cache=True, parallel=True)
def manipulability(qs, screws, home):
    """(S,) Yoshikawa m = sqrt(det(J_b J_b^T)) (Eq. 3.91) for qs (S, n) [rad].

    J_b = Ad_{T^-1} J_s with det(Ad) = 1, so det(J_b J_b^T) = det(J_s J_s^T): the kernel
    uses the space Jacobian (without joint 1's exponential, see :func:`_space_jacobian`),
    and for n = 6 m = |det J| (no Gram matrix). ``home`` is not needed for the index (kept
    for the signature's symmetry with :func:`body_jacobians`).
    """
    s_count, n = qs.shape
    out = np.empty(s_count)
    nchunks = (s_count + CHUNK - 1) // CHUNK
    for ch in nb.prange(nchunks):
        J = np.empty((6, n))
        T = np.empty((4, 4))
        E = np.empty((4, 4))
        tmp = np.empty((4, 4))
        col = np.empty(6)
        G = np.empty((6, 6))
        for i in range(ch * CHUNK, min(s_count, (ch + 1) * CHUNK)):
            _space_jacobian(qs[i], screws, J, T, E, tmp, col)
            if n == 6:
                for a in range(6):
                    for b in range(6):
                        G[a, b] = J[a, b]
                out[i] = abs(_det6(G))
                continue
            for a in range(6):
                for b in range(6):
                    acc = 0.0
                    for k in range(n):
                        acc += J[a, k] * J[b, k]
                    G[a, b] = acc
            d = _det6(G)
            out[i] = math.sqrt(d) if d > 0.0 else 0.0
    return out


@nb.njit(cache=True, parallel=True)
def body_jacobians(qs, screws, home):
    """(S, 6, n) body Jacobians and (S, 4, 4) tool poses for qs (S, n)."""
    s_count, n = qs.shape
    Js = np.empty((s_count, 6, n))
    Ts = np.empty((s_count, 4, 4))
    for i in nb.prange(s_count):
        E = np.empty((4, 4))
        tmp = np.empty((4, 4))
        Tinv = np.empty((4, 4))
        col = np.empty((2, 6))
        body_jacobian_one(qs[i], screws, home, Js[i], Ts[i], E, tmp, col, Tinv)
    return Js, Ts


@nb.njit(cache=True, parallel=True)
def link_poses(qs, screws, moved_by, X0, X_LM):
    """Link and mesh-frame poses (C, L, 4, 4) from the POE form (Eq. 3.89) for qs (C, n).

    Link l is moved by the first ``moved_by[l]`` joints of the serial chain and has pose
    ``X0[l]`` at q = 0, so X_l(q) = prod_{k < moved_by[l]} exp([S_k] q_k) X0[l]; its mesh
    frame is X_l X_LM[l]. All poses in the model base frame.
    """
    C, n = qs.shape
    L = X0.shape[0]
    XL = np.empty((C, L, 4, 4))
    XM = np.empty((C, L, 4, 4))
    for c in nb.prange(C):
        P = np.empty((n + 1, 4, 4))
        E = np.empty((4, 4))
        for i in range(4):
            for j in range(4):
                P[0, i, j] = 1.0 if i == j else 0.0
        for k in range(n):
            _exp6(screws[k], qs[c, k], E)
            _matmul4(P[k], E, P[k + 1])
        for m in range(L):
            _matmul4(P[moved_by[m]], X0[m], XL[c, m])
            _matmul4(XL[c, m], X_LM[m], XM[c, m])
    return XL, XM
