"""Fused numba kernel of the culled per-link minimum query (thesis Sec. 3.3.10; Eq. 3.29,
3.32, 3.35-3.40, 3.53, 3.71-3.73).

One compiled pass does what :meth:`~.robot.RobotRdf.link_minima` otherwise does in a dozen
numpy passes with (L, M) temporaries: for every point of a cloud (world frame of the robot)

1. the robot-wide world box test, then per link l the normalised mesh-frame coordinates
   x = (R_l^T (p - t_l) - c_l) / s_l (Eq. 3.35, 3.73) and the culling ball and box tests
   (grown by g = cutoff + CULL_SLACK) and the point mask;
2. for the surviving (link, point) pairs a lower bound of the fitted field: the signed
   distance to the link's culling ball (it contains the mesh, so it bounds the mesh's signed
   distance from below) minus ``slack`` (the fit's error; PRUNE_SLACK as in the numpy path);
3. per link, best-first branch and bound: the pair of smallest bound is evaluated, then only
   the pairs whose bound does not exceed the best value so far, in increasing bound order,
   stopping at the first bound above it. The value of a pair is the order-N tensor-product
   Bernstein field (Eq. 3.30-3.32, 3.53) at x inside the unit ball, and outside its C^1
   spherical extension f(pi(x)) + d + (g_n - 1) tau (1 - exp(-d / tau)) with pi(x) = x / |x|,
   d = |x| - 1 and g_n the normal derivative at pi(x) (Eq. 3.37-3.40 with the blending of
   :mod:`.projection`); in metres s_l f_hat (Eq. 3.36).

The per-link minimum is the smallest value <= cutoff, ties to the lowest point index (as
``argmin`` over the dense query of :meth:`~.robot.RobotRdf.query`). The contraction is
ordered so that every inner loop runs over contiguous memory without reductions (z, then y,
then x; Eq. 3.75), which compiles to vector code without ``fastmath``.

Only the dense Bernstein fields with the spherical extension are compiled here; CP fields and
the ellipsoidal extension use the numpy path (:mod:`.fast`). ``AVAILABLE`` is False when numba
is not importable (the numpy path is then used throughout).

Compilation: the first call in a process compiles (about 2 s) unless numba's on-disk cache
holds the kernel (``cache=True``: ``__pycache__`` beside this file, else numba's user-wide
cache directory, or ``NUMBA_CACHE_DIR``); where no cache location is writable the kernel is
compiled in memory only.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from scipy.special import comb

from .bernstein import derivative_matrix
from .training import D_MAX, D_MIN

__all__ = ["AVAILABLE", "KernelData", "link_minima_kernel", "prepare"]

_SPAN = D_MAX - D_MIN

try:  # pragma: no cover - exercised through AVAILABLE
    import numba
except ImportError:  # pragma: no cover
    numba = None

AVAILABLE = numba is not None


def _jit(fn: Any) -> Any:
    """``numba.njit(cache=True)``, in-memory only where no cache directory is writable."""
    if numba is None:  # pragma: no cover
        return None
    try:
        return numba.njit(cache=True, fastmath=False, nogil=True)(fn)
    except RuntimeError:  # pragma: no cover - "cannot cache function ...: no locator"
        warnings.warn("numba cannot cache the RDF kernel (no writable cache directory; set "
                      "NUMBA_CACHE_DIR): it is compiled in every process", stacklevel=2)
        return numba.njit(cache=False, fastmath=False, nogil=True)(fn)


class KernelData:
    """Static per-robot arrays of the kernel, built once from an :class:`~.link.SdfBatch`.

    ``wt`` (L, N, N^2): the padded weights W_ijk (Eq. 3.30) as ``wt[l, k, j N + i]``; ``order``
    (L,); ``comb`` (N + 1, N): C(o - 1, n); ``dmat`` (N + 1, N, N): the derivative matrices D
    of every order (Phi' = Phi D, :func:`~.bernstein.derivative_matrix`) / (d_max - d_min).
    """

    def __init__(self, weights: np.ndarray, orders: np.ndarray) -> None:
        w = np.asarray(weights, float)
        L, n = w.shape[0], w.shape[1]
        self.wt = np.ascontiguousarray(w.transpose(0, 3, 2, 1).reshape(L, n, n * n))
        self.order = np.asarray(orders, np.int64).copy()
        self.comb = np.zeros((n + 1, n))
        self.dmat = np.zeros((n + 1, n, n))
        for o in range(1, n + 1):
            self.comb[o, :o] = comb(o - 1, np.arange(o))
            self.dmat[o, :o, :o] = derivative_matrix(o) / _SPAN


def prepare(weights: np.ndarray, orders: np.ndarray) -> KernelData:
    """:class:`KernelData` of padded dense weights (L, N, N, N) and link orders (L,)."""
    return KernelData(weights, orders)


def _pair_value(wt: np.ndarray, li: int, o: int, cmb: np.ndarray, dmt: np.ndarray,
                tau: float, x0: float, x1: float, x2: float, r2: float, b: np.ndarray,
                db: np.ndarray, tp: np.ndarray, a: np.ndarray, c: np.ndarray) -> float:
    """f_hat of link li at normalised x (Eq. 3.30-3.32 inside the unit ball; outside the C^1
    spherical extension of Eq. 3.37-3.40, which needs the normal derivative at pi(x)).

    Contraction z, then y, then x (Eq. 3.75) over ``wt[li, k, j N + i]`` = W_ijk, every inner
    loop contiguous and free of reductions. Scratch: b, db (3, N) bases and derivatives,
    tp (6, N), a (2, N^2), c (3, N); rows of 2-D arrays are indexed, never sliced (a view
    costs reference counting in the innermost loop)."""
    nn = b.shape[1]
    nn2 = nn * nn
    outside = r2 > 1.0
    r = 1.0
    if outside:
        r = np.sqrt(r2)
        x0 = x0 / r
        x1 = x1 / r
        x2 = x2 / r
    t0 = (x0 - D_MIN) / _SPAN
    t1 = (x1 - D_MIN) / _SPAN
    t2 = (x2 - D_MIN) / _SPAN
    s0 = 1.0 - t0
    s1 = 1.0 - t1
    s2 = 1.0 - t2
    # the order-o bases (Eq. 3.32) of the three axes, C(o-1, n) t^n (1 - t)^(o-1-n) as in
    # fast.basis0, from power tables (tp[0:3]: t^n, tp[3:6]: (1 - t)^n)
    for ax in range(6):
        tp[ax, 0] = 1.0
    for n in range(1, o):
        tp[0, n] = tp[0, n - 1] * t0
        tp[1, n] = tp[1, n - 1] * t1
        tp[2, n] = tp[2, n - 1] * t2
        tp[3, n] = tp[3, n - 1] * s0
        tp[4, n] = tp[4, n - 1] * s1
        tp[5, n] = tp[5, n - 1] * s2
    for n in range(o):
        cn = cmb[o, n]
        m = o - 1 - n
        b[0, n] = tp[0, n] * tp[3, m] * cn
        b[1, n] = tp[1, n] * tp[4, m] * cn
        b[2, n] = tp[2, n] * tp[5, m] * cn
    for n in range(o, nn):
        b[0, n] = 0.0
        b[1, n] = 0.0
        b[2, n] = 0.0
    if not outside:
        for q in range(nn2):
            a[0, q] = 0.0
        for k in range(o):
            ck = b[2, k]
            for q in range(nn2):
                a[0, q] += wt[li, k, q] * ck
        for i in range(nn):
            c[0, i] = 0.0
        for j in range(o):
            cj = b[1, j]
            for i in range(nn):
                c[0, i] += a[0, j * nn + i] * cj
        v = 0.0
        for i in range(o):
            v += c[0, i] * b[0, i]
        return v
    # outside: value and gradient at pi(x), d Phi / dx = Phi D / (d_max - d_min)
    for ax in range(3):
        for m in range(nn):
            db[ax, m] = 0.0
    for n in range(o):
        b0n, b1n, b2n = b[0, n], b[1, n], b[2, n]
        for m in range(o):
            dnm = dmt[o, n, m]
            db[0, m] += b0n * dnm
            db[1, m] += b1n * dnm
            db[2, m] += b2n * dnm
    for q in range(nn2):
        a[0, q] = 0.0
        a[1, q] = 0.0
    for k in range(o):
        ck = b[2, k]
        dk = db[2, k]
        for q in range(nn2):
            w = wt[li, k, q]
            a[0, q] += w * ck
            a[1, q] += w * dk
    for i in range(nn):
        c[0, i] = 0.0
        c[1, i] = 0.0
        c[2, i] = 0.0
    for j in range(o):
        cj = b[1, j]
        dj = db[1, j]
        for i in range(nn):
            aj = a[0, j * nn + i]
            c[0, i] += aj * cj
            c[1, i] += aj * dj
            c[2, i] += a[1, j * nn + i] * cj
    v = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    for i in range(o):
        v += c[0, i] * b[0, i]
        gx += c[0, i] * db[0, i]
        gy += c[1, i] * b[0, i]
        gz += c[2, i] * b[0, i]
    dd = r - 1.0
    if tau > 0:
        gn = x0 * gx + x1 * gy + x2 * gz  # normal derivative at pi(x)
        beta = tau * (1.0 - np.exp(-dd / tau))
        return v + dd + (gn - 1.0) * beta
    return v + dd  # Eq. (3.40)


def _pair_full(wt: np.ndarray, li: int, o: int, cmb: np.ndarray, dmt: np.ndarray,
               tau: float, x0: float, x1: float, x2: float, b: np.ndarray, g: np.ndarray
               ) -> float:
    """f_hat and grad_x f_hat (into g (3,)) of link li at normalised x, extended outside the
    unit ball (Eq. 3.53-3.56 inside; outside Eq. 3.37-3.40, 3.60-3.62 with the C^1 blending:
    needs the Hessian at pi(x)), as :meth:`~.fast.PairEvaluator.evaluate_x`. Only evaluated at
    the per-link winners. Scratch b (9, N) bases (rows 3 d + axis: derivative d of the axis),
    a (3, N^2) and c (6, N) are allocated here (called at most L times per query)."""
    nn = b.shape[1]
    nn2 = nn * nn
    r2 = x0 * x0 + x1 * x1 + x2 * x2
    outside = r2 > 1.0
    r = 1.0
    if outside:
        r = np.sqrt(r2)
        x0 = x0 / r
        x1 = x1 / r
        x2 = x2 / r
    ts = ((x0 - D_MIN) / _SPAN, (x1 - D_MIN) / _SPAN, (x2 - D_MIN) / _SPAN)
    for ax in range(3):
        t = ts[ax]
        sx = 1.0 - t
        for n in range(nn):
            b[ax, n] = 0.0
        for n in range(o):
            pt = 1.0
            for _ in range(n):
                pt *= t
            ps = 1.0
            for _ in range(o - 1 - n):
                ps *= sx
            b[ax, n] = pt * ps * cmb[o, n]
    for d in range(1, 3):  # Phi^(d) = Phi^(d-1) D / (d_max - d_min)
        for ax in range(3):
            for m in range(nn):
                acc = 0.0
                for n in range(o):
                    acc += b[3 * (d - 1) + ax, n] * dmt[o, n, m]
                b[3 * d + ax, m] = acc
    a = np.zeros((3, nn2))
    for k in range(o):
        for q in range(nn2):
            w = wt[li, k, q]
            a[0, q] += w * b[2, k]
            a[1, q] += w * b[5, k]
            a[2, q] += w * b[8, k]
    c = np.zeros((6, nn))
    for j in range(o):
        for i in range(nn):
            a0 = a[0, j * nn + i]
            a1 = a[1, j * nn + i]
            c[0, i] += a0 * b[1, j]
            c[1, i] += a0 * b[4, j]
            c[2, i] += a0 * b[7, j]
            c[3, i] += a1 * b[1, j]
            c[4, i] += a1 * b[4, j]
            c[5, i] += a[2, j * nn + i] * b[1, j]
    v = gx = gy = gz = hxx = hxy = hyy = hxz = hyz = hzz = 0.0
    for i in range(o):
        bx, dbx, d2bx = b[0, i], b[3, i], b[6, i]
        v += c[0, i] * bx
        gx += c[0, i] * dbx
        hxx += c[0, i] * d2bx
        gy += c[1, i] * bx
        hxy += c[1, i] * dbx
        hyy += c[2, i] * bx
        gz += c[3, i] * bx
        hxz += c[3, i] * dbx
        hyz += c[4, i] * bx
        hzz += c[5, i] * bx
    if not outside:
        g[0], g[1], g[2] = gx, gy, gz
        return v
    d = r - 1.0
    gn = x0 * gx + x1 * gy + x2 * gz  # normal derivative g(pi)
    if tau > 0:
        e = np.exp(-d / tau)
        beta = tau * (1.0 - e)
        # grad g_n = H n + (I - n n^T) grad (unit ball); inner = grad + beta grad g_n
        i0 = gx + beta * (hxx * x0 + hxy * x1 + hxz * x2 + (gx - x0 * gn))
        i1 = gy + beta * (hxy * x0 + hyy * x1 + hyz * x2 + (gy - x1 * gn))
        i2 = gz + beta * (hxz * x0 + hyz * x1 + hzz * x2 + (gz - x2 * gn))
        ni = x0 * i0 + x1 * i1 + x2 * i2
        f = 1.0 + (gn - 1.0) * e
        g[0] = (i0 - x0 * ni) / r + f * x0
        g[1] = (i1 - x1 * ni) / r + f * x1
        g[2] = (i2 - x2 * ni) / r + f * x2
        return v + d + (gn - 1.0) * beta
    g[0] = (gx - x0 * gn) / r + x0  # Eq. (3.62)
    g[1] = (gy - x1 * gn) / r + x1
    g[2] = (gz - x2 * gn) / r + x2
    return v + d  # Eq. (3.40)


def _sift_down(heap: np.ndarray, key: np.ndarray, h: int, n: int) -> None:
    """Restore the min-heap property (by ``key``) below position h of heap[:n]."""
    kh, vh = key[h], heap[h]
    while True:
        c = 2 * h + 1
        if c >= n:
            break
        if c + 1 < n and key[c + 1] < key[c]:
            c += 1
        if key[c] >= kh:
            break
        key[h] = key[c]
        heap[h] = heap[c]
        h = c
    key[h] = kh
    heap[h] = vh


def _kernel(p: np.ndarray, mid: np.ndarray, half: np.ndarray, at: np.ndarray, bt: np.ndarray,
            bh: np.ndarray, reach2: np.ndarray, scales: np.ndarray, c_rad: np.ndarray,
            mask: np.ndarray, use_mask: bool, cut: float, slack: float,
            wt: np.ndarray, order: np.ndarray, cmb: np.ndarray, dmt: np.ndarray, tau: float,
            best_v: np.ndarray, best_i: np.ndarray, best_x: np.ndarray, best_g: np.ndarray
            ) -> int:
    n_p = p.shape[0]
    n_l = order.shape[0]
    nn = wt.shape[1]
    # 1. the robot-wide world box (branch-free compaction: the tests are unpredictable)
    sel = np.empty(n_p, np.int64)
    m = 0
    for i in range(n_p):
        ok = ((abs(p[i, 0] - mid[0]) <= half[0]) & (abs(p[i, 1] - mid[1]) <= half[1])
              & (abs(p[i, 2] - mid[2]) <= half[2]))
        sel[m] = i
        m += 1 if ok else 0
    # 2. per link the box, ball and mask tests, and the lower bound of each candidate
    cnt = np.zeros(n_l, np.int64)
    cp = np.empty((n_l, m), np.int64)
    cb = np.empty((n_l, m))
    arg = np.zeros(n_l, np.int64)
    for li in range(n_l):
        a00, a01, a02, b0 = at[0, li, 0], at[0, li, 1], at[0, li, 2], bt[0, li]
        a10, a11, a12, b1 = at[1, li, 0], at[1, li, 1], at[1, li, 2], bt[1, li]
        a20, a21, a22, b2 = at[2, li, 0], at[2, li, 1], at[2, li, 2], bt[2, li]
        h0, h1, h2, rr = bh[li, 0], bh[li, 1], bh[li, 2], reach2[li]
        k = 0
        for s in range(m):
            i = sel[s]
            p0, p1, p2 = p[i, 0], p[i, 1], p[i, 2]
            y0 = a00 * p0 + a01 * p1 + a02 * p2 - b0
            y1 = a10 * p0 + a11 * p1 + a12 * p2 - b1
            y2 = a20 * p0 + a21 * p1 + a22 * p2 - b2
            r2 = y0 * y0 + y1 * y1 + y2 * y2
            ok = ((abs(y0) <= h0) & (abs(y1) <= h1) & (abs(y2) <= h2) & (r2 <= rr))
            if use_mask:
                ok = ok & mask[li, i]
            cp[li, k] = i
            k += 1 if ok else 0
        cnt[li] = k
        sl, cr = scales[li], c_rad[li]
        low = np.inf
        for t in range(k):
            i = cp[li, t]
            p0, p1, p2 = p[i, 0], p[i, 1], p[i, 2]
            y0 = a00 * p0 + a01 * p1 + a02 * p2 - b0
            y1 = a10 * p0 + a11 * p1 + a12 * p2 - b1
            y2 = a20 * p0 + a21 * p1 + a22 * p2 - b2
            r2 = y0 * y0 + y1 * y1 + y2 * y2
            # the signed distance to the culling ball [m] (it contains the mesh) less the
            # fit's error (the box is not used here: beyond the unit ball the extension
            # undercuts the distance to the box by up to 3 cm, see the tests)
            b = np.sqrt(r2) * sl - cr - slack
            cb[li, t] = b
            if b < low:
                low = b
                arg[li] = t
    # 3. best-first branch and bound per link
    b = np.zeros((3, nn))
    db = np.zeros((3, nn))
    tp = np.zeros((6, nn))
    a = np.zeros((2, nn * nn))
    c = np.zeros((3, nn))
    heap = np.empty(m, np.int64)
    bf = np.zeros((9, nn))
    g3 = np.zeros(3)
    key = np.empty(m)
    evals = 0
    for li in range(n_l):
        best_v[li] = np.inf
        best_i[li] = -1
        n = cnt[li]
        if n == 0:
            continue
        o = order[li]
        # the candidate of smallest bound first; then a binary min-heap (by bound) of those
        # that can still win, popped until its top exceeds the best value
        bv = cut
        bi = n_p
        nh = 1
        heap[0] = arg[li]
        key[0] = cb[li, arg[li]]
        for step in range(2):
            if step == 1:
                nh = 0
                for k in range(n):
                    if k != arg[li] and cb[li, k] <= bv:
                        heap[nh] = k
                        key[nh] = cb[li, k]
                        nh += 1
                for h in range(nh // 2 - 1, -1, -1):
                    _sift_down(heap, key, h, nh)
            while nh > 0:
                k = heap[0]
                if key[0] > bv:
                    break
                nh -= 1
                heap[0] = heap[nh]
                key[0] = key[nh]
                _sift_down(heap, key, 0, nh)
                i = cp[li, k]
                p0, p1, p2 = p[i, 0], p[i, 1], p[i, 2]
                y0 = at[0, li, 0] * p0 + at[0, li, 1] * p1 + at[0, li, 2] * p2 - bt[0, li]
                y1 = at[1, li, 0] * p0 + at[1, li, 1] * p1 + at[1, li, 2] * p2 - bt[1, li]
                y2 = at[2, li, 0] * p0 + at[2, li, 1] * p1 + at[2, li, 2] * p2 - bt[2, li]
                r2 = y0 * y0 + y1 * y1 + y2 * y2
                v = _pair_value(wt, li, o, cmb, dmt, tau, y0, y1, y2, r2, b, db, tp, a, c)
                v *= scales[li]
                evals += 1
                if v < bv or (v == bv and i < bi):
                    bv = v
                    bi = i
                    best_x[li, 0] = y0
                    best_x[li, 1] = y1
                    best_x[li, 2] = y2
        if bi < n_p:  # value and gradient at the winner
            best_i[li] = bi
            best_v[li] = scales[li] * _pair_full(wt, li, o, cmb, dmt, tau, best_x[li, 0],
                                                 best_x[li, 1], best_x[li, 2], bf, g3)
            best_g[li, 0], best_g[li, 1], best_g[li, 2] = g3[0], g3[1], g3[2]
    return evals


if numba is not None:
    _pair_value = _jit(_pair_value)
    _sift_down = _jit(_sift_down)
    _pair_full = _jit(_pair_full)
    _kernel_jit = _jit(_kernel)
else:  # pragma: no cover
    _kernel_jit = None


def link_minima_kernel(data: KernelData, p: np.ndarray, mid: np.ndarray, half: np.ndarray,
                       at: np.ndarray, bt: np.ndarray, bh: np.ndarray, reach2: np.ndarray,
                       scales: np.ndarray, c_rad: np.ndarray, mask: np.ndarray | None,
                       cut: float, slack: float, tau: float
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """Per link the smallest field value <= ``cut`` over the culled cloud (see the module
    docstring; Eq. 3.29, 3.35-3.40, 3.71-3.73).

    Args:
        data: :func:`prepare` of the links' dense weights.
        p: (P, 3) [m] C-contiguous cloud, the robot's world frame.
        mid, half: (3,) [m] the robot-wide world box, half extents already grown.
        at: (3, L, 3), bt: (3, L): x_l[a] = at[a, l] . p - bt[a, l] (Eq. 3.35, 3.73).
        bh: (L, 3) normalised half extents of the grown culling boxes; reach2: (L,) squared
            normalised radii of the grown culling balls.
        scales: (L,) s_l [m]; c_rad (L,) [m]: the ungrown ball radii about the
            normalisation centres (the lower bounds).
        mask: (L, P) bool or None; cut: [m]; slack: [m] subtracted from the lower bounds;
        tau: the extension's blending length (normalised).
    Returns:
        distance (L,) [m] (inf: none), index (L,) (-1: none), x (L, 3) the winners'
        normalised coordinates, gradient (L, 3) (d f / d p, mesh frame; both undefined where
        none), and the number of pairs evaluated.
    """
    n_l = len(scales)
    best_v = np.empty(n_l)
    best_i = np.empty(n_l, np.int64)
    best_x = np.zeros((n_l, 3))
    best_g = np.zeros((n_l, 3))
    use = mask is not None
    m = np.ascontiguousarray(mask) if use else np.ones((1, 1), bool)
    evals = _kernel_jit(p, mid, half, at, bt, bh, reach2, scales, c_rad, m, use,
                        float(cut), float(slack), data.wt, data.order, data.comb, data.dmat,
                        float(tau), best_v, best_i, best_x, best_g)
    return best_v, best_i, best_x, best_g, int(evals)
