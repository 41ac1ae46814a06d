"""CP compression beyond Eq. (3.82): the field-L2 metric and the sample refit (systems/rdf/cp)."""

from __future__ import annotations

import numpy as np
import pytest

from ura.systems.rdf.bernstein import BernsteinField, bernstein_basis
from ura.systems.rdf.cp import CPField, bernstein_gram, cp_als, cp_fit_samples


def _gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return (x + 1) / 2, w / 2


def _l2_field_error(w: np.ndarray, cp: CPField, nq: int = 16) -> float:
    """||f_W - f_CP||_L2 over [0, 1]^3 by tensor Gauss-Legendre quadrature (exact for the
    degree-2(N-1) integrand when nq >= N)."""
    x, wq = _gauss(nq)
    t = np.stack(np.meshgrid(x, x, x, indexing="ij"), -1).reshape(-1, 3)
    wt = (wq[:, None, None] * wq[None, :, None] * wq[None, None, :]).ravel()
    d = BernsteinField(w).evaluate(t, grad=False)[0] - cp.evaluate(t, grad=False)[0]
    return float(np.sqrt(np.sum(wt * d * d)))


def _smooth_weights(n: int, seed: int = 0) -> np.ndarray:
    """A sphere-like SDF's weights plus field-neutral-ish high-frequency noise (as least
    squares leaves in an ill-conditioned basis)."""
    g = np.linspace(0, 1, n)
    x, y, z = np.meshgrid(g, g, g, indexing="ij")
    w = np.sqrt((x - 0.5) ** 2 + (y - 0.45) ** 2 + 0.8 * (z - 0.55) ** 2) - 0.3
    rng = np.random.default_rng(seed)
    alt = (-1.0) ** (np.arange(n)[:, None, None] + np.arange(n)[None, :, None]
                     + np.arange(n)[None, None, :])
    return w + 0.2 * alt * rng.uniform(0.5, 1.0, w.shape)


def test_bernstein_gram_matches_quadrature() -> None:
    for n in (1, 2, 5, 12):
        x, wq = _gauss(n + 2)
        phi = bernstein_basis(x, n)[0]
        ref = phi.T @ (wq[:, None] * phi)
        np.testing.assert_allclose(bernstein_gram(n), ref, rtol=1e-12, atol=1e-15)
    with pytest.raises(ValueError):
        bernstein_gram(0)


def test_field_metric_is_the_field_l2_error_and_beats_frobenius() -> None:
    n, r = 8, 6
    w = _smooth_weights(n)
    frob = cp_als(w, r)
    field = cp_als(w, r, metric="field")
    # the transformed-tensor norm the fit minimises is the quadrature L2 error
    s = np.linalg.cholesky(bernstein_gram(n)).T
    dw = w - field.full()
    via_gram = float(np.linalg.norm(np.einsum("ai,bj,ck,ijk->abc", s, s, s, dw)))
    assert via_gram == pytest.approx(_l2_field_error(w, field), rel=1e-9)
    # for the same rank the field metric gives a clearly smaller field error, though a
    # larger weight (Frobenius) error
    assert _l2_field_error(w, field) < 0.8 * _l2_field_error(w, frob)
    assert np.linalg.norm(dw) > np.linalg.norm(w - frob.full())
    with pytest.raises(ValueError, match="metric"):
        cp_als(w, r, metric="max")


def test_sample_refit_recovers_an_exact_low_rank_field_and_never_gets_worse() -> None:
    rng = np.random.default_rng(3)
    n, r = 7, 3
    true = CPField(np.array([2.0, -1.0, 0.5]), rng.normal(size=(3, n, r)))
    t = rng.uniform(0, 1, (600, 3))
    y = true.evaluate(t, grad=False)[0]
    start = CPField(true.lam, true.factors + 0.05 * rng.normal(size=true.factors.shape))
    e0 = np.sum((start.evaluate(t, grad=False)[0] - y) ** 2)
    fit = cp_fit_samples(start, t, y, sweeps=150)
    e1 = np.sum((fit.evaluate(t, grad=False)[0] - y) ** 2)
    assert fit.rank == r and fit.order == n
    assert e1 <= e0
    t_new = rng.uniform(0, 1, (200, 3))
    np.testing.assert_allclose(fit.evaluate(t_new, grad=False)[0],
                               true.evaluate(t_new, grad=False)[0], atol=1e-4)
    # a refit from a field-metric start lowers the error on the fitted distribution
    w = _smooth_weights(n, 1)
    y2 = BernsteinField(w).evaluate(t, grad=False)[0]
    base = cp_als(w, 4, metric="field")
    before = np.sum((base.evaluate(t, grad=False)[0] - y2) ** 2)
    after = np.sum((cp_fit_samples(base, t, y2).evaluate(t, grad=False)[0] - y2) ** 2)
    assert after < before


def test_sample_refit_rejects_bad_input() -> None:
    cp = cp_als(_smooth_weights(5), 2)
    t = np.full((10, 3), 0.5)
    with pytest.raises(ValueError):
        cp_fit_samples(cp, t, np.zeros(9))
    with pytest.raises(ValueError):
        cp_fit_samples(cp, t, np.full(10, np.nan))
    with pytest.raises(ValueError):
        cp_fit_samples(cp, t, np.zeros(10), weights=-np.ones(10))


def test_panda_rank16_field_fit_meets_the_error_target_where_eq382_does_not() -> None:
    """Table 3.8's rank 16 on the Panda (N = 8): relative field error on near-surface
    points below 1e-2 with the field fit, several times below the weight fit (Eq. 3.82)."""
    from ura import models
    from ura.systems.rdf import RobotRdf

    rdf = RobotRdf.load("panda", 8, train=False)
    q = np.array(models.robot_info("panda").q_home)
    rng = np.random.default_rng(11)
    pts = []
    for x, name in zip(rdf.link_poses(q), rdf.link_names, strict=True):
        s = rdf.link_mesh(name).sample(60, seed=int(rng.integers(1 << 30)))
        s = s + rng.normal(scale=0.02, size=s.shape)
        pts.append(s @ x[:3, :3].T + x[:3, 3])
    p = np.concatenate(pts)
    d = rdf.query(q, p).distance
    fit = rdf.compress(rank=16, samples=1000)
    assert set(fit.cp_ranks.values()) == {16}
    fields = {i: cp_als(m.model.weights, 16) for i, m in enumerate(rdf.weights.meshes)}
    eq382 = RobotRdf(rdf.robot_name, rdf.weights, rdf.tree, rdf.joint_names, rdf.projection,
                     rdf.tau, fields, rdf.source)

    def rel(r: RobotRdf) -> float:
        return float(np.sqrt(np.mean((r.query(q, p).distance - d) ** 2) / np.mean(d**2)))

    e_fit, e_382 = rel(fit), rel(eq382)
    assert e_fit < 1e-2
    assert e_fit < 0.3 * e_382
