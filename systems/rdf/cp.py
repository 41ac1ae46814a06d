"""CP/PARAFAC compression of Bernstein weight tensors (thesis Sec. 3.3.11, Eq. 3.76-3.82).

Pure numpy. ``W ~ sum_r lambda_r a_r (x) b_r (x) c_r`` (Eq. 3.76) fitted by alternating least
squares on Eq. (3.82); the field is then evaluated in separable form (Eq. 3.78/3.80) with the
analytic gradient of Eq. (3.81) (and the Hessian, needed by the C^1 domain extension).

Error bounds. Eq. (3.79): |f - f_CP|(t) <= ||Psi(t)||_2 ||W - W_CP||_F. The Bernstein basis
is non-negative and sums to one, so also |f - f_CP|(t) <= max |W - W_CP| (a convex
combination of the weight errors) <= ||W - W_CP||_F: the largest weight error, times the
normalisation scale s, bounds the SDF error in metres everywhere in the domain (and, since
the projection only adds a distance, outside too). :func:`select_rank` uses this bound to
pick the smallest rank that meets a metric error target (the thesis picks ranks by hand).

Which error the fit minimises. Eq. (3.82) fits the weights in the Frobenius norm; but the
least-squares Bernstein weights of an SDF carry large, nearly field-neutral oscillations (the
basis is ill-conditioned), so the rank budget goes to reproducing weights the field does not
show. Beyond the thesis, ``cp_als(..., metric="field")`` minimises the L2 error of the *field*
over the normalised cube instead: with the univariate Bernstein Gram matrix
``G_ij = int_0^1 phi_i phi_j = C(N-1,i) C(N-1,j) / ((2N-1) C(2N-2, i+j))`` and its Cholesky
factor ``G = S^T S``, ``||f - f_CP||_L2 = ||(W - W_CP) x_1 S x_2 S x_3 S||_F``, a plain CP
problem in the transformed tensor whose factors map back by ``S^-1`` (the Gram matrix of a
tensor-product basis is the Kronecker product of the per-axis ones, so this is exact).
:func:`cp_fit_samples` goes one step further and refits the factors by ALS on field values at
given points (e.g. the near-surface distribution the CA task queries), each mode update a
linear least-squares problem in N R unknowns.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .bernstein import bernstein_basis

__all__ = ["CP_METRICS", "CPField", "bernstein_gram", "cp_als", "cp_contract",
           "cp_fit_samples", "fit_link_cp", "pad_cp", "select_rank"]

#: What :func:`cp_als` minimises: the weights' Frobenius error (Eq. 3.82) or the field's L2
#: error over the normalised cube (module docstring).
CP_METRICS = ("frobenius", "field")


@dataclass(frozen=True)
class CPField:
    """Rank-R CP field: lam (R,), factors (3, N, R) for the x, y, z modes (Eq. 3.76)."""

    lam: np.ndarray
    factors: np.ndarray

    @property
    def order(self) -> int:
        return int(self.factors.shape[1])

    @property
    def rank(self) -> int:
        return int(self.lam.shape[0])

    def full(self) -> np.ndarray:
        """The reconstructed weight tensor W_CP (N, N, N)."""
        a, b, c = self.factors
        return np.einsum("r,ir,jr,kr->ijk", self.lam, a, b, c)

    def evaluate(self, t: np.ndarray, grad: bool = True, hess: bool = False
                 ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Value (P,), gradient d/dt (P, 3) (Eq. 3.81) and Hessian (P, 3, 3) at t (P, 3)."""
        t = np.asarray(t, float).reshape(-1, 3)
        nd = 2 if hess else (1 if grad else 0)
        b = [[x[None] for x in bernstein_basis(t[:, i], self.order, nd)] for i in range(3)]
        v, g, h = cp_contract(b, self.lam[None], self.factors[:, None], grad, hess)
        return v[0], None if g is None else g[0], None if h is None else h[0]


