"""Numba kernels of the Panda's geometric IK with q7 given (see :mod:`.ik_panda`).

``prm`` (float64, 49 values): d1, d3, a4, a5, d5, a7, d_flange, d_tcp (8) | q_lower (7) |
q_upper (7) | A (12: X_dh0_model, rotation row-major then translation) | C (12: X_tool_flange,
the flange in the model tool frame) | eps_singular, eps_residual, spare (3).
Vectors are tuples of three floats (no allocation in the loops).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ._kernels_ur import to_dh

_PI = math.pi
_TWO_PI = 2.0 * math.pi
CHUNK = 256
K_PER_Q7 = 8


@nb.njit(cache=True, inline="always")
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@nb.njit(cache=True, inline="always")
def _axpy(s, a, b):
    return (s * a[0] + b[0], s * a[1] + b[1], s * a[2] + b[2])


@nb.njit(cache=True, inline="always")
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@nb.njit(cache=True, inline="always")
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@nb.njit(cache=True, inline="always")
def _unit(a):
    n = math.sqrt(_dot(a, a))
    return (a[0] / n, a[1] / n, a[2] / n), n


@nb.njit(cache=True)
def panda_fk_flange(q, prm, out):
    """Modified-DH FK of the flange in DH frame 0 into out (12,) (rotation row-major, p)."""
    d = (prm[0], 0.0, prm[1], 0.0, prm[4], 0.0, 0.0, prm[6])
    a = (0.0, 0.0, 0.0, prm[2], prm[3], 0.0, prm[5], 0.0)
    sa = (0.0, -1.0, 1.0, 1.0, -1.0, 1.0, 1.0, 0.0)
    ca = (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    m = np.eye(4)
    b = np.zeros((4, 4))
    n = np.zeros((4, 4))
    for i in range(8):
        th = q[i] if i < 7 else 0.0
        ct, st = math.cos(th), math.sin(th)
        # Rx(alpha) Tx(a) Rz(theta) Tz(d)
        b[0, 0], b[0, 1], b[0, 2], b[0, 3] = ct, -st, 0.0, a[i]
        b[1, 0], b[1, 1], b[1, 2], b[1, 3] = st * ca[i], ct * ca[i], -sa[i], -sa[i] * d[i]
        b[2, 0], b[2, 1], b[2, 2], b[2, 3] = st * sa[i], ct * sa[i], ca[i], ca[i] * d[i]
        b[3, 3] = 1.0
        for r in range(3):
            for c in range(4):
                n[r, c] = m[r, 0] * b[0, c] + m[r, 1] * b[1, c] + m[r, 2] * b[2, c]
            n[r, 3] += m[r, 3]
        for r in range(3):
            for c in range(4):
                m[r, c] = n[r, c]
    for r in range(3):
        for c in range(3):
            out[3 * r + c] = m[r, c]
        out[9 + r] = m[r, 3]


@nb.njit(cache=True)
def _wrap_into(x, lo, hi):
    """x or x +- 2 pi inside [lo, hi], else NaN."""
    for k in (0.0, _TWO_PI, -_TWO_PI):
        if lo <= x + k <= hi:
            return x + k
    return math.nan


@nb.njit(cache=True)
def _arm(t, w, W, x6, y6, z6, q4, phi, r6, q7, prm, q, ok, fk, k0):
    """Branches k0 + 2 i6 + i12 for one q4 root (steps 3-5 of :mod:`.ik_panda`)."""
    d1, d3, a4, a5, d5 = prm[0], prm[1], prm[2], prm[3], prm[4]
    lo, hi = prm[8:15], prm[15:22]
    eps, eps_r = prm[46], prm[47]
    s4, c4 = math.sin(q4), math.cos(q4)
    D = d3 * c4 - a4 * s4 + d5  # (W - S) . z5
    if abs(D) > r6:
        return 0
    asn = math.asin(D / r6)
    sgn4 = a4 * c4 + a5 + d3 * s4  # z4 = ((W - S) x z5) / sgn4, normalised
    count = 0
    for i6 in range(2):
        q6 = _wrap_into((asn - phi) if i6 == 0 else (_PI - asn - phi), lo[5], hi[5])
        if q6 != q6:
            continue
        z5 = _axpy(math.sin(q6), x6, (math.cos(q6) * y6[0], math.cos(q6) * y6[1],
                                       math.cos(q6) * y6[2]))
        nz, nn = _unit(_cross(w, z5))
        if nn < eps:
            continue
        z4 = (nz[0], nz[1], nz[2]) if sgn4 > 0 else (-nz[0], -nz[1], -nz[2])
        x4 = _cross(z5, z4)
        E = _axpy(-a5, x4, _axpy(-d5, z5, W))
        e = _sub(E, (0.0, 0.0, d1))
        y3 = (-z4[0], -z4[1], -z4[2])
        l24 = math.sqrt(d3 * d3 + a4 * a4)
        ye = _cross(y3, e)
        z3 = ((d3 * e[0] - a4 * ye[0]) / (l24 * l24), (d3 * e[1] - a4 * ye[1]) / (l24 * l24),
              (d3 * e[2] - a4 * ye[2]) / (l24 * l24))
        x3 = _cross(y3, z3)
        s2a = math.sqrt(z3[0] * z3[0] + z3[1] * z3[1])
        if s2a < eps:
            continue  # shoulder singularity: q1 undetermined
        x5 = _cross(z5, z6)
        q5 = math.atan2(-_dot(x5, z4), _dot(x5, x4))
        for i12 in range(2):
            sg = 1.0 if i12 == 0 else -1.0
            q1 = math.atan2(sg * z3[1], sg * z3[0])
            q2 = math.atan2(sg * s2a, z3[2])
            c1, s1, c2, s2 = math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2)
            x2 = (c1 * c2, s1 * c2, -s2)
            z2 = (-s1, c1, 0.0)
            q3 = math.atan2(_dot(x3, z2), _dot(x3, x2))
            k = k0 + 2 * i6 + i12
            q[k, 0], q[k, 1], q[k, 2], q[k, 3] = q1, q2, q3, q4
            q[k, 4], q[k, 5], q[k, 6] = q5, q6, q7
            good = True
            for j in range(7):
                if q[k, j] < lo[j] or q[k, j] > hi[j]:
                    good = False
            if good and eps_r > 0.0:
                panda_fk_flange(q[k], prm, fk)
                err = 0.0
                for m in range(12):
                    err = max(err, abs(fk[m] - t[m]))
                good = err <= eps_r
            ok[k] = good
            if good:
                count += 1
    return count


@nb.njit(cache=True)
def panda_ik_q7(t, q7, prm, q, ok, fk):
    """Up to 8 solutions for flange target t (12,) and joint 7 = q7 [rad].

    q (8, 7) [rad], ok (8,) bool; branch k = 4 i4 + 2 i6 + i12 (i4: the q4 root, i6: the
    q6 root, i12: the (q1, q2) pair). ``fk`` (12,) scratch. Returns the number of
    admissible branches.
    """
    d1, d3, a4, a5, d5, a7, df = prm[0], prm[1], prm[2], prm[3], prm[4], prm[5], prm[6]
    lo, hi = prm[8:15], prm[15:22]
    eps = prm[46]
    for k in range(8):
        ok[k] = False
    if q7 < lo[6] or q7 > hi[6]:
        return 0
    xF, yF, zF = (t[0], t[3], t[6]), (t[1], t[4], t[7]), (t[2], t[5], t[8])
    c7, s7 = math.cos(q7), math.sin(q7)
    # joint-6 frame axes from the flange (R6 = R7 Rz(-q7) Rx(-pi/2), R7 = R_flange)
    x6 = (c7 * xF[0] - s7 * yF[0], c7 * xF[1] - s7 * yF[1], c7 * xF[2] - s7 * yF[2])
    z6 = (s7 * xF[0] + c7 * yF[0], s7 * xF[1] + c7 * yF[1], s7 * xF[2] + c7 * yF[2])
    y6 = _cross(z6, x6)
    o7 = _axpy(-df, zF, (t[9], t[10], t[11]))
    W = _axpy(-a7, x6, o7)  # wrist point O6 = O5
    w = _sub(W, (0.0, 0.0, d1))  # from the shoulder point S = O2
    L2 = _dot(w, w)
    # q4: |W - S|^2 = L24^2 + L46^2 + 2 (K c4 + K' s4)
    K, Kp = d3 * d5 + a4 * a5, d3 * a5 - a4 * d5
    rho = math.sqrt(K * K + Kp * Kp)
    c = (L2 - (d3 * d3 + a4 * a4) - (d5 * d5 + a5 * a5)) / (2.0 * rho)
    if c > 1.0 or c < -1.0:
        return 0  # geometric validity: the wrist point is out of (or too near) reach
    u, v = _dot(w, x6), _dot(w, y6)
    r6 = math.sqrt(u * u + v * v)
    if r6 < eps:
        return 0
    phi = math.atan2(v, u)
    beta, alpha = math.atan2(Kp, K), math.acos(c)
    count = 0
    for i4 in range(2):
        q4 = beta - alpha if i4 == 0 else beta + alpha
        if q4 < lo[3] or q4 > hi[3]:
            continue
        count += _arm(t, w, W, x6, y6, z6, q4, phi, r6, q7, prm, q, ok, fk, 4 * i4)
    return count


@nb.njit(cache=True, parallel=True)
def panda_solve(centers, rots, q7s, prm):
    """q (B, P, 8 Q, 7) [rad], ok (B, P, 8 Q) for every pose and q7 sample (Q = len(q7s)).

    q is left unwritten (uninitialised) where ok is False: the caller keeps the ok rows.
    """
    nb_, np_, nq7 = centers.shape[0], rots.shape[0], q7s.shape[0]
    total = nb_ * np_
    q = np.empty((nb_, np_, K_PER_Q7 * nq7, 7))
    ok = np.zeros((nb_, np_, K_PER_Q7 * nq7), dtype=np.bool_)
    nchunks = (total + CHUNK - 1) // CHUNK
    for ch in nb.prange(nchunks):
        t = np.empty(12)
        fk = np.empty(12)
        for i in range(ch * CHUNK, min(total, (ch + 1) * CHUNK)):
            b, p = i // np_, i % np_
            to_dh(rots[p], centers[b], prm, t, 22)
            for j in range(nq7):
                sl = slice(K_PER_Q7 * j, K_PER_Q7 * (j + 1))
                panda_ik_q7(t, q7s[j], prm, q[b, p, sl], ok[b, p, sl], fk)
    return q, ok


@nb.njit(cache=True, parallel=True)
def panda_solve_targets(targets, q7s, prm):
    """q (T, 8 Q, 7), ok (T, 8 Q) for (T, 12) flange targets in DH frame 0."""
    n, nq7 = targets.shape[0], q7s.shape[0]
    q = np.zeros((n, K_PER_Q7 * nq7, 7))
    ok = np.zeros((n, K_PER_Q7 * nq7), dtype=np.bool_)
    for i in nb.prange(n):
        fk = np.empty(12)
        for j in range(nq7):
            sl = slice(K_PER_Q7 * j, K_PER_Q7 * (j + 1))
            panda_ik_q7(targets[i], q7s[j], prm, q[i, sl], ok[i, sl], fk)
    return q, ok
