"""Numba kernels of the UR closed-form IK (all 8 branches + the mask of Eq. 3.85-3.86).

The math is :mod:`.ik_ur`'s (see its docstring for the derivation and the branch ids); this
module only holds the compiled loops. Kernels run ``parallel=True`` with ``prange`` over
chunks of poses (``ur_solve_rows``, the build's kernel: over voxels); every pose writes its
own output slots, so the results do not depend on the thread count or the batching.

``prm`` (float64, 45 values): dh (6) | q_lower (6) | q_upper (6) | A (12: rotation row-major,
then translation, of X_dh0_model, the model base in the DH base) | C (12: X_tool_dh6, the DH
flange in the model tool frame) | eps_wrist, eps_shoulder, eps_residual (see ik_ur).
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

_PI = math.pi
_TWO_PI = 2.0 * math.pi
CHUNK = 512  # poses per parallel work item


@nb.njit(cache=True)
def ur_fk_dh(q, dh, out):
    """DH forward kinematics (standard DH, alpha = pi/2, 0, 0, pi/2, -pi/2, 0) into out (12,).

    out = rotation (row-major, 9) then translation (3) of DH frame 6 in DH frame 0.
    """
    cs = np.empty((6, 2))
    for i in range(6):
        cs[i, 0], cs[i, 1] = math.cos(q[i]), math.sin(q[i])
    ur_fk_dh_cs(cs, dh, out)


@nb.njit(cache=True)
def ur_fk_dh_cs(cs, dh, out):
    """:func:`ur_fk_dh` from the joints' (cos, sin) pairs cs (6, 2) (no trigonometry)."""
    d = (dh[0], 0.0, 0.0, dh[3], dh[4], dh[5])
    a = (0.0, dh[1], dh[2], 0.0, 0.0, 0.0)
    sa = (1.0, 0.0, 0.0, 1.0, -1.0, 0.0)
    ca = (0.0, 1.0, 1.0, 0.0, 0.0, 1.0)
    m00, m01, m02, m03 = 1.0, 0.0, 0.0, 0.0
    m10, m11, m12, m13 = 0.0, 1.0, 0.0, 0.0
    m20, m21, m22, m23 = 0.0, 0.0, 1.0, 0.0
    for i in range(6):
        ct, st = cs[i, 0], cs[i, 1]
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
def limits_trivial(prm):
    """True when every joint's limits contain [-pi, pi]: principal angles always pass."""
    for j in range(6):
        if prm[6 + j] > -_PI or prm[12 + j] < _PI:
            return False
    return True