def cp_contract(
    b: Sequence[Sequence[np.ndarray]], lam: np.ndarray, factors: np.ndarray, grad: bool,
    hess: bool,
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Separable evaluation (Eq. 3.80-3.81) for L links: ``b[axis][d]`` (L, M, N) bases,
    lam (L, R), factors (3, L, N, R). Returns (L, M), (L, M, 3), (L, M, 3, 3). Cost
    O(L M N R) instead of O(L M N^3)."""
    nd = len(b[0])
    g_ = [[np.matmul(b[ax][d], factors[ax]) for d in range(nd)] for ax in range(3)]  # (L,M,R)
    lm = lam[:, None, :]

    def term(dx: int, dy: int, dz: int) -> np.ndarray:
        return np.sum(lm * g_[0][dx] * g_[1][dy] * g_[2][dz], axis=-1)

    value = term(0, 0, 0)
    gr = h = None
    if grad or hess:
        gr = np.stack([term(1, 0, 0), term(0, 1, 0), term(0, 0, 1)], axis=-1)
    if hess:
        xx, yy, zz = term(2, 0, 0), term(0, 2, 0), term(0, 0, 2)
        xy, xz, yz = term(1, 1, 0), term(1, 0, 1), term(0, 1, 1)
        h = np.stack([np.stack([xx, xy, xz], -1), np.stack([xy, yy, yz], -1),
                      np.stack([xz, yz, zz], -1)], axis=-2)
    return value, gr, h


def pad_cp(fields: Sequence[CPField]) -> tuple[np.ndarray, np.ndarray]:
    """Zero-pad CP fields to common order and rank: lam (L, R_max), factors
    (3, L, N_max, R_max). Padded ranks have lambda = 0, padded orders zero factor rows
    (matching the zero basis entries of ``padded_basis``), so values are unchanged."""
    n = max(f.order for f in fields)
    r = max(f.rank for f in fields)
    lam = np.zeros((len(fields), r))
    fac = np.zeros((3, len(fields), n, r))
    for i, f in enumerate(fields):
        lam[i, : f.rank] = f.lam
        fac[:, i, : f.order, : f.rank] = f.factors
    return lam, fac


def _unfold(w: np.ndarray, mode: int) -> np.ndarray:
    return np.moveaxis(w, mode, 0).reshape(w.shape[mode], -1)


def _khatri_rao(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Column-wise Kronecker product, (I*J, R), row index i*J + j."""
    return (u[:, None, :] * v[None, :, :]).reshape(-1, u.shape[1])


def bernstein_gram(order: int) -> np.ndarray:
    """(N, N) Gram matrix ``int_0^1 phi_i(t) phi_j(t) dt`` of the order-N Bernstein basis
    (Eq. 3.32): ``C(d, i) C(d, j) / ((2d + 1) C(2d, i + j))`` with d = N - 1."""
    if order < 1:
        raise ValueError(f"Bernstein order must be >= 1, got {order}")
    d = order - 1
    i = np.arange(order)
    c = np.array([math.comb(d, k) for k in i], float)
    c2 = np.array([math.comb(2 * d, k) for k in range(2 * d + 1)], float)
    return np.outer(c, c) / ((2 * d + 1) * c2[i[:, None] + i[None, :]])


def _normalised_field(lam: np.ndarray, facs: Sequence[np.ndarray]) -> CPField:
    lam = np.asarray(lam, float).copy()
    out = []
    for f in facs:
        nrm = np.linalg.norm(f, axis=0)
        nrm = np.where(nrm > 0, nrm, 1.0)
        lam *= nrm
        out.append(f / nrm)
    order = np.argsort(-np.abs(lam))
    return CPField(lam[order], np.stack(out)[:, :, order])


def cp_als(w: np.ndarray, rank: int, max_iter: int = 300, tol: float = 1e-7, seed: int = 0,
           metric: str = "frobenius") -> CPField:
    """Rank-R CP decomposition of W (N, N, N) by alternating least squares (Eq. 3.82).

    Initialised from the leading singular vectors of the unfoldings (padded with random
    columns for R > N); stops when the relative residual changes by less than ``tol``
    between checks (every 5 sweeps). Deterministic for a given seed.

    ``metric="frobenius"`` minimises ||W - W_CP||_F (the thesis); ``"field"`` minimises the
    field's L2 error over [0, 1]^3 through the Bernstein Gram factor (module docstring): for
    the same rank a much smaller field error, at a larger weight error.
    """
    if metric not in CP_METRICS:
        raise ValueError(f"metric must be one of {CP_METRICS}, got {metric!r}")
    w = np.asarray(w, float)
    if metric == "field":
        s = np.linalg.cholesky(bernstein_gram(w.shape[0])).T  # G = S^T S
        cp = cp_als(np.einsum("ai,bj,ck,ijk->abc", s, s, s, w, optimize=True), rank,
                    max_iter, tol, seed)
        s_inv = np.linalg.inv(s)
        return _normalised_field(cp.lam, [s_inv @ f for f in cp.factors])
    n = w.shape[0]
    rng = np.random.default_rng(seed)
    facs = []
    for mode in range(3):
        u, _, _ = np.linalg.svd(_unfold(w, mode), full_matrices=False)
        f = u[:, : min(rank, n)]
        if rank > f.shape[1]:
            f = np.concatenate([f, rng.normal(size=(n, rank - f.shape[1]))], axis=1)
        facs.append(f)
    norm_w = max(float(np.linalg.norm(w)), 1e-300)
    prev = np.inf
    unf = [_unfold(w, m) for m in range(3)]
    for it in range(max_iter):
        for mode in range(3):
            o1, o2 = [facs[m] for m in range(3) if m != mode]
            gram = (o1.T @ o1) * (o2.T @ o2)
            kr = _khatri_rao(o1, o2)  # rows match the C-order unfolding
            gram[np.diag_indices(rank)] += 1e-12 * np.trace(gram) / rank + 1e-300
            facs[mode] = np.linalg.solve(gram, (unf[mode] @ kr).T).T
        if it % 5 == 4 or it == max_iter - 1:
            err = np.linalg.norm(w - np.einsum("ir,jr,kr->ijk", *facs)) / norm_w
            if prev - err <= tol * max(err, 1e-300) or err < 1e-13:
                break
            prev = err
    return _normalised_field(np.ones(rank), facs)


def cp_fit_samples(cp: CPField, t: np.ndarray, values: np.ndarray, sweeps: int = 30,
                   ridge: float = 1e-10, weights: np.ndarray | None = None) -> CPField:
    """Refit a CP field's factors to field values at given points by ALS (beyond Eq. 3.82).

    Minimises ``sum_p w_p (f_CP(t_p) - values_p)^2`` over the factors, starting from ``cp``
    (e.g. :func:`cp_als` with ``metric="field"``); the rank is kept. Each mode update is the
    linear least-squares problem ``f_p = sum_{i,r} phi_i(t_p,mode) A_ir G_pr`` in N R unknowns
    with G the elementwise product of the other two modes' projections (Eq. 3.80), solved
    through its normal equations with a relative ridge. The data error never increases over
    the starting point: the best sweep is returned.

    Args:
        cp: starting field (order N, rank R).
        t: (P, 3) points in [0, 1]^3 (P >= N R for a determined fit).
        values: (P,) target field values (normalised units, e.g. the full basis's).
        sweeps: ALS sweeps over the three modes.
        ridge: Tikhonov weight relative to the normal matrix's mean diagonal.
        weights: (P,) non-negative sample weights (default 1).
    """
    t = np.asarray(t, float).reshape(-1, 3)
    y = np.asarray(values, float).reshape(-1)
    if len(t) != len(y) or not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise ValueError("t (P, 3) and values (P,) must match and be finite")
    wts = np.ones(len(y)) if weights is None else np.asarray(weights, float).reshape(-1)
    if wts.shape != y.shape or np.any(wts < 0):
        raise ValueError("weights must be (P,) and non-negative")
    n, r = cp.order, cp.rank
    b = [bernstein_basis(t[:, k], n)[0] for k in range(3)]  # (P, N)
    facs = [cp.factors[k] * (cp.lam if k == 0 else 1.0) for k in range(3)]
    proj = [b[k] @ facs[k] for k in range(3)]  # (P, R)

    def err() -> float:
        return float(np.sum(wts * (np.sum(proj[0] * proj[1] * proj[2], axis=1) - y) ** 2))

    best, best_facs = err(), [f.copy() for f in facs]
    sw = np.sqrt(wts)
    for _ in range(sweeps):
        for k in range(3):
            g = proj[(k + 1) % 3] * proj[(k + 2) % 3]  # (P, R)
            a = (b[k][:, :, None] * g[:, None, :]).reshape(len(y), n * r) * sw[:, None]
            m = a.T @ a
            m[np.diag_indices_from(m)] += ridge * max(float(np.trace(m)) / len(m), 1e-300)
            facs[k] = np.linalg.solve(m, a.T @ (sw * y)).reshape(n, r)
            proj[k] = b[k] @ facs[k]
        e = err()
        if e < best:
            best, best_facs = e, [f.copy() for f in facs]
    return _normalised_field(np.ones(r), best_facs)


def select_rank(w: np.ndarray, max_abs_error: float, max_rank: int | None = None,
                **als: float) -> tuple[CPField, float]:
    """Smallest rank whose CP model meets ``max |W - W_CP| <= max_abs_error``.

    With the convex-combination bound (module docstring) this guarantees
    |f - f_CP| <= max_abs_error everywhere in the normalised domain (times s in metres).
    Search: ranks 1, 2, 4, ... until one meets the target, then bisection between the last
    failing and the first passing rank (the ALS error is close to monotone in R), so the
    returned rank R meets the target and R - 1 does not. Returns the CP field and its
    achieved max weight error; if no rank up to ``max_rank`` (default N^2, always enough in
    exact arithmetic) meets the target, the best one tried (the caller should check).
    """
    w = np.asarray(w, float)
    n = w.shape[0]
    max_rank = int(max_rank or n * n)
    tried: dict[int, tuple[CPField, float]] = {}

    def run(r: int) -> float:
        if r not in tried:
            cp = cp_als(w, r, **als)  # type: ignore[arg-type]
            tried[r] = (cp, float(np.max(np.abs(w - cp.full()))))
        return tried[r][1]

    lo, hi, r = 0, None, 1
    while r <= max_rank:
        if run(r) <= max_abs_error:
            hi = r
            break
        lo = r
        r = max_rank if r < max_rank < 2 * r else 2 * r
    if hi is None:
        return min(tried.values(), key=lambda t: t[1])
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if run(mid) <= max_abs_error:
            hi = mid
        else:
            lo = mid
    return tried[hi]


def fit_link_cp(weights: np.ndarray, surface: np.ndarray, center: np.ndarray, scale: float,
                rank: int, noise: Sequence[float] = (0.01, 0.1), n_uniform: int = 2000,
                sweeps: int = 30, seed: int = 0) -> CPField:
    """Rank-R CP model of one link's field for the distribution the RDF is queried on.

    :func:`cp_als` with the field metric, then :func:`cp_fit_samples` on the full basis's
    values at the surface points offset by Gaussian noise of each normalised std in
    ``noise`` (the training distribution's scales) plus ``n_uniform`` points uniform in the
    unit ball (points outside the ball are dropped: there the field is the projection's).
    No error guarantee (unlike :func:`select_rank`): measure it.

    Args:
        weights: (N, N, N) Bernstein weights (normalised units).
        surface: (S, 3) [m] points on the link mesh, in the frame of ``center``.
        center, scale: the normalisation x = (p - center) / scale (Eq. 3.33/3.35).
        rank: R >= 1.
    """
    if rank < 1:
        raise ValueError(f"rank must be >= 1, got {rank}")
    w = np.asarray(weights, float)
    rng = np.random.default_rng(seed)
    x0 = (np.asarray(surface, float).reshape(-1, 3) - np.asarray(center, float)) / scale
    xs = [x0 + rng.normal(scale=sd, size=x0.shape) for sd in noise]
    u = rng.uniform(-1.0, 1.0, (2 * n_uniform, 3))
    xs.append(u[np.linalg.norm(u, axis=1) <= 1.0][:n_uniform])
    x = np.concatenate(xs)
    t = (x[np.linalg.norm(x, axis=1) <= 1.0] + 1.0) / 2.0  # Sec. 3.3.2: t = (x + 1) / 2
    b = [bernstein_basis(t[:, k], w.shape[0])[0] for k in range(3)]
    y = np.einsum("pi,pj,pk,ijk->p", b[0], b[1], b[2], w, optimize=True)
    return cp_fit_samples(cp_als(w, rank, seed=seed, metric="field"), t, y, sweeps=sweeps)
