"""Numba culling of the collision test (Eq. 3.93 with Sec. 3.3.10's bounding volumes).

For one link a and C configurations, :func:`cull_link` gathers the (configuration, point)
pairs that can lie within epsilon of link a: environment points (fixed in the base frame)
and the surface points of the links b paired with a (moving with b), each kept when it is
inside a's bounding ball and its mesh's bounding box, both grown by epsilon (a point
outside either is farther than epsilon from the link's mesh). Pairs of links whose balls
are farther apart than epsilon are skipped whole. The kept points are returned in a's mesh
frame, configuration-major, for one RDF batch. Two passes (count, then fill at prefix
offsets) make the output order deterministic. The kernel is serial: one call is short
(milliseconds), and on a loaded machine the barrier of a parallel region, waiting for a
descheduled thread, cost 10-100 times the work (measured: 0.1 s per call with 2 threads
against 1-35 ms with one, load average 11 on 2 cores).
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, inline="always")
def _ball(X, c):
    return (X[0, 0] * c[0] + X[0, 1] * c[1] + X[0, 2] * c[2] + X[0, 3],
            X[1, 0] * c[0] + X[1, 1] * c[1] + X[1, 2] * c[2] + X[1, 3],
            X[2, 0] * c[0] + X[2, 1] * c[1] + X[2, 2] * c[2] + X[2, 3])


@nb.njit(cache=True, inline="always")
def _keep(p, ca, r2, M, box, a, eps, out, k):
    """Test point p (world) against link a's ball (centre ca, squared radius r2) and mesh box;
    write its mesh-frame coordinates to out[k] when kept (out may be None). Returns 0 or 1."""
    dx, dy, dz = p[0] - ca[0], p[1] - ca[1], p[2] - ca[2]
    if dx * dx + dy * dy + dz * dz >= r2:
        return 0
    # mesh frame: R^T (p - t), then the mesh's bounding box grown by eps
    ux, uy, uz = p[0] - M[0, 3], p[1] - M[1, 3], p[2] - M[2, 3]
    mx = M[0, 0] * ux + M[1, 0] * uy + M[2, 0] * uz
    my = M[0, 1] * ux + M[1, 1] * uy + M[2, 1] * uz
    mz = M[0, 2] * ux + M[1, 2] * uy + M[2, 2] * uz
    if (mx < box[a, 0, 0] - eps or mx > box[a, 1, 0] + eps or my < box[a, 0, 1] - eps
            or my > box[a, 1, 1] + eps or mz < box[a, 0, 2] - eps or mz > box[a, 1, 2] + eps):
        return 0
    if out is not None:
        out[k, 0], out[k, 1], out[k, 2] = mx, my, mz
    return 1


@nb.njit(cache=True)
def _scan(XL, XM, a, partners, ball_c, ball_r, box, pts, off, env, grid, cells, eps, c, out,
          start):
    """Count (out is None) or write the kept points of configuration c; returns the count.

    env (M, 3) sorted by grid cell; grid = (x0, y0, z0, h, nx, ny, nz) of the cells and
    cells (nx ny nz + 1,) the first env row of each cell (cell id (ix ny + iy) nz + iz).
    """
    ca = _ball(XL[c, a], ball_c[a])
    rr = ball_r[a] + eps
    r2 = rr * rr
    M = XM[c, a]
    n = 0
    for j in range(len(partners)):
        b = partners[j]
        Xb = XL[c, b]
        cb = _ball(Xb, ball_c[b])
        gap = np.sqrt((ca[0] - cb[0]) ** 2 + (ca[1] - cb[1]) ** 2 + (ca[2] - cb[2]) ** 2)
        if gap - ball_r[a] - ball_r[b] >= eps:
            continue
        for i in range(off[b], off[b + 1]):
            p = _ball(Xb, (pts[i, 0], pts[i, 1], pts[i, 2]))
            n += _keep(p, ca, r2, M, box, a, eps, out, start + n)
    if env.shape[0] == 0:
        return n
    h = grid[3]
    nx, ny, nz = int(grid[4]), int(grid[5]), int(grid[6])
    lo0 = max(0, int(np.floor((ca[0] - rr - grid[0]) / h)))
    hi0 = min(nx - 1, int(np.floor((ca[0] + rr - grid[0]) / h)))
    lo1 = max(0, int(np.floor((ca[1] - rr - grid[1]) / h)))
    hi1 = min(ny - 1, int(np.floor((ca[1] + rr - grid[1]) / h)))
    lo2 = max(0, int(np.floor((ca[2] - rr - grid[2]) / h)))
    hi2 = min(nz - 1, int(np.floor((ca[2] + rr - grid[2]) / h)))
    for ix in range(lo0, hi0 + 1):
        for iy in range(lo1, hi1 + 1):
            base = (ix * ny + iy) * nz
            for i in range(cells[base + lo2], cells[base + hi2 + 1] if hi2 >= lo2 else 0):
                p = (env[i, 0], env[i, 1], env[i, 2])
                n += _keep(p, ca, r2, M, box, a, eps, out, start + n)
    return n


@nb.njit(cache=True)
def cull_link(XL, XM, a, partners, ball_c, ball_r, box, pts, off, env, grid, cells, eps,
              skip):
    """Kept points of link a: (K,) configuration index and (K, 3) mesh-frame points [m].

    XL, XM: (C, L, 4, 4) link and mesh-frame poses in the base frame; partners: (J,) links
    whose surface points are tested against a; ball_c (L, 3) [m] ball centres in the link
    frames, ball_r (L,) [m]; box (L, 2, 3) [m] min / max corner of each mesh in its mesh
    frame; pts (S, 3) link-frame surface points of all links, link l's at rows
    off[l]:off[l+1]; env (M, 3) [m] environment points in the base frame, sorted by the
    cells of ``grid`` / ``cells`` (see :func:`_scan`, built by :func:`env_grid`); eps [m];
    skip (C,) bool: configurations already known to collide (nothing kept for them).
    """
    C = XL.shape[0]
    counts = np.zeros(C, dtype=np.int64)
    for c in range(C):
        if not skip[c]:
            counts[c] = _scan(XL, XM, a, partners, ball_c, ball_r, box, pts, off, env, grid,
                              cells, eps, c, None, 0)
    starts = np.zeros(C + 1, dtype=np.int64)
    for c in range(C):
        starts[c + 1] = starts[c] + counts[c]
    out = np.empty((starts[C], 3))
    cfg = np.empty(starts[C], dtype=np.int64)
    for c in range(C):
        if counts[c] == 0:
            continue
        _scan(XL, XM, a, partners, ball_c, ball_r, box, pts, off, env, grid, cells, eps, c,
              out, starts[c])
        for k in range(starts[c], starts[c + 1]):
            cfg[k] = c
    return cfg, out


def env_grid(points: np.ndarray, cell: float = 0.05, max_cells: int = 1 << 21
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sort environment points (M, 3) [m] into a uniform grid of ``cell`` [m] (grown so that
    at most ``max_cells`` cells exist): (sorted points, grid (7,), cells (n + 1,))."""
    if len(points) == 0:
        return np.zeros((0, 3)), np.array([0.0, 0.0, 0.0, 1.0, 1, 1, 1]), np.zeros(2, np.int64)
    lo = points.min(axis=0) - 1e-9
    ext = points.max(axis=0) + 1e-9 - lo
    h = max(cell, float(np.cbrt(np.prod(np.maximum(ext, cell)) / max_cells)))
    n = np.maximum(1, np.ceil(ext / h).astype(np.int64))
    idx = np.minimum(((points - lo) / h).astype(np.int64), n - 1)
    lin = (idx[:, 0] * n[1] + idx[:, 1]) * n[2] + idx[:, 2]
    order = np.argsort(lin, kind="stable")
    cells = np.searchsorted(lin[order], np.arange(int(np.prod(n)) + 1)).astype(np.int64)
    grid = np.array([lo[0], lo[1], lo[2], h, n[0], n[1], n[2]], dtype=np.float64)
    return np.ascontiguousarray(points[order]), grid, cells