@nb.njit(cache=True)
def ur_ik_dh(t, prm, q, ok, fk, cs, need_q):
    """All 8 branches for one DH target t (12,): q (8, 6) [rad], ok (8,) bool; returns #ok.

    Branch id b = 4 s + 2 w + e: shoulder s (theta1 = psi + phi + pi/2 for s = 0, psi - phi
    + pi/2 for s = 1), wrist w (theta5 = +acos for w = 0, -acos for w = 1), elbow e
    (theta3 = +acos for e = 0, -acos for e = 1). ``fk`` (12,) and ``cs`` (6, 2) are scratch.

    The branches are solved as (cos, sin) pairs, with square roots and complex products
    only (theta2 = arg(X + iY) - arg(a2 + a3 c3 + i a3 s3), theta4 = theta234 - theta2 -
    theta3); the angles, in (-pi, pi], are taken with atan2 only when ``need_q`` (q is
    written) or when some joint's limits are narrower than [-pi, pi] (the limit test needs
    them). The residual check's FK uses the pairs directly. When the limits are trivial the
    angles of a branch are taken only once it passed the residual check (q of rejected
    branches is then left unwritten); otherwise before, for the limit test.
    """
    d1, a2, a3, d4, d5, d6 = prm[0], prm[1], prm[2], prm[3], prm[4], prm[5]
    eps_w, eps_s, eps_r = prm[42], prm[43], prm[44]
    angles_first = not limits_trivial(prm)  # the limit test needs the angles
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
    rxy = math.sqrt(rxy2)
    cps, sps = p5x / rxy, p5y / rxy  # e^{i psi}
    cph = d4 / rxy
    sph = math.sqrt(max(0.0, 1.0 - cph * cph))  # e^{i phi}, phi in [0, pi]
    count = 0
    for s in range(2):
        sg = 1.0 if s == 0 else -1.0
        zr, zi = cps * cph - sg * sps * sph, sps * cph + sg * cps * sph  # e^{i (psi +- phi)}
        c1, s1 = -zi, zr  # theta1 = psi +- phi + pi/2
        q1 = math.nan  # atan2(s1, c1), taken once per shoulder branch when first needed
        c5 = (px * s1 - py * c1 - d4) / d6
        if c5 > 1.0 or c5 < -1.0:
            continue
        s5a = math.sqrt(max(0.0, 1.0 - c5 * c5))
        if s5a < eps_w:
            continue  # wrist singularity: theta6 undetermined (numerical-stability rejection)
        A6, B6 = -r01 * s1 + r11 * c1, r00 * s1 - r10 * c1  # s5 (sin theta6, cos theta6)
        n6 = math.sqrt(A6 * A6 + B6 * B6)
        if n6 < eps_w:
            continue
        for w in range(2):
            s5 = s5a if w == 0 else -s5a
            c6, s6 = B6 / n6, A6 / n6
            if w == 1:
                c6, s6 = -c6, -s6
            q5 = math.nan  # atan2 of (s5, c5) and (s6, c6): once per wrist branch
            q6 = math.nan
            # origin and x axis of DH frame 4 in frame 0, then in frame 1
            wx = px - d6 * r02 + d5 * (s6 * r00 + c6 * r01)
            wy = py - d6 * r12 + d5 * (s6 * r10 + c6 * r11)
            wz = pz - d6 * r22 + d5 * (s6 * r20 + c6 * r21) - d1
            vx = c5 * (c6 * r00 - s6 * r01) - s5 * r02
            vy = c5 * (c6 * r10 - s6 * r11) - s5 * r12
            vz = c5 * (c6 * r20 - s6 * r21) - s5 * r22
            X, Y = c1 * wx + s1 * wy, wz
            h234 = c1 * vx + s1 * vy
            n2 = X * X + Y * Y
            c3 = (n2 - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)
            if c3 > 1.0 or c3 < -1.0 or n2 < eps_s * eps_s:
                continue  # geometric validity of Eq. 3.86
            s3a = math.sqrt(max(0.0, 1.0 - c3 * c3))
            nn = math.sqrt(n2)
            ux, uy = X / nn, Y / nn
            n4 = math.sqrt(h234 * h234 + vz * vz)
            g0, g1 = h234 / n4, vz / n4  # e^{i theta234}
            for e in range(2):
                s3 = s3a if e == 0 else -s3a
                m2 = math.sqrt((a2 + a3 * c3) ** 2 + (a3 * s3) ** 2)
                vx2, vy2 = (a2 + a3 * c3) / m2, a3 * s3 / m2
                c2, s2 = ux * vx2 + uy * vy2, uy * vx2 - ux * vy2
                f0, f1 = c2 * c3 - s2 * s3, s2 * c3 + c2 * s3  # e^{i (theta2 + theta3)}
                c4, s4 = g0 * f0 + g1 * f1, g1 * f0 - g0 * f1
                cs[0, 0], cs[0, 1] = c1, s1
                cs[1, 0], cs[1, 1] = c2, s2
                cs[2, 0], cs[2, 1] = c3, s3
                cs[3, 0], cs[3, 1] = c4, s4
                cs[4, 0], cs[4, 1] = c5, s5
                cs[5, 0], cs[5, 1] = c6, s6
                b = 4 * s + 2 * w + e
                good = True
                if angles_first:
                    for j in range(6):
                        q[b, j] = math.atan2(cs[j, 1], cs[j, 0])
                        if q[b, j] < prm[6 + j] or q[b, j] > prm[12 + j]:
                            good = False
                if good and eps_r > 0.0:
                    ur_fk_dh_cs(cs, prm, fk)
                    err = 0.0
                    for k in range(12):
                        err = max(err, abs(fk[k] - t[k]))
                    good = err <= eps_r
                if good and need_q and not angles_first:
                    # the same atan2 of the same pairs as the loop above (bit-identical);
                    # joints 1, 5, 6 are shared by the branches of one shoulder / wrist
                    if math.isnan(q1):
                        q1 = math.atan2(s1, c1)
                    if math.isnan(q5):
                        q5, q6 = math.atan2(s5, c5), math.atan2(s6, c6)
                    q[b, 0], q[b, 4], q[b, 5] = q1, q5, q6
                    q[b, 1] = math.atan2(s2, c2)
                    q[b, 2] = math.atan2(s3, c3)
                    q[b, 3] = math.atan2(s4, c4)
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
        cs = np.empty((6, 2))
        q = np.empty((8, 6))
        ok = np.empty(8, dtype=np.bool_)
        for i in range(ch * CHUNK, min(total, (ch + 1) * CHUNK)):
            b, p = i // np_, i % np_
            to_dh(rots[p], centers[b], prm, t, 18)
            out[b, p] = ur_ik_dh(t, prm, q, ok, fk, cs, False)
    return out


