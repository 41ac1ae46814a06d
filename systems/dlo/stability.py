"""Explicit fixed-step integration of the cable and its stability (thesis Sec. 3.1.3, Table 3.1).

The thesis's setting is a fixed-step explicit scheme; we take the semi-implicit (symplectic)
Euler step that PhysX (Isaac Sim) and ODE (Gazebo) use for particles::

    v_{k+1} = v_k + dt a(x_k, v_k),   x_{k+1} = x_k + dt v_{k+1}.

For one linear mode ``x'' + gamma x' + lambda x = 0`` (gamma = k_d / m, lambda an eigenvalue of
the mass-normalised stiffness M^-1 K) the step is stable iff ``lambda dt^2 + 2 gamma dt < 4``
(trace/determinant of the 2x2 step matrix), so the largest stable step is
``dt_max = (sqrt(gamma^2 + 4 lambda_max) - gamma) / lambda_max`` (``2 / omega_max`` without
damping). :func:`explicit_step_bound` computes it from the Hessian of the elastic energy at
the initial configuration (exact gradient, central differences), or from a Gershgorin bound;
its default ("exact") bisects on the spectral radius of the linearised step matrix, which
also accounts for the attachment dampers (a light anchored mass with c_a / m >> k_d / m).

Plate (``plate_contact``: every mass resting on the plate, the worst case of a laid cable): the
contact spring adds k_c / m to its z stiffness, the contact damper c_c / m to its z damping, and
the regularised friction ``mu F_n v_t / sqrt(|v_t|^2 + v_eps^2)`` linearised at rest (F_n = m g)
is a damper of rate ``mu g / v_eps`` (4905 1/s for mu = 0.5, v_eps = 1 mm/s) on x and y: alone it
caps the semi-implicit step at ``2 v_eps / (mu g)`` (0.41 ms), above which a resting mass's
tangential velocity flips sign every step without decaying.

Instability criterion (:func:`simulate_explicit`): the state turns non-finite, a segment is
stretched beyond twice its rest length, or the mechanical energy (kinetic + elastic +
gravity) rises above its initial value by more than ``energy_tol`` x (M g L) (without input,
with fixed anchors, it can only fall, bar the O(dt^2) oscillation of the symplectic step).
A saturating high-frequency growth (forward Euler's row 4 below: the axial modes grow until the
springs' nonlinearity caps them at a stretch of a few %, ~40 m/s between neighbours) is caught
by the energy criterion: its kinetic energy (~10 J) is ~25 x M g L above the start.

The rival reading of the thesis's "explicit" (``scheme="forward"``): FORWARD Euler, ``x_{k+1} =
x_k + dt v_k, v_{k+1} = v_k + dt a(x_k, v_k)``, unconditionally unstable without damping: per
mode it grows at ``~(lambda dt - gamma) / 2`` [1/s] (for ``lambda dt^2, gamma dt << 1``), so the
damping decides. :func:`step_growth_rate` gives the linearised growth rate of either scheme.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ura.systems.common.numba_jit import jit

from .model import (
    FRICTION_V_EPS,
    CableParams,
    elastic_energy,
    elastic_gradient,
    forces_into,
    params_arrays,
)

__all__ = ["ExplicitRun", "explicit_step_bound", "stiffness_eigenvalue", "simulate_explicit",
           "gershgorin_eigenvalue", "step_growth_rate", "friction_damping_rate", "SCHEMES"]

SCHEMES = ("semi_implicit", "forward")  # Euler variants of simulate_explicit


def _hessian(x0: np.ndarray, pa: np.ndarray, idx: np.ndarray, ap: np.ndarray) -> np.ndarray:
    """Hessian (3n, 3n) of the elastic energy [N/m]: central differences of the exact
    gradient, symmetrised."""
    n = x0.shape[0]
    h = 1e-7 * max(pa[2], 1e-6)
    H = np.zeros((3 * n, 3 * n))
    for j in range(3 * n):
        xp, xm = x0.copy(), x0.copy()
        xp.reshape(-1)[j] += h
        xm.reshape(-1)[j] -= h
        H[:, j] = (elastic_gradient(xp, pa, idx, ap) - elastic_gradient(xm, pa, idx, ap)
                   ).reshape(-1) / (2 * h)
    return 0.5 * (H + H.T)


def stiffness_eigenvalue(p: CableParams, x0: np.ndarray, anchor_idx: np.ndarray | None = None
                         ) -> float:
    """lambda_max of M^-1 K at ``x0`` (n, 3) [1/s^2], K the elastic Hessian (anchors at
    their masses' positions, i.e. unstretched attachment springs)."""
    pa = params_arrays(p)
    idx = np.zeros(0, np.int64) if anchor_idx is None else np.asarray(anchor_idx, np.int64)
    H = _hessian(np.asarray(x0, float), pa, idx, np.asarray(x0, float)[idx])
    return float(np.linalg.eigvalsh(H)[-1]) / p.mass


def gershgorin_eigenvalue(p: CableParams, anchored: bool = True,
                          plate_contact: bool = False) -> float:
    """A closed-form upper bound of lambda_max [1/s^2]: Gershgorin's row sums of the straight
    cable's stiffness (axial: 4 k_s; bending: the 1-4-6-4-1 stencil of k_b / l0^2, sum 16;
    plus the attachment spring, plus the plate's contact spring) over m."""
    lam = 4.0 * p.k_s + 16.0 * p.k_b / p.segment_length**2
    if anchored:
        lam += p.attachment_stiffness
    if plate_contact:
        lam += p.contact_stiffness
    return lam / p.mass


def friction_damping_rate(p: CableParams) -> float:
    """mu g / v_eps [1/s]: the regularised Coulomb friction of a mass resting on the plate
    (F_n = m g), linearised at v_t = 0, as a damping rate (model.FRICTION_V_EPS)."""
    return p.friction * p.gravity / FRICTION_V_EPS


def _damping_rates(p: CableParams, anchor_idx: np.ndarray | None,
                   plate_contact: bool = False) -> np.ndarray:
    """Per-coordinate damping rate (3n,) [1/s]: k_d / m, plus c_a / m at anchored masses,
    plus (``plate_contact``) friction on x, y and contact damping on z at every mass."""
    g = np.full(3 * p.n, p.damping / p.mass)
    for i in ([] if anchor_idx is None else np.asarray(anchor_idx) % p.n):
        g[3 * i: 3 * i + 3] += p.attachment_c / p.mass
    if plate_contact:
        g[0::3] += friction_damping_rate(p)
        g[1::3] += friction_damping_rate(p)
        g[2::3] += p.contact_damping / p.mass
    return g


def _spectral_radius(A: np.ndarray, b: np.ndarray, dt: float, scheme: str = "semi_implicit"
                     ) -> float:
    """Spectral radius of the Euler step matrix (``scheme`` semi-implicit or forward) of
    x'' + diag(b) x' + A x = 0."""
    m = A.shape[0]
    eye = np.eye(m)
    D = eye - dt * np.diag(b)
    if scheme == "forward":
        S = np.block([[eye, dt * eye], [-dt * A, D]])
    else:
        S = np.block([[eye - dt * dt * A, dt * D], [-dt * A, D]])
    return float(np.abs(np.linalg.eigvals(S)).max())


def step_growth_rate(p: CableParams, x0: np.ndarray, anchor_idx: np.ndarray | None, dt: float,
                     scheme: str = "semi_implicit") -> float:
    """ln(spectral radius) / dt [1/s] of the linearised Euler step (``scheme`` in
    :data:`SCHEMES`) at ``x0`` (n, 3) [m], anchors' springs and dampers included: > 0 grows
    (unstable), <= 0 does not (a mode of growth g reaches e-fold in 1 / g seconds)."""
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
    pa = params_arrays(p)
    idx = np.zeros(0, np.int64) if anchor_idx is None else np.asarray(anchor_idx, np.int64)
    x0 = np.asarray(x0, float)
    A = _hessian(x0, pa, idx, x0[idx]) / p.mass
    return math.log(_spectral_radius(A, _damping_rates(p, anchor_idx), dt, scheme)) / dt


def explicit_step_bound(p: CableParams, x0: np.ndarray | None = None,
                        anchor_idx: np.ndarray | None = None, method: str = "exact",
                        plate_contact: bool = False) -> float:
    """Largest stable step [s] of the semi-implicit Euler scheme, linearised at ``x0`` (default
    a straight horizontal cable). ``method``: "exact" (bisection on the spectral radius of the
    step matrix with the Hessian K and the damping of every mass, anchors' dampers included),
    "modal" (module docstring's formula with lambda_max and gamma = k_d / m), "gershgorin"
    (the formula with Gershgorin's lambda and the largest damping rate: conservative).
    ``plate_contact``: every mass also rests on the plate (module docstring: contact spring
    and damper, friction as a damper of rate mu g / v_eps); needs ``p.plate_z``."""
    if plate_contact and p.plate_z is None:
        raise ValueError("plate_contact needs a cable with a plate (CableParams.plate_z)")
    if x0 is None:
        x0 = np.zeros((p.n, 3))
        x0[:, 0] = np.arange(p.n) * p.segment_length
    rates = _damping_rates(p, anchor_idx, plate_contact)
    if method == "gershgorin":
        anchored = anchor_idx is not None and len(anchor_idx) > 0
        lam = gershgorin_eigenvalue(p, anchored=anchored, plate_contact=plate_contact)
        gamma = float(rates.max())
        return (math.sqrt(gamma**2 + 4.0 * lam) - gamma) / lam
    pa = params_arrays(p)
    idx = np.zeros(0, np.int64) if anchor_idx is None else np.asarray(anchor_idx, np.int64)
    A = _hessian(np.asarray(x0, float), pa, idx, np.asarray(x0, float)[idx]) / p.mass
    if plate_contact:  # the contact spring on every z (x0 need not touch the plate)
        A[2::3, 2::3] += np.eye(p.n) * p.contact_stiffness / p.mass
    lam = float(np.linalg.eigvalsh(A)[-1])
    gamma = p.damping / p.mass
    modal = (math.sqrt(gamma**2 + 4.0 * lam) - gamma) / lam
    if method == "modal":
        return modal
    # bracket: the formula with the largest damping rate (below), the undamped 2 / omega_max
    # (above; grown while still stable), then bisection to 1 % (the rules use half of it)
    g_max = float(rates.max())
    lo, hi = (math.sqrt(g_max**2 + 4.0 * lam) - g_max) / lam, 2.0 / math.sqrt(lam)
    if _spectral_radius(A, rates, lo) > 1.0 + 1e-9:
        lo = 0.0
    while _spectral_radius(A, rates, hi) <= 1.0 + 1e-9:
        lo, hi = hi, 1.5 * hi
    while hi - lo > 1e-2 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _spectral_radius(A, rates, mid) <= 1.0 + 1e-9 else (lo, mid)
    return lo


@jit
def _integrate(x: np.ndarray, v: np.ndarray, pa: np.ndarray, idx: np.ndarray, ap: np.ndarray,
               dt: float, steps: int, record_every: int, e_limit: float, stretch_limit: float,
               forward: bool = False) -> tuple:
    """Semi-implicit (``forward`` False) or forward Euler, fixed anchors. Returns (steps done,
    failed flag, records (R, 8): t, kinetic, elastic, gravity, dissipated, tip x, y, z)."""
    n = x.shape[0]
    m, grav = pa[0], pa[5]
    av = np.zeros_like(ap)
    f = np.empty_like(x)
    fa = np.zeros_like(ap)
    R = steps // record_every + 2
    rec = np.full((R, 8), np.nan)
    diss = 0.0
    r = 0
    for k in range(steps + 1):
        pd = forces_into(x, v, pa, idx, ap, av, f, fa)
        if k % record_every == 0 or k == steps:
            kin = 0.0
            zsum = 0.0
            bad = False
            for i in range(n):
                zsum += x[i, 2]
                for j in range(3):
                    kin += v[i, j] * v[i, j]
                    if not math.isfinite(x[i, j]) or not math.isfinite(v[i, j]):
                        bad = True
            kin *= 0.5 * m
            if not bad:
                for i in range(n - 1):
                    d = x[i + 1] - x[i]
                    if math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2) > stretch_limit * pa[2]:
                        bad = True
            finite = True
            for i in range(n):
                for j in range(3):
                    finite = finite and math.isfinite(x[i, j])
            el = elastic_energy(x, pa, idx, ap) if finite else np.inf
            mech = kin + el + m * grav * zsum
            if r < R:  # (a failing sample too: energies non-finite where the state is)
                rec[r, 0] = k * dt
                rec[r, 1] = kin
                rec[r, 2] = el
                rec[r, 3] = m * grav * zsum
                rec[r, 4] = diss
                rec[r, 5:8] = x[n - 1]
            if bad or not math.isfinite(mech) or mech > e_limit:
                return k, True, rec[: r + 1]
            if r < R:
                r += 1
        if k == steps:
            break
        for i in range(n):
            for j in range(3):
                if forward:  # x from the old velocity
                    x[i, j] += dt * v[i, j]
                    v[i, j] += dt * f[i, j] / m
                else:
                    v[i, j] += dt * f[i, j] / m
                    x[i, j] += dt * v[i, j]
        diss += dt * pd
    return steps, False, rec[:r]


