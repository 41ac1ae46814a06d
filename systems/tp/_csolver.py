"""Compiled (numba) priority recursion of :mod:`ura.systems.tp.solver` (thesis Eq. 4.6-4.8,
Simetti & Casalino [86] Eq. 28-31): the same level cases, in the same order, as
:func:`~ura.systems.tp.solver.solve_stack`, so that the compiled step agrees with the numpy
reference to rounding:

* rows with activation 0 are dropped, a level without active rows is skipped;
* one active row: the closed form of ``_scalar_level``;
* m >= 2 active rows with every singular value of B = A^{1/2} X above σ_th (tested exactly:
  G - σ_th² I positive definite, G = B Bᵀ): the (m, m) Cholesky form of ``_undamped_level``;
* any other level: the eigen-decomposition of (R1) (``_general_level``, thin SVD of B for the
  first level);
* saturation "priority" (scale each level's increment, ``saturate_increment``), "uniform"
  (scale the whole solution) or "none".

Everything here is plain loops and numba's LAPACK-backed ``np.linalg.svd`` / ``eigh``; the
small Cholesky factorisations are written out (m, n <= a few tens). Compiled with
``cache=True`` and no fast-math (NaN and inf keep their IEEE meaning).

Work arrays: :func:`solve_levels_ws` takes two float64 scratch banks of at least
:func:`bank_shapes` (n, m_max) (m_max the most rows of a level) and allocates nothing on
the common level cases (one active row; m >= 2 rows above σ_th); the general (damped) level
still calls LAPACK through numba, which allocates. A caller stepping many states
(``_cstep.step_batch``) passes the same banks to all of them. :func:`solve_levels` is the
allocating convenience form (one ``w`` per call).
"""

from __future__ import annotations

import math

import numpy as np

from ura.systems.common.numba_jit import jit  # re-exported (the former home of jit)

try:  # pragma: no cover - exercised through AVAILABLE
    import numba
except ImportError:  # pragma: no cover
    numba = None

__all__ = ["AVAILABLE", "SAT_NONE", "SAT_PRIORITY", "SAT_UNIFORM", "dot", "jit", "mm", "mm_into",
           "mv", "mv_into", "bank_shapes", "solve_levels", "solve_levels_ws"]

AVAILABLE = numba is not None
SAT_PRIORITY, SAT_UNIFORM, SAT_NONE = 0, 1, 2


@jit
def mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A B for small matrices (loops: no BLAS call overhead)."""
    m, k = A.shape
    n = B.shape[1]
    C = np.zeros((m, n))
    for i in range(m):
        for p in range(k):
            aip = A[i, p]
            if aip != 0.0:
                for j in range(n):
                    C[i, j] += aip * B[p, j]
    return C


@jit
def mv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A x for a small matrix A (m, k) and x (k,)."""
    m, k = A.shape
    y = np.zeros(m)
    for i in range(m):
        s = 0.0
        for p in range(k):
            s += A[i, p] * x[p]
        y[i] = s
    return y


@jit
def dot(x: np.ndarray, y: np.ndarray) -> float:
    s = 0.0
    for i in range(x.shape[0]):
        s += x[i] * y[i]
    return s


@jit
def _chol(A: np.ndarray) -> tuple[np.ndarray, bool]:
    """Lower Cholesky factor L (A = L Lᵀ) of a symmetric (m, m) matrix (its lower triangle is
    read) and whether A is positive definite (every pivot > 0, as LAPACK's dpotrf)."""
    m = A.shape[0]
    L = np.zeros((m, m))
    for j in range(m):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return L, False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, m):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
    return L, True


