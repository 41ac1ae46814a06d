"""Numba kernels of the UR closed-form IK (all 8 branches + the mask of Eq. 3.85-3.86).

The math is :mod:`.ik_ur`'s (see its docstring for the derivation and the branch ids); this
module only holds the compiled loops. Kernels run ``parallel=True`` with ``prange`` over
chunks of poses; every pose writes its own output slots, so the results do not depend on
the thread count or the batching.

``prm`` (float64, 45 values): dh (6) | q_lower (6) | q_upper (6) | A (12: rotation row-major,
then translation, of X_dh0_model, the model base in the DH base) | C (12: X_tool_dh6, the DH
flange in the model tool frame) | eps_wrist, eps_shoulder, eps_residual (see ik_ur).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_PI = math.pi
_TWO_PI = 2.0 * math.pi
CHUNK = 512  # poses per parallel work item


@nb.njit(cache=True, inline="always")
def _wrap(a: float) -> float:
    """a wrapped to [-pi, pi)."""
    return a - _TWO_PI * math.floor((a + _PI) / _TWO_PI)


@nb.njit(cache=True)
def ur_fk_dh(q, dh, out):
    """DH forward kinematics (standard DH, alpha = pi/2, 0, 0, pi/2, -pi/2, 0) into out (12,).

    out = rotation (row-major, 9) then translation (3) of DH frame 6 in DH frame 0.
    """
    d = (dh[0], 0.0, 0.0, dh[3], dh[4], dh[5])
    a = (0.0, dh[1], dh[2], 0.0, 0.0, 0.0)
    sa = (1.0, 0.0, 0.0, 1.0, -1.0, 0.0)
    ca = (0.0, 1.0, 1.0, 0.0, 0.0, 1.0)
    m00, m01, m02, m03 = 1.0, 0.0, 0.0, 0.0
    m10, m11, m12, m13 = 0.0, 1.0, 0.0, 0.0
    m20, m21, m22, m23 = 0.0, 0.0, 1.0, 0.0
    for i in range(6):
        ct, st = math.cos(q[i]), math.sin(q[i])
        # A = [[ct, -st ca, st sa, a ct], [st, ct ca, -ct sa, a st], [0, sa, ca, d]]
        b00, b01, b02, b03 = ct, -st * ca[i], st * sa[i], a[i] * ct
        b10, b11, b12, b13 = st, ct * ca[i], -ct * sa[i], a[i] * st
        b21, b22, b23 = sa[i], ca[i], d[i]
        n00 = m00 * b00 + m01 * b10
        n01 = m00 * b01 + m01 * b11 + m02 * b21
        n02 = m00 * b02 + m01 * b12 + m02 * b22
        n03 = m00 * b03 + m01 * b13 + m02 * b23 + m03
        n10 = m10 * b00 + m11 * b10
        n11 = m10 * b01 + m11 * b11 + m12 * b21
        n12 = m10 * b02 + m11 * b12 + m12 * b22
        n13 = m10 * b03 + m11 * b13 + m12 * b23 + m13
        n20 = m20 * b00 + m21 * b10
        n21 = m20 * b01 + m21 * b11 + m22 * b21
        n22 = m20 * b02 + m21 * b12 + m22 * b22
        n23 = m20 * b03 + m21 * b13 + m22 * b23 + m23
        m00, m01, m02, m03 = n00, n01, n02, n03
        m10, m11, m12, m13 = n10, n11, n12, n13
        m20, m21, m22, m23 = n20, n21, n22, n23
    out[0], out[1], out[2] = m00, m01, m02
    out[3], out[4], out[5] = m10, m11, m12
    out[6], out[7], out[8] = m20, m21, m22
    out[9], out[10], out[11] = m03, m13, m23


@nb.njit(cache=True)
def to_dh(rot, c, prm, t, off):
    """Target (tool rotation rot (3,3), position c (3,)) in the model frames -> DH T (12,).

    T_dh = A @ T @ C with A = X_dh0_model at prm[off:off+12] and C = X_tool_dh (the kinematic
    flange in the tool frame) at prm[off+12:off+24], each rotation row-major then translation.
    """
    o = off - 18
    for i in range(3):
        # row i of (A_R @ rot)
        a0, a1, a2 = prm[o + 18 + 3 * i], prm[o + 19 + 3 * i], prm[o + 20 + 3 * i]
        r0 = a0 * rot[0, 0] + a1 * rot[1, 0] + a2 * rot[2, 0]
        r1 = a0 * rot[0, 1] + a1 * rot[1, 1] + a2 * rot[2, 1]
        r2 = a0 * rot[0, 2] + a1 * rot[1, 2] + a2 * rot[2, 2]
        pc = a0 * c[0] + a1 * c[1] + a2 * c[2]
        for j in range(3):
            t[3 * i + j] = r0 * prm[o + 30 + j] + r1 * prm[o + 33 + j] + r2 * prm[o + 36 + j]
        t[9 + i] = r0 * prm[o + 39] + r1 * prm[o + 40] + r2 * prm[o + 41] + pc + prm[o + 27 + i]


@nb.njit(cache=True)
def ur_ik_dh(t, prm, q, ok, fk):
    """All 8 branches for one DH target t (12,): q (8, 6) [rad], ok (8,) bool; returns #ok.

    Branch id b = 4 s + 2 w + e: shoulder s (theta1 = psi + phi + pi/2 for s = 0, psi - phi
    + pi/2 for s = 1), wrist w (theta5 = +acos for w = 0, -acos for w = 1), elbow e
    (theta3 = +acos for e = 0, -acos for e = 1). ``fk`` is (12,) scratch.
    """
    d1, a2, a3, d4, d5, d6 = prm[0], prm[1], prm[2], prm[3], prm[4], prm[5]
    eps_w, eps_s, eps_r = prm[42], prm[43], prm[44]
    r00, r01, r02 = t[0], t[1], t[2]
    r10, r11, r12 = t[3], t[4], t[5]
    r20, r21, r22 = t[6], t[7], t[8]
    px, py, pz = t[9], t[10], t[11]
    for b in range(8):
        ok[b] = False
    # wrist centre (origin of DH frame 5)
    p5x, p5y = px - d6 * r02, py - d6 * r12
    rxy2 = p5x * p5x + p5y * p5y
    if rxy2 < eps_s * eps_s or rxy2 < d4 * d4:
        return 0  # shoulder singularity or geometric invalidity (|d4| > |p5_xy|)
    psi = math.atan2(p5y, p5x)
    phi = math.acos(d4 / math.sqrt(rxy2))
    count = 0
    for s in range(2):
        th1 = _wrap(psi + phi + 0.5 * _PI if s == 0 else psi - phi + 0.5 * _PI)
        c1, s1 = math.cos(th1), math.sin(th1)
        c5v = (px * s1 - py * c1 - d4) / d6
        if c5v > 1.0 or c5v < -1.0:
            continue
        a5 = math.acos(c5v)
        for w in range(2):
            th5 = a5 if w == 0 else -a5
            s5 = math.sin(th5)
            c5 = c5v
            if abs(s5) < eps_w:
                continue  # wrist singularity: theta6 undetermined (numerical-stability rejection)
            th6 = math.atan2((-r01 * s1 + r11 * c1) / s5, (r00 * s1 - r10 * c1) / s5)
            c6, s6 = math.cos(th6), math.sin(th6)
            # origin and x axis of DH frame 4 in frame 0, then in frame 1
            wx = px - d6 * r02 + d5 * (s6 * r00 + c6 * r01)
            wy = py - d6 * r12 + d5 * (s6 * r10 + c6 * r11)
            wz = pz - d6 * r22 + d5 * (s6 * r20 + c6 * r21) - d1
            vx = c5 * (c6 * r00 - s6 * r01) - s5 * r02
            vy = c5 * (c6 * r10 - s6 * r11) - s5 * r12
            vz = c5 * (c6 * r20 - s6 * r21) - s5 * r22
            X, Y = c1 * wx + s1 * wy, wz
            th234 = math.atan2(vz, c1 * vx + s1 * vy)
            n2 = X * X + Y * Y
            c3 = (n2 - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)
            if c3 > 1.0 or c3 < -1.0 or n2 < eps_s * eps_s:
                continue  # geometric validity of Eq. 3.86
            a3c = math.acos(c3)
            for e in range(2):
                th3 = a3c if e == 0 else -a3c
                s3 = math.sin(th3)
                th2 = math.atan2(Y, X) - math.atan2(a3 * s3, a2 + a3 * c3)
                th4 = _wrap(th234 - th2 - th3)
                b = 4 * s + 2 * w + e
                q[b, 0], q[b, 1], q[b, 2] = th1, _wrap(th2), th3
                q[b, 3], q[b, 4], q[b, 5] = th4, th5, th6
                good = True
                for j in range(6):
                    if q[b, j] < prm[6 + j] or q[b, j] > prm[12 + j]:
                        good = False
                if good and eps_r > 0.0:
                    ur_fk_dh(q[b], prm, fk)
                    err = 0.0
                    for k in range(12):
                        err = max(err, abs(fk[k] - t[k]))
                    good = err <= eps_r
                ok[b] = good
                if good:
                    count += 1
    return count


@nb.njit(cache=True, parallel=True)
def ur_reach_counts(centers, rots, prm):
    """(B, P) int8: admissible branches per pose (all 8 branches + mask); no q is stored."""
    nb_, np_ = centers.shape[0], rots.shape[0]
    total = nb_ * np_
    out = np.zeros((nb_, np_), dtype=np.int8)
    nchunks = (total + CHUNK - 1) // CHUNK
    for ch in nb.prange(nchunks):
        t = np.empty(12)
        fk = np.empty(12)
        q = np.empty((8, 6))
        ok = np.empty(8, dtype=np.bool_)
        for i in range(ch * CHUNK, min(total, (ch + 1) * CHUNK)):
            b, p = i // np_, i % np_
            to_dh(rots[p], centers[b], prm, t, 18)
            out[b, p] = ur_ik_dh(t, prm, q, ok, fk)
    return out


@nb.njit(cache=True, parallel=True)
def ur_solve(centers, rots, prm):
    """q (B, P, 8, 6) [rad] and ok (B, P, 8) bool for every pose and branch."""
    nb_, np_ = centers.shape[0], rots.shape[0]
    total = nb_ * np_
    q = np.zeros((nb_, np_, 8, 6))
    ok = np.zeros((nb_, np_, 8), dtype=np.bool_)
    nchunks = (total + CHUNK - 1) // CHUNK
    for ch in nb.prange(nchunks):
        t = np.empty(12)
        fk = np.empty(12)
        for i in range(ch * CHUNK, min(total, (ch + 1) * CHUNK)):
            b, p = i // np_, i % np_
            to_dh(rots[p], centers[b], prm, t, 18)
            ur_ik_dh(t, prm, q[b, p], ok[b, p], fk)
    return q, ok


@nb.njit(cache=True, parallel=True)
def ur_solve_targets(targets, prm):
    """q (T, 8, 6), ok (T, 8) for (T, 12) DH targets (rotation row-major, translation)."""
    n = targets.shape[0]
    q = np.zeros((n, 8, 6))
    ok = np.zeros((n, 8), dtype=np.bool_)
    for i in nb.prange(n):
        fk = np.empty(12)
        ur_ik_dh(targets[i], prm, q[i], ok[i], fk)
    return q, ok