@dataclass
class ExplicitRun:
    """Outcome of :func:`simulate_explicit`: stable over the horizon, time of the instability
    [s] (None if stable), records (R, 8) [t, E_kin, E_el, E_grav, E_diss, tip xyz]."""

    stable: bool
    seconds_to_instability: float | None
    records: np.ndarray


def simulate_explicit(p: CableParams, x0: np.ndarray, v0: np.ndarray, dt: float, horizon: float,
                      anchor_idx: np.ndarray | None = None, record_dt: float = 1e-3,
                      energy_tol: float = 0.01, stretch_limit: float = 2.0,
                      scheme: str = "semi_implicit") -> ExplicitRun:
    """Integrate with the Euler step ``dt`` [s] (``scheme`` "semi_implicit" or "forward") for
    ``horizon`` [s], anchors fixed at the anchored masses' initial positions; instability as
    in the module docstring."""
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
    pa = params_arrays(p)
    idx = np.zeros(0, np.int64) if anchor_idx is None else np.asarray(anchor_idx, np.int64)
    x, v = np.array(x0, float), np.array(v0, float)
    ap = x[idx].copy()
    kin = 0.5 * p.mass * float(np.sum(v * v))
    e0 = kin + elastic_energy(x, pa, idx, ap) + p.mass * p.gravity * float(np.sum(x[:, 2]))
    scale = p.total_mass * p.gravity * p.length
    steps = int(round(horizon / dt))
    every = max(1, int(round(record_dt / dt)))
    done, failed, rec = _integrate(x, v, pa, idx, ap, float(dt), steps, every,
                                   e0 + energy_tol * scale, stretch_limit, scheme == "forward")
    return ExplicitRun(not failed, float(done * dt) if failed else None, rec)