@nb.njit(cache=True, parallel=True)
def ur_solve(centers, rots, prm):
    """q (B, P, 8, 6) [rad] and ok (B, P, 8) bool for every pose and branch.

    q is left unwritten (uninitialised) where ok is False: the caller keeps the ok rows.
    """
    nb_, np_ = centers.shape[0], rots.shape[0]
    total = nb_ * np_
    q = np.empty((nb_, np_, 8, 6))
    ok = np.zeros((nb_, np_, 8), dtype=np.bool_)
    nchunks = (total + CHUNK - 1) // CHUNK
    for ch in nb.prange(nchunks):
        t = np.empty(12)
        fk = np.empty(12)
        cs = np.empty((6, 2))
        for i in range(ch * CHUNK, min(total, (ch + 1) * CHUNK)):
            b, p = i // np_, i % np_
            to_dh(rots[p], centers[b], prm, t, 18)
            ur_ik_dh(t, prm, q[b, p], ok[b, p], fk, cs, True)
    return q, ok


@nb.njit(cache=True, parallel=True)
def ur_solve_targets(targets, prm):
    """q (T, 8, 6), ok (T, 8) for (T, 12) DH targets (rotation row-major, translation)."""
    n = targets.shape[0]
    q = np.zeros((n, 8, 6))
    ok = np.zeros((n, 8), dtype=np.bool_)
    for i in nb.prange(n):
        fk = np.empty(12)
        cs = np.empty((6, 2))
        ur_ik_dh(targets[i], prm, q[i], ok[i], fk, cs, True)
    return q, ok


@nb.njit(cache=True)
def _dh_rotation_parts(rots, prm):
    """The voxel-independent part of :func:`to_dh` (offset 18) for every rotation (P, 3, 3).

    Returns rot_dh (P, 9), the DH target rotation row-major, and pos_dh (P, 3), the term
    (A_R rot)_i . C_t of its translation; t[9 + i] = pos_dh[i] + (A_R c)_i + A_t[i] in
    to_dh's order of operations.
    """
    n = rots.shape[0]
    rot_dh = np.empty((n, 9))
    pos_dh = np.empty((n, 3))
    for p in range(n):
        rot = rots[p]
        for i in range(3):
            a0, a1, a2 = prm[18 + 3 * i], prm[19 + 3 * i], prm[20 + 3 * i]
            r0 = a0 * rot[0, 0] + a1 * rot[1, 0] + a2 * rot[2, 0]
            r1 = a0 * rot[0, 1] + a1 * rot[1, 1] + a2 * rot[2, 1]
            r2 = a0 * rot[0, 2] + a1 * rot[1, 2] + a2 * rot[2, 2]
            for j in range(3):
                rot_dh[p, 3 * i + j] = r0 * prm[30 + j] + r1 * prm[33 + j] + r2 * prm[36 + j]
            pos_dh[p, i] = r0 * prm[39] + r1 * prm[40] + r2 * prm[41]
    return rot_dh, pos_dh


