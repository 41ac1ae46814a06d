"""Tensor-product Bernstein basis and fields (thesis Eq. 3.30-3.32, 3.53-3.56, 3.70-3.72).

Pure numpy. A field of order N has N basis functions per axis (degree N-1) and a weight
tensor ``W`` of shape (N, N, N); the flat weight vector of Eq. (3.30) is ``W.reshape(-1)``,
matching the Kronecker order of Eq. (3.31): ``Psi = Phi(t_x) kron Phi(t_y) kron Phi(t_z)``.

Everything here works in the Bernstein coordinates ``t in [0, 1]^3``; the chain rule to the
normalised and metric coordinates (Eq. 3.55-3.56) is applied by the caller
(:mod:`ura.systems.rdf.link`). Shapes: P points, L links, M points per link, N order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.special import comb

__all__ = [
    "BernsteinField",
    "bernstein_basis",
    "control_points",
    "derivative_matrix",
    "design_matrix",
    "evaluate_padded",
    "padded_basis",
    "pad_weights",
]


def bernstein_basis(t: np.ndarray, order: int, nderiv: int = 0) -> list[np.ndarray]:
    """Univariate Bernstein basis of ``order`` functions (Eq. 3.32) and its derivatives.

    Args:
        t: (...,) coordinates, normally in [0, 1].
        order: N >= 1 functions per axis, phi_n(t) = C(N-1, n) t^n (1-t)^(N-1-n).
        nderiv: also return the first (and second) derivatives d/dt.

    Returns:
        ``[Phi, Phi', Phi'']`` up to ``nderiv``, each (..., N).

    Computed from tables of t^k and (1-t)^k (leading axis, contiguous), with the
    derivatives from the lower degrees: B'_{n,d} = d (B_{n-1,d-1} - B_{n,d-1}) and
    B''_{n,d} = d (d-1) (B_{n-2,d-2} - 2 B_{n-1,d-2} + B_{n,d-2}).
    """
    if order < 1:
        raise ValueError(f"Bernstein order must be >= 1, got {order}")
    if nderiv not in (0, 1, 2):
        raise ValueError(f"nderiv must be 0, 1 or 2, got {nderiv}")
    t = np.asarray(t, float)
    d = order - 1
    tp = np.empty((d + 1,) + t.shape)  # tp[k] = t^k
    sp = np.empty((d + 1,) + t.shape)  # sp[k] = (1 - t)^k
    tp[0] = 1.0
    sp[0] = 1.0
    if d >= 1:
        tp[1] = t
        sp[1] = 1.0 - t
    for k in range(2, d + 1):
        np.multiply(tp[k - 1], t, out=tp[k])
        np.multiply(sp[k - 1], sp[1], out=sp[k])

    def level(deg: int) -> np.ndarray:  # (deg+1, ...) Bernstein basis of degree deg
        n = np.arange(deg + 1)
        c = comb(deg, n).reshape((-1,) + (1,) * t.ndim)
        return c * tp[n] * sp[deg - n]

    out = [level(d)]
    if nderiv >= 1:
        db = np.zeros((order,) + t.shape)
        if d >= 1:
            low = level(d - 1) * d
            db[1:] += low
            db[:-1] -= low
        out.append(db)
    if nderiv >= 2:
        d2 = np.zeros((order,) + t.shape)
        if d >= 2:
            low = level(d - 2) * (d * (d - 1))
            d2[2:] += low
            d2[1:-1] -= 2 * low
            d2[:-2] += low
        out.append(d2)
    return [np.moveaxis(x, 0, -1) for x in out]


def derivative_matrix(order: int) -> np.ndarray:
    """D (N, N) with Phi'(t) = Phi(t) @ D for the order-N basis (exact, well conditioned).

    From B'_{n,d} = d (B_{n-1,d-1} - B_{n,d-1}) and degree elevation
    B_{m,d-1} = ((d-m) B_{m,d} + (m+1) B_{m+1,d}) / d (d = N - 1); higher derivatives are
    powers, Phi'' = Phi @ D @ D. Lets derivatives be folded into weights: the gradient field
    of W is the field of W contracted with D along one axis (used by :mod:`.fast`).
    """
    d = order - 1
    if d <= 0:
        return np.zeros((order, order))
    m = np.arange(d)
    elev = np.zeros((d, d + 1))
    elev[m, m] = (d - m) / d
    elev[m, m + 1] = (m + 1) / d
    diff = np.zeros((d, d + 1))
    diff[m, m + 1] += d
    diff[m, m] -= d
    return elev.T @ diff


def _basis_reference(t: np.ndarray, order: int) -> np.ndarray:
    """Closed form of Eq. (3.32), C(N-1, n) t^n (1-t)^(N-1-n) (used by the tests)."""
    n = np.arange(order)
    tt = np.asarray(t, float)[..., None]
    return comb(order - 1, n) * tt**n * (1.0 - tt) ** (order - 1 - n)


def control_points(order: int) -> np.ndarray:
    """Greville abscissae n/(N-1) of the basis (the Bernstein coefficients of a smooth
    function are close to its values there); (N,). For N = 1: [0.5]."""
    if order == 1:
        return np.array([0.5])
    return np.arange(order) / (order - 1)


def design_matrix(t: np.ndarray, order: int) -> np.ndarray:
    """Rows Psi(t_p)^T of Eq. (3.30)-(3.31): (P, N^3) for t (P, 3)."""
    t = np.asarray(t, float)
    bx, by, bz = (bernstein_basis(t[:, i], order)[0] for i in range(3))
    return (bx[:, :, None, None] * by[:, None, :, None] * bz[:, None, None, :]).reshape(
        len(t), -1
    )


def _contract(
    b: Sequence[np.ndarray], w: np.ndarray, grad: bool, hess: bool
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Value/gradient/Hessian of sum_ijk W_ijk phi_i(x) phi_j(y) phi_k(z) (Eq. 3.53-3.54).

    ``b[axis][d]`` is the d-th derivative basis of that axis, (L, M, N); w is (L, N, N, N).
    Returns (L, M), (L, M, 3), (L, M, 3, 3). Cost O(L M N^3) in one batched matmul per
    derivative order of z, then O(L M N^2).
    """
    L, M, N = b[0][0].shape
    wz = w.reshape(L, N * N, N).transpose(0, 2, 1)  # (L, N_k, N_i*N_j)

    def zc(d: int) -> np.ndarray:  # contract k: (L, M, N_i, N_j)
        return np.matmul(b[2][d], wz).reshape(L, M, N, N)

    def yc(a: np.ndarray, ds: Sequence[int]) -> list[np.ndarray]:  # contract j: (L, M, N_i)
        by = np.stack([b[1][d] for d in ds], axis=-1)  # (L, M, N_j, k)
        r = np.matmul(a, by)  # (L, M, N_i, k), one pass over a
        return [r[..., k] for k in range(len(ds))]

    def xc(a: np.ndarray, d: int) -> np.ndarray:  # contract i: (L, M)
        return np.einsum("lmi,lmi->lm", a, b[0][d])

    nd = 2 if hess else (1 if grad else 0)
    a0 = zc(0)
    y0 = yc(a0, range(nd + 1))  # a0 contracted with Phi_y, Phi_y', Phi_y''
    a00 = y0[0]
    value = xc(a00, 0)
    g = h = None
    if grad or hess:
        a1 = zc(1)
        y1 = yc(a1, range(nd))
        a01, a10 = y0[1], y1[0]
        g = np.stack([xc(a00, 1), xc(a01, 0), xc(a10, 0)], axis=-1)
        if hess:
            a2 = zc(2)
            hxx = xc(a00, 2)
            hyy = xc(y0[2], 0)
            hzz = xc(yc(a2, [0])[0], 0)
            hxy = xc(a01, 1)
            hxz = xc(a10, 1)
            hyz = xc(y1[1], 0)
            h = np.stack(
                [np.stack([hxx, hxy, hxz], -1), np.stack([hxy, hyy, hyz], -1),
                 np.stack([hxz, hyz, hzz], -1)], axis=-2)
    return value, g, h


@dataclass(frozen=True)
class BernsteinField:
    """f(t) = Psi(t)^T w (Eq. 3.30) on t in [0, 1]^3 with weights W (N, N, N)."""

    weights: np.ndarray

    def __post_init__(self) -> None:
        w = np.asarray(self.weights, float)
        if w.ndim != 3 or not (w.shape[0] == w.shape[1] == w.shape[2]):
            raise ValueError(f"Bernstein weights must be (N, N, N), got {w.shape}")
        object.__setattr__(self, "weights", w)

    @property
    def order(self) -> int:
        return int(self.weights.shape[0])

    def evaluate(self, t: np.ndarray, grad: bool = True, hess: bool = False
                 ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Value (P,), gradient d/dt (P, 3) and Hessian (P, 3, 3) at t (P, 3)."""
        t = np.asarray(t, float).reshape(-1, 3)
        nd = 2 if hess else (1 if grad else 0)
        b = [[x[None] for x in bernstein_basis(t[:, i], self.order, nd)] for i in range(3)]
        v, g, h = _contract(b, self.weights[None], grad, hess)
        return v[0], None if g is None else g[0], None if h is None else h[0]


# ----------------------------------------------------------------------------- padding
def pad_weights(weights: Sequence[np.ndarray], order: int | None = None) -> np.ndarray:
    """Zero-pad per-link weight tensors (N_l,)*3 to a common (L, N_max, N_max, N_max).

    Sec. 3.3.9: the padded entries multiply basis functions that :func:`padded_basis` sets
    to zero, so each link keeps its own order-N_l field exactly.
    """
    n_max = max(w.shape[0] for w in weights) if order is None else order
    out = np.zeros((len(weights), n_max, n_max, n_max))
    for i, w in enumerate(weights):
        n = w.shape[0]
        if n > n_max:
            raise ValueError(f"link {i} has order {n} > padded order {n_max}")
        out[i, :n, :n, :n] = w
    return out


def padded_basis(t: np.ndarray, orders: Sequence[int], nderiv: int = 0
                 ) -> list[list[np.ndarray]]:
    """Per-link bases for t (L, M, 3) with link orders N_l, zero-padded to N_max.

    Returns ``b[axis][d]`` of shape (L, M, N_max) (d-th derivative), for
    :func:`evaluate_padded`.
    """
    t = np.asarray(t, float)
    L, M, _ = t.shape
    orders = [int(n) for n in orders]
    n_max = max(orders)
    b = [[np.zeros((L, M, n_max)) for _ in range(nderiv + 1)] for _ in range(3)]
    for n in sorted(set(orders)):
        links = [i for i, o in enumerate(orders) if o == n]
        for ax in range(3):
            for d, arr in enumerate(bernstein_basis(t[links, :, ax], n, nderiv)):
                b[ax][d][links, :, :n] = arr
    return b


def evaluate_padded(
    weights: np.ndarray, orders: Sequence[int], t: np.ndarray, grad: bool = True,
    hess: bool = False,
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """All links at once (Eq. 3.71-3.72): weights (L, N, N, N) padded, t (L, M, 3).

    Returns F (L, M), grad_t F (L, M, 3), Hessian (L, M, 3, 3) in Bernstein coordinates.
    """
    nd = 2 if hess else (1 if grad else 0)
    b = padded_basis(t, orders, nd)
    return _contract(b, np.asarray(weights, float), grad, hess)