@jit
def _chol_solve(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """X with L Lᵀ X = B, B (m, r)."""
    m, r = B.shape
    X = B.copy()
    for c in range(r):
        for i in range(m):
            s = X[i, c]
            for k in range(i):
                s -= L[i, k] * X[k, c]
            X[i, c] = s / L[i, i]
        for i in range(m - 1, -1, -1):
            s = X[i, c]
            for k in range(i + 1, m):
                s -= L[k, i] * X[k, c]
            X[i, c] = s / L[i, i]
    return X


@jit
def _spd_solve(R: np.ndarray, B: np.ndarray) -> np.ndarray:
    """R⁻¹ B for R symmetric positive definite (a general solve of (R + Rᵀ)/2 otherwise)."""
    L, ok = _chol(R)
    if ok:
        return _chol_solve(L, B)
    return np.linalg.solve(0.5 * (R + R.T), B)  # pragma: no cover


@jit
def _damping(mu: float, th: float, lam2: float) -> float:
    """p = λ_max² bell(√μ, 0, σ_th) (``solver._singular_damping``)."""
    tau = min(math.sqrt(max(mu, 0.0)) / th, 1.0)
    return lam2 * 0.5 * (math.cos(math.pi * tau) + 1.0)


@jit
def _eye_into(A: np.ndarray) -> None:
    """A (n, n) := I."""
    n = A.shape[0]
    for i in range(n):
        for j in range(n):
            A[i, j] = 0.0
        A[i, i] = 1.0


@jit
def mm_into(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> None:
    """C := A B (the summation order of :func:`mm`; C must not alias A or B)."""
    m, k = A.shape
    n = B.shape[1]
    for i in range(m):
        for j in range(n):
            C[i, j] = 0.0
        for p in range(k):
            aip = A[i, p]
            if aip != 0.0:
                for j in range(n):
                    C[i, j] += aip * B[p, j]


@jit
def mv_into(A: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
    """y := A x (the summation order of :func:`mv`; y must not alias x)."""
    m, k = A.shape
    for i in range(m):
        s = 0.0
        for p in range(k):
            s += A[i, p] * x[p]
        y[i] = s


@jit
def _chol_into(A: np.ndarray, L: np.ndarray, shift: float) -> bool:
    """:func:`_chol` of A - shift I into L (m, m): whether it is positive definite."""
    m = A.shape[0]
    for i in range(m):
        for j in range(m):
            L[i, j] = 0.0
    for j in range(m):
        s = A[j, j] - shift
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, m):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
    return True


@jit
def _chol_solve_inplace(L: np.ndarray, X: np.ndarray) -> None:
    """X := (L Lᵀ)⁻¹ X for X (m, r) (:func:`_chol_solve` without the copy: the same sums in
    the same order per column, all columns of a row at once)."""
    m, r = X.shape
    for i in range(m):
        for k in range(i):
            lik = L[i, k]
            for c in range(r):
                X[i, c] -= lik * X[k, c]
        d = L[i, i]
        for c in range(r):
            X[i, c] /= d
    for i in range(m - 1, -1, -1):
        for k in range(i + 1, m):
            lki = L[k, i]
            for c in range(r):
                X[i, c] -= lki * X[k, c]
        d = L[i, i]
        for c in range(r):
            X[i, c] /= d


@jit
def _chol_solve_vec(L: np.ndarray, x: np.ndarray) -> None:
    """x := (L Lᵀ)⁻¹ x for x (m,) (:func:`_chol_solve_inplace` of one column)."""
    m = x.shape[0]
    for i in range(m):
        for k in range(i):
            x[i] -= L[i, k] * x[k]
        x[i] /= L[i, i]
    for i in range(m - 1, -1, -1):
        for k in range(i + 1, m):
            x[i] -= L[k, i] * x[k]
        x[i] /= L[i, i]


@jit
def _spd_solve_vec(R: np.ndarray, x: np.ndarray, L: np.ndarray) -> None:
    """x := R⁻¹ x (:func:`_spd_solve`; L (n, n) scratch for the factor)."""
    if _chol_into(R, L, 0.0):
        _chol_solve_vec(L, x)
    else:  # pragma: no cover - R is positive definite for λ_max > 0
        x[:] = np.linalg.solve(0.5 * (R + R.T), np.ascontiguousarray(x))


@jit
def _eta_term(Q: np.ndarray, eta: float, C: np.ndarray, R: np.ndarray) -> None:
    """R := η (I - Q)ᵀ (I - Q) (C scratch (n, n))."""
    n = Q.shape[0]
    for i in range(n):
        for j in range(n):
            C[i, j] = (1.0 if i == j else 0.0) - Q[i, j]
    mm_into(C.T, C, R)
    for i in range(n):
        for j in range(n):
            R[i, j] = eta * R[i, j]


@jit
def _scalar_level(j: np.ndarray, alpha: float, xdot: float, Q: np.ndarray, q_id: bool,
                  rho: np.ndarray, th: float, lam2: float, eta: float, delta: np.ndarray,
                  Q_new: np.ndarray, mats: np.ndarray, vecs: np.ndarray) -> None:
    """``solver._scalar_level``: Δρ (n,) and Q_k (n, n) into ``delta``, ``Q_new`` for a level
    with one active row j (n,), a = α; mats, vecs: the scratch banks (:func:`bank_shapes`)."""
    n = j.shape[0]
    x = vecs[5, :n]
    b = vecs[6, :n]
    v = vecs[7, :n]
    if q_id:
        x[:] = j
        e = xdot
    else:
        mv_into(Q.T, j, x)
        e = xdot - dot(j, rho)
    sa = math.sqrt(alpha)
    if alpha == 1.0:
        b[:] = x
    else:
        for i in range(n):
            b[i] = x[i] * sa
    g = dot(b, b)
    s = math.sqrt(g)
    p = 0.0 if s >= th else lam2 * 0.5 * (math.cos(math.pi * s / th) + 1.0)
    k = 1.0 / (g + p)
    d_a = alpha * sa
    if q_id or eta == 0.0:
        coef = k * d_a * (g / sa) * k * d_a * e
        for i in range(n):
            v[i] = b[i] * coef
    else:
        if s >= th:
            wt = 1.0 - lam2 / g
        else:
            c = 0.5 * math.pi / th
            z = c * s
            sinc = math.sin(z) / z if z > 0.0 else 1.0
            wt = 1.0 - lam2 * c * c * sinc * sinc
        C, R, L = mats[11, :n, :n], mats[12, :n, :n], mats[13, :n, :n]
        rhs = vecs[8, :n]
        _eta_term(Q, eta, C, R)
        for r in range(n):
            for c_ in range(n):
                R[r, c_] = R[r, c_] + b[r] * (wt * b[c_]) + (lam2 if r == c_ else 0.0)
            rhs[r] = b[r] * (d_a * e)
        _spd_solve_vec(R, rhs, L)
        coef = k * d_a * dot(x, rhs)
        for i in range(n):
            v[i] = b[i] * coef
    ka = k * alpha
    if q_id:
        delta[:] = v
        for r in range(n):
            for c_ in range(n):
                Q_new[r, c_] = (1.0 if r == c_ else 0.0) - b[r] * (b[c_] * ka)
        return
    mv_into(Q, v, delta)
    qb = x  # x is no longer needed
    mv_into(Q, b, qb)
    for r in range(n):
        for c_ in range(n):
            Q_new[r, c_] = Q[r, c_] - qb[r] * (b[c_] * ka)


@jit
def _undamped_level(J: np.ndarray, a: np.ndarray, xdot: np.ndarray, full: bool,
                    Q: np.ndarray, q_id: bool, rho: np.ndarray, th: float, lam2: float,
                    eta: float, delta: np.ndarray, Q_new: np.ndarray, mats: np.ndarray,
                    vecs: np.ndarray) -> bool:
    """``solver._undamped_level``: Δρ, Q_k into ``delta``, ``Q_new`` and True, or False (both
    untouched) when some singular value of B is <= σ_th (or m > n) and the general level must
    be used. mats, vecs: the scratch banks (:func:`bank_shapes`)."""
    m, n = J.shape
    if m > n:
        return False
    X, B, AB, KAB, KB = (mats[3, :m, :n], mats[4, :m, :n], mats[5, :m, :n],
                         mats[6, :m, :n], mats[7, :m, :n])
    G, Lg = mats[8, :m, :m], mats[9, :m, :m]
    P, C, R, L = mats[10, :n, :n], mats[11, :n, :n], mats[12, :n, :n], mats[13, :n, :n]
    e_b, De_b, y = vecs[5, :m], vecs[6, :m], vecs[8, :m]
    vn, zn = vecs[7, :n], vecs[9, :n]
    if q_id:
        X[:, :] = J
        e_b[:] = xdot
    else:
        mm_into(J, Q, X)
        mv_into(J, rho, e_b)
        for i in range(m):
            e_b[i] = xdot[i] - e_b[i]
    if full:
        B[:, :] = X
        AB[:, :] = X
        De_b[:] = e_b
    else:
        for i in range(m):
            sa = math.sqrt(a[i])
            d_a = a[i] * sa
            for c in range(n):
                B[i, c] = X[i, c] * sa
                AB[i, c] = X[i, c] * d_a
            De_b[i] = d_a * e_b[i]
    mm_into(B, B.T, G)
    if not _chol_into(G, Lg, th * th):
        return False
    if not _chol_into(G, Lg, 0.0):  # pragma: no cover - G - σ² I was positive definite
        return False
    BT = B.T
    KAB[:, :] = AB
    _chol_solve_inplace(Lg, KAB)
    mm_into(BT, KAB, P)
    if q_id and full:
        y[:] = e_b
        _chol_solve_vec(Lg, y)
        mv_into(BT, y, vn)
    elif q_id or eta == 0.0:
        y[:] = De_b
        _chol_solve_vec(Lg, y)
        mv_into(BT, y, zn)
        mv_into(P, zn, vn)
    else:
        if full:
            KB[:, :] = KAB
        else:
            KB[:, :] = B
            _chol_solve_inplace(Lg, KB)
        for i in range(m):
            for c in range(n):
                KB[i, c] = B[i, c] - lam2 * KB[i, c]
        _eta_term(Q, eta, C, R)
        mm_into(BT, KB, L)  # L: scratch for Bᵀ (B - λ² K B) before the factor
        for r in range(n):
            for c in range(n):
                R[r, c] = R[r, c] + L[r, c] + (lam2 if r == c else 0.0)
        mv_into(BT, De_b, zn)
        _spd_solve_vec(R, zn, L)
        mv_into(P, zn, vn)
    if q_id:
        delta[:] = vn
        for r in range(n):
            for c in range(n):
                Q_new[r, c] = (1.0 if r == c else 0.0) - P[r, c]
        return True
    mv_into(Q, vn, delta)
    mm_into(Q, P, Q_new)
    for r in range(n):
        for c in range(n):
            Q_new[r, c] = Q[r, c] - Q_new[r, c]
    return True


@jit
def _first_level(J: np.ndarray, a: np.ndarray, th: float, lam2: float,
                 full: bool) -> np.ndarray:
    """``solver._first_level``: X^{#,A,I} (n, m) for Q = I from the thin SVD of A^{1/2} J."""
    m = J.shape[0]
    if full:
        B = np.ascontiguousarray(J)
        sqrt_a = np.ones(m)
    else:
        sqrt_a = np.sqrt(a)
        B = J * sqrt_a.reshape(m, 1)
    U, S, Vt = np.linalg.svd(B, full_matrices=False)
    r = S.shape[0]
    gain = np.empty(r)
    if S[r - 1] >= th:
        for i in range(r):
            gain[i] = 1.0 / S[i]
    else:
        for i in range(r):
            gain[i] = S[i] / (S[i] * S[i] + _damping(S[i] * S[i], th, lam2))
    left = Vt.T * gain.reshape(1, r)
    if full:
        return mm(left, U.T)
    return mm(left, U.T * (a * sqrt_a).reshape(1, m))


@jit
def _pinv_pair(X: np.ndarray, a: np.ndarray, Q: np.ndarray, th: float, lam2: float,
               eta: float) -> tuple[np.ndarray, np.ndarray]:
    """``solver._pinv_pair``: (X^{#,A,I}, X^{#,A,Q}) of (R1) from one eigen-decomposition."""
    m, n = X.shape
    XtAX = mm(X.T, X * a.reshape(m, 1))
    mu, V = np.linalg.eigh(0.5 * (XtAX + XtAX.T))
    d = np.empty(n)
    for i in range(n):
        d[i] = max(mu[i], 0.0) + _damping(mu[i], th, lam2)
    rhs = X.T * (a * a).reshape(1, m)
    pinv_I = mm(V / d.reshape(1, n), mm(V.T, rhs))
    if eta == 0.0:
        return pinv_I, pinv_I
    IQ = np.eye(n) - Q
    R = mm(V * d.reshape(1, n), V.T) + eta * mm(IQ.T, IQ)
    return pinv_I, _spd_solve(R, np.ascontiguousarray(rhs))


@jit
def _general_level(J: np.ndarray, a: np.ndarray, xdot: np.ndarray, full: bool,
                   Q: np.ndarray, q_id: bool, rho: np.ndarray, th: float, lam2: float,
                   eta: float) -> tuple[np.ndarray, np.ndarray]:
    """``solver._general_level``: (Δρ, Q_k) of any level."""
    n = J.shape[1]
    if q_id:
        Xp = _first_level(J, a, th, lam2, full)
        v = mv(Xp, mv(J, mv(Xp, xdot)))
        return v, np.eye(n) - mm(Xp, J)
    X = mm(J, Q)
    pI, pQ = _pinv_pair(X, a, Q, th, lam2, eta)
    v = mv(Q, mv(pI, mv(X, mv(pQ, xdot - mv(J, rho)))))
    return v, Q - mm(Q, mm(pI, X))


@jit
def _saturate(rho: np.ndarray, delta: np.ndarray, limits: np.ndarray) -> float:
    """``solver.saturate_increment``: the largest α in [0, 1] with |ρ + α Δ| <= limits."""
    best = math.inf
    moving = False
    for i in range(rho.shape[0]):
        if delta[i] != 0.0 and math.isfinite(limits[i]):
            room = limits[i] - rho[i] if delta[i] > 0.0 else -limits[i] - rho[i]
            best = min(best, room / delta[i])
            moving = True
    if not moving:
        return 1.0
    return min(max(best, 0.0), 1.0)


@jit
def bank_shapes(n: int, m_max: int) -> tuple[tuple[int, int, int], tuple[int, int]]:
    """Shapes of the scratch banks of :func:`solve_levels_ws` for n commands and levels of at
    most m_max rows: ``mats`` (14, S, S) and ``vecs`` (10, S), S = max(n, m_max). Each level
    function takes its matrices and vectors as slices of fixed slots (no reshapes, which cost
    ~30 ns each in numba): mats 0 Q, 1 Q_new, 2 J_k, 3 X, 4 B, 5 AB, 6 K AB, 7 K B, 8 G, 9 its
    factor, 10 P, 11 I - Q, 12 R, 13 R's factor; vecs 0 ρ, 1 new ρ, 2 Δρ, 3 a_k, 4 ẋ_k, 5-9
    the levels' vectors."""
    S = max(n, m_max, 1)
    return (14, S, S), (10, S)


@jit
def solve_levels_ws(J: np.ndarray, a: np.ndarray, xdot: np.ndarray, level_ptr: np.ndarray,
                    th: float, lam: float, eta: float, sat: int, limits: np.ndarray,
                    has_limits: bool, u: np.ndarray, scales: np.ndarray, mats: np.ndarray,
                    vecs: np.ndarray) -> None:
    """The stack's recursion (``solver.solve_stack``) on stacked rows.

    J (M, n), a (M,) in [0, 1], xdot (M,): the rows of all levels, level k owning rows
    level_ptr[k]:level_ptr[k+1]; th, lam, eta: σ_th, λ_max, η of RegularisationParams; sat:
    SAT_PRIORITY / SAT_UNIFORM / SAT_NONE; limits (n,) |u| limits (read when has_limits);
    mats, vecs: scratch banks of at least :func:`bank_shapes` (their content is overwritten).
    Writes u (n,) and the per-level scale α (L,) in place.
    """
    n = J.shape[1]
    lam2 = lam * lam
    L = level_ptr.shape[0] - 1
    rho, new_rho, delta = vecs[0, :n], vecs[1, :n], vecs[2, :n]
    Q, Q_new = mats[0, :n, :n], mats[1, :n, :n]
    rho[:] = 0.0
    _eye_into(Q)
    q_id = True
    use_lim = has_limits and sat != SAT_NONE
    priority = use_lim and sat == SAT_PRIORITY
    for k in range(L):
        r0, r1 = level_ptr[k], level_ptr[k + 1]
        scales[k] = 1.0
        active = 0
        for i in range(r0, r1):
            if a[i] != 0.0:
                active += 1
        if active == 0:
            continue
        Jk = mats[2, :active, :n]
        ak, xk = vecs[3, :active], vecs[4, :active]
        c = 0
        amin = 1.0
        for i in range(r0, r1):
            if a[i] != 0.0:
                Jk[c] = J[i]
                ak[c] = a[i]
                xk[c] = xdot[i]
                amin = min(amin, a[i])
                c += 1
        if active == 1:
            _scalar_level(Jk[0], ak[0], xk[0], Q, q_id, rho, th, lam2, eta, delta, Q_new,
                          mats, vecs)
        else:
            full = amin == 1.0
            if not _undamped_level(Jk, ak, xk, full, Q, q_id, rho, th, lam2, eta, delta,
                                   Q_new, mats, vecs):
                d_g, Q_g = _general_level(Jk, ak, xk, full, Q, q_id, rho, th, lam2, eta)
                delta[:] = d_g
                Q_new[:, :] = Q_g
        for i in range(n):
            new_rho[i] = rho[i] + delta[i]
        if priority:
            inside = True
            for i in range(n):
                if not abs(new_rho[i]) <= limits[i]:
                    inside = False
            if not inside:
                alpha = _saturate(rho, delta, limits)
                scales[k] = alpha
                for i in range(n):
                    new_rho[i] = rho[i] + alpha * delta[i]
        rho[:] = new_rho
        Q, Q_new = Q_new, Q
        q_id = False
    if sat == SAT_UNIFORM and use_lim:
        ratio = 0.0
        for i in range(n):
            ratio = max(ratio, abs(rho[i]) / limits[i])
        if ratio > 1.0:
            for i in range(n):
                rho[i] = rho[i] / ratio
            for k in range(L):
                scales[k] = scales[k] / ratio
    u[:] = rho


@jit
def solve_levels(J: np.ndarray, a: np.ndarray, xdot: np.ndarray, level_ptr: np.ndarray,
                 th: float, lam: float, eta: float, sat: int, limits: np.ndarray,
                 has_limits: bool, u: np.ndarray, scales: np.ndarray) -> None:
    """:func:`solve_levels_ws` with scratch banks of its own."""
    m_max = 1
    for k in range(level_ptr.shape[0] - 1):
        m_max = max(m_max, level_ptr[k + 1] - level_ptr[k])
    sm, sv = bank_shapes(J.shape[1], m_max)
    solve_levels_ws(J, a, xdot, level_ptr, th, lam, eta, sat, limits, has_limits, u, scales,
                    np.empty(sm), np.empty(sv))