@nb.njit(cache=True, parallel=True)
def ur_solve_rows(centers, rots, prm):
    """The admissible solutions of every pose, gathered in the kernel (no (B, P, 8, 6) array).

    Returns reachable (B, P) bool (pose p of voxel b has >= 1 admissible branch), counts (B,)
    int64 (admissible solutions per voxel), pose (S,) int32, branch (S,) int16 and q (S, 6)
    [rad], the rows in (voxel, pose, branch) order: exactly ``np.nonzero(ok)`` of
    :func:`ur_solve`'s mask and ``q[ok]`` (the same per-pose code writes the same values).

    One pass: prange over voxels, each writing its rows compactly at its own offset b * P * 8
    of an uninitialised worst-case buffer (only the pages written are touched), then a
    parallel copy to the prefix-summed offsets.
    """
    nb_, np_ = centers.shape[0], rots.shape[0]
    stride = np_ * 8
    rot_dh, pos_dh = _dh_rotation_parts(rots, prm)
    reachable = np.zeros((nb_, np_), dtype=np.bool_)
    counts = np.zeros(nb_, dtype=np.int64)
    buf_q = np.empty((nb_ * stride, 6))
    buf_pk = np.empty(nb_ * stride, dtype=np.int32)
    for b in nb.prange(nb_):
        t = np.empty(12)
        fk = np.empty(12)
        cs = np.empty((6, 2))
        q8 = np.empty((8, 6))
        ok8 = np.empty(8, dtype=np.bool_)
        base, n = b * stride, 0
        c = centers[b]
        pc0 = prm[18] * c[0] + prm[19] * c[1] + prm[20] * c[2]  # row i of A_R @ c
        pc1 = prm[21] * c[0] + prm[22] * c[1] + prm[23] * c[2]
        pc2 = prm[24] * c[0] + prm[25] * c[1] + prm[26] * c[2]
        for p in range(np_):
            for k in range(9):
                t[k] = rot_dh[p, k]
            # to_dh's t[9 + i], the same operations in the same order (bit-identical)
            t[9] = pos_dh[p, 0] + pc0 + prm[27]
            t[10] = pos_dh[p, 1] + pc1 + prm[28]
            t[11] = pos_dh[p, 2] + pc2 + prm[29]
            if ur_ik_dh(t, prm, q8, ok8, fk, cs, True) == 0:
                continue
            reachable[b, p] = True
            for k in range(8):
                if ok8[k]:
                    for j in range(6):
                        buf_q[base + n, j] = q8[k, j]
                    buf_pk[base + n] = 8 * p + k
                    n += 1
        counts[b] = n
    offsets = np.zeros(nb_ + 1, dtype=np.int64)
    for b in range(nb_):
        offsets[b + 1] = offsets[b] + counts[b]
    n_sol = offsets[nb_]
    q = np.empty((n_sol, 6))
    pose = np.empty(n_sol, dtype=np.int32)
    branch = np.empty(n_sol, dtype=np.int16)
    for b in nb.prange(nb_):
        src, dst = b * stride, offsets[b]
        for i in range(counts[b]):
            for j in range(6):
                q[dst + i, j] = buf_q[src + i, j]
            pk = buf_pk[src + i]
            pose[dst + i] = pk // 8
            branch[dst + i] = pk % 8
    return reachable, counts, pose, branch, q
