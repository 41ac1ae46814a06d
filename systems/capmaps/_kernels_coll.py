"""Numba culling of the collision test (Eq. 3.93 with Sec. 3.3.10's bounding volumes).

For one link a and C configurations, :func:`cull_link` gathers the (configuration, point)
pairs that can lie within epsilon of link a: environment points (fixed in the base frame)
and the surface points of the links b paired with a (moving with b), each kept when it is
inside a's bounding ball and its mesh's bounding box, both grown by epsilon (a point
outside either is farther than epsilon from the link's mesh). Pairs of links whose balls
are farther apart than epsilon are skipped whole. The kept points are returned in a's mesh
frame, configuration-major, for one RDF batch. Two passes (count, then fill at prefix
offsets) make the output order deterministic.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, inline="always")
def _ball(X, c):
    return (X[0, 0] * c[0] + X[0, 1] * c[1] + X[0, 2] * c[2] + X[0, 3],
            X[1, 0] * c[0] + X[1, 1] * c[1] + X[1, 2] * c[2] + X[1, 3],
            X[2, 0] * c[0] + X[2, 1] * c[1] + X[2, 2] * c[2] + X[2, 3])


@nb.njit(cache=True)
def _scan(XL, XM, a, partners, ball_c, ball_r, box, pts, off, env, eps, c, out, start):
    """Count (out is None) or write the kept points of configuration c; returns the count."""
    ca = _ball(XL[c, a], ball_c[a])
    r2 = (ball_r[a] + eps) ** 2
    M = XM[c, a]
    n = 0
    for src in range(len(partners) + 1):
        Xb = XL[c, a]
        if src < len(partners):
            b = partners[src]
            Xb = XL[c, b]
            cb = _ball(Xb, ball_c[b])
            gap = np.sqrt((ca[0] - cb[0]) ** 2 + (ca[1] - cb[1]) ** 2 + (ca[2] - cb[2]) ** 2)
            if gap - ball_r[a] - ball_r[b] >= eps:
                continue
            lo, hi = off[b], off[b + 1]
        else:
            lo, hi = 0, env.shape[0]
        for i in range(lo, hi):
            if src < len(partners):
                p = _ball(Xb, (pts[i, 0], pts[i, 1], pts[i, 2]))
            else:
                p = (env[i, 0], env[i, 1], env[i, 2])
            dx, dy, dz = p[0] - ca[0], p[1] - ca[1], p[2] - ca[2]
            if dx * dx + dy * dy + dz * dz >= r2:
                continue
            # mesh frame: R^T (p - t), then the mesh's bounding box grown by eps
            ux, uy, uz = p[0] - M[0, 3], p[1] - M[1, 3], p[2] - M[2, 3]
            mx = M[0, 0] * ux + M[1, 0] * uy + M[2, 0] * uz
            my = M[0, 1] * ux + M[1, 1] * uy + M[2, 1] * uz
            mz = M[0, 2] * ux + M[1, 2] * uy + M[2, 2] * uz
            if (mx < box[a, 0, 0] - eps or mx > box[a, 1, 0] + eps or my < box[a, 0, 1] - eps
                    or my > box[a, 1, 1] + eps or mz < box[a, 0, 2] - eps
                    or mz > box[a, 1, 2] + eps):
                continue
            if out is not None:
                k = start + n
                out[k, 0], out[k, 1], out[k, 2] = mx, my, mz
            n += 1
    return n


@nb.njit(cache=True, parallel=True)
def cull_link(XL, XM, a, partners, ball_c, ball_r, box, pts, off, env, eps, skip):
    """Kept points of link a: (K,) configuration index and (K, 3) mesh-frame points [m].

    XL, XM: (C, L, 4, 4) link and mesh-frame poses in the base frame; partners: (J,) links
    whose surface points are tested against a; ball_c (L, 3) [m] ball centres in the link
    frames, ball_r (L,) [m]; box (L, 2, 3) [m] min / max corner of each mesh in its mesh
    frame; pts (S, 3) link-frame surface points of all links, link l's at rows
    off[l]:off[l+1]; env (M, 3) [m] environment points in the base frame; eps [m];
    skip (C,) bool: configurations already known to collide (nothing kept for them).
    """
    C = XL.shape[0]
    counts = np.zeros(C, dtype=np.int64)
    for c in nb.prange(C):
        if not skip[c]:
            counts[c] = _scan(XL, XM, a, partners, ball_c, ball_r, box, pts, off, env, eps, c,
                              None, 0)
    starts = np.zeros(C + 1, dtype=np.int64)
    for c in range(C):
        starts[c + 1] = starts[c] + counts[c]
    out = np.empty((starts[C], 3))
    cfg = np.empty(starts[C], dtype=np.int64)
    for c in nb.prange(C):
        if counts[c] == 0:
            continue
        _scan(XL, XM, a, partners, ball_c, ball_r, box, pts, off, env, eps, c, out, starts[c])
        for k in range(starts[c], starts[c + 1]):
            cfg[k] = c
    return cfg, out
