"""The cable model's forces and stability bound (thesis Eq. 3.1-3.6), without Drake."""

from __future__ import annotations

import numpy as np
import pytest

from ura.systems.dlo.model import (
    CableParams,
    cable_forces,
    elastic_energy,
    elastic_gradient,
    params_arrays,
    straight_cable,
)
from ura.systems.dlo.stability import (
    explicit_step_bound,
    gershgorin_eigenvalue,
    simulate_explicit,
    stiffness_eigenvalue,
)


def _random_state(p: CableParams, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = straight_cable(p, [0.0, 0.0, 0.0], [1.0, 0.2, 0.0])
    x += 0.3 * p.segment_length * rng.standard_normal(x.shape)
    return x, rng.standard_normal(x.shape)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gradient_matches_finite_differences_of_the_energy(seed: int) -> None:
    """Exact gradient (stretch + bending + plate + attachment) vs central differences."""
    p = CableParams(n=7, youngs_modulus=50e6, plate_z=-0.02)
    pa = params_arrays(p)
    x, _ = _random_state(p, seed)
    idx = np.array([0, p.n - 1], np.int64)
    ap = x[idx] + 0.01
    g = elastic_gradient(x, pa, idx, ap)
    h, fd = 1e-7, np.zeros_like(x)
    for i in range(p.n):
        for k in range(3):
            xp, xm = x.copy(), x.copy()
            xp[i, k] += h
            xm[i, k] -= h
            fd[i, k] = (elastic_energy(xp, pa, idx, ap) - elastic_energy(xm, pa, idx, ap)) / (2 * h)
    # central differences: O(h^2) truncation + round-off ~ eps * E / h; relative 1e-6 is ample
    assert np.abs(g - fd).max() < 1e-6 * np.abs(g).max(), (np.abs(g - fd).max(), np.abs(g).max())
    assert (x[:, 2] < p.plate_z + p.radius).any()  # the plate term was exercised


def test_bending_alone_matches_the_angle_energy() -> None:
    """Three masses, no stretch: E = k_b beta^2 / 2 with beta the angle of Eq. 3.5, and the
    gradient vanishes on a straight cable (finite at s -> 0)."""
    p = CableParams(n=3)
    pa = params_arrays(p)
    beta = 0.3
    l0 = p.segment_length
    x = np.array([[0, 0, 0], [l0, 0, 0], [l0 + l0 * np.cos(beta), l0 * np.sin(beta), 0]])
    e = elastic_energy(x, pa, np.zeros(0, np.int64), np.zeros((0, 3)))
    assert e == pytest.approx(0.5 * p.k_b * beta**2, rel=1e-9)
    straight = straight_cable(p, [0, 0, 0], [0, 0, 1])
    g = elastic_gradient(straight, pa, np.zeros(0, np.int64), np.zeros((0, 3)))
    assert np.abs(g).max() < 1e-9 * p.k_s * l0


@pytest.mark.parametrize("gap", [0.0, 1e-13, 1e-11])
def test_bending_force_at_and_near_a_fold_is_finite(gap: float) -> None:
    """Three masses, the second segment folded back onto the first (beta = pi - gap; gap > 0
    in a rotated frame so the cross product is not axis-aligned): the bending force is finite;
    near the fold (gap > 0) it is the formula's k_b beta / |b| on the last mass (below the
    s-threshold, where 1 / max(c, 1e-300) used to give ~1e284 N); at the exact fold (gap = 0,
    axis-aligned: s == 0 exactly) no bending force (the direction is undefined; any s > 0,
    even from rounding, gives the k_b pi / |b| of the near fold)."""
    p = CableParams(n=3)
    pa = params_arrays(p)
    pa[1] = 0.0  # bending only
    l0 = p.segment_length
    rot, _ = np.linalg.qr(np.random.default_rng(0).standard_normal((3, 3)))
    if gap == 0.0:
        rot = np.eye(3)
    b = 0.9 * l0 * np.array([-np.cos(gap), np.sin(gap), 0.0])
    x = np.array([[0.0, 0.0, 0.0], [l0, 0.0, 0.0], [l0 + b[0], b[1], 0.0]]) @ rot.T
    g = elastic_gradient(x, pa, np.zeros(0, np.int64), np.zeros((0, 3)))
    assert np.all(np.isfinite(g))
    assert np.abs(g.sum(axis=0)).max() < 1e-9 * p.k_b / l0  # internal: no net force
    expected = p.k_b * (np.pi - gap) / (0.9 * l0) if gap > 0 else 0.0
    # rounding of the rotated positions moves the fold by ~1e-17 m: s, hence the direction,
    # is only known to ~1e-16 / gap; the magnitude k_b beta / |b| to 1e-3 is ample
    assert np.linalg.norm(g[2]) == pytest.approx(expected, rel=1e-3, abs=1e-9 * p.k_b / l0)


def test_forces_balance_and_dissipation_is_nonnegative() -> None:
    """Internal forces sum to zero (Newton's third law): the net force is gravity + damping;
    the dissipated power is k_d |v|^2 without contact or anchors."""
    p = CableParams(n=8, damping=0.01)
    pa = params_arrays(p)
    x, v = _random_state(p, 3)
    f, pd, _ = cable_forces(x, v, pa, np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)))
    expected = -p.damping * v.sum(axis=0) + np.array([0, 0, -p.n * p.mass * p.gravity])
    assert np.allclose(f.sum(axis=0), expected, atol=1e-9 * np.abs(f).max())
    assert pd == pytest.approx(p.damping * float(np.sum(v * v)), rel=1e-12)


def test_bound_eigenvalue_vs_gershgorin_and_the_cfl_scaling() -> None:
    """The Hessian's lambda_max lies below Gershgorin's bound and close to the axial chain's
    4 k_s / m; the step bound scales as l0 sqrt(rho / E) (CFL)."""
    p = CableParams(youngs_modulus=1002.6e6, n=10)
    x0 = straight_cable(p, [0, 0, 0], [1, 0, 0])
    lam = stiffness_eigenvalue(p, x0, np.array([0]))
    assert lam < gershgorin_eigenvalue(p) * (1 + 1e-6)
    assert 0.8 * 4 * p.k_s / p.mass < lam
    b1 = explicit_step_bound(p, anchor_idx=np.array([0]), method="modal")
    b4 = explicit_step_bound(p.with_(youngs_modulus=4 * 1002.6e6), anchor_idx=np.array([0]),
                             method="modal")
    assert b4 == pytest.approx(b1 / 2, rel=0.02)  # the anchor spring adds ~1 %


@pytest.mark.parametrize("factor,stable", [(0.9, True), (1.1, False)])
def test_explicit_outcome_follows_the_bound(factor: float, stable: bool) -> None:
    """Semi-implicit Euler just below / above the computed bound: stable / unstable."""
    p = CableParams(youngs_modulus=100e6, n=8, damping=1e-4)
    x0 = straight_cable(p, [0, 0, 1], [1, 0, 0])
    bound = explicit_step_bound(p, x0, np.array([0]))
    rng = np.random.default_rng(0)
    v0 = 1e-3 * rng.standard_normal(x0.shape)  # excites every mode
    run = simulate_explicit(p, x0, v0, factor * bound, 0.2, np.array([0]))
    assert run.stable is stable, run.seconds_to_instability
