"""The compiled pair passes of PairEvaluator (systems/rdf/_pairkernels.py) against its numpy
path and against finite differences: dense fields (compiled bases, the Euler-operator
gradient rows instead of the Hessian, compiled extension) and CP fields (one compiled pass),
with mixed orders and ranks in one padded batch, points inside, on and outside the unit ball,
tau > 0 (C^1 blending) and tau = 0 (the thesis' Eq. 3.40/3.62)."""

from __future__ import annotations

import numpy as np
import pytest

from ura.systems.rdf import RobotRdf
from ura.systems.rdf.bernstein import BernsteinField
from ura.systems.rdf.cp import CPField
from ura.systems.rdf.fast import PairEvaluator
from ura.systems.rdf.link import DEFAULT_TAU, LinkSdf, SdfBatch

PK = pytest.importorskip("ura.systems.rdf._pairkernels")
if not PK.AVAILABLE:  # pragma: no cover
    pytest.skip("numba not importable: the numpy path is used", allow_module_level=True)


@pytest.fixture(scope="module")
def rdf() -> RobotRdf:
    return RobotRdf.load("panda", order=8, train=False)


def pairs(batch: SdfBatch, rng: np.random.Generator, per_link: int = 300
          ) -> tuple[np.ndarray, np.ndarray]:
    """Link-sorted pairs and mesh-frame points [m]: inside the unit ball, just inside and
    outside its boundary, and far outside (normalised radii 0-3)."""
    link, pts = [], []
    for li, lk in enumerate(batch.links):
        nm = lk.model.normalisation
        d = rng.normal(size=(per_link, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        r = np.concatenate([rng.uniform(0, 1, per_link // 3),
                            1 + rng.uniform(-1e-3, 1e-3, per_link // 3),
                            rng.uniform(1, 3, per_link - 2 * (per_link // 3))])
        pts.append(nm.center + nm.scale * d * r[:, None])
        link.append(np.full(per_link, li))
    return np.concatenate(link), np.concatenate(pts)


def mixed_dense(rdf: RobotRdf, tau: float, rng: np.random.Generator) -> SdfBatch:
    """Panda links (their normalisations) with dense fields of orders 8, 5 and 3 mixed."""
    links = []
    for i, lk in enumerate(rdf._batch.links[:6]):
        o = (8, 5, 3)[i % 3]
        w = lk.model.weights[:o, :o, :o] + 0.01 * rng.normal(size=(o, o, o))
        links.append(LinkSdf(lk.model, "sphere", tau, BernsteinField(w)))
    return SdfBatch(links)


def mixed_cp(rdf: RobotRdf, tau: float, rng: np.random.Generator) -> SdfBatch:
    """CP fields of mixed orders and ranks (padded to the largest)."""
    links = []
    for i, lk in enumerate(rdf._batch.links[:6]):
        o, r = ((8, 16), (6, 5), (4, 9))[i % 3]
        links.append(LinkSdf(lk.model, "sphere", tau,
                             CPField(rng.normal(size=r), 0.5 * rng.normal(size=(3, o, r)))))
    return SdfBatch(links)


@pytest.mark.parametrize("kind", ["dense", "cp"])
@pytest.mark.parametrize("tau", [DEFAULT_TAU, 0.0])
def test_compiled_equals_numpy_path(rdf, kind, tau):
    rng = np.random.default_rng(3)
    batch = (mixed_dense if kind == "dense" else mixed_cp)(rdf, tau, rng)
    fast, ref = PairEvaluator(batch), PairEvaluator(batch, compiled=False)
    assert (fast._dk if kind == "dense" else fast._cpk) is not None
    assert ref._dk is None and ref._cpk is None
    link, p = pairs(batch, rng)
    v, g = fast.evaluate(link, p)
    v0, g0 = ref.evaluate(link, p)
    scale = np.abs(v0).max()
    np.testing.assert_allclose(v, v0, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(g, g0, rtol=0, atol=1e-10 * np.abs(g0).max())
    np.testing.assert_allclose(fast.values_t(link, p.T.copy()), v0, rtol=0,
                               atol=1e-12 * scale)
    # and against the per-link SdfBatch reference (another code path entirely)
    for li in (0, 1, 2):
        sel = link == li
        vl, gl = batch.links[li](p[sel])
        np.testing.assert_allclose(v[sel], vl, atol=1e-10)
        np.testing.assert_allclose(g[sel], gl, atol=1e-8)


def test_all_inside_and_empty(rdf):
    """A chunk without any point outside takes the value/gradient rows only."""
    rng = np.random.default_rng(4)
    batch = rdf._batch
    fast, ref = PairEvaluator(batch), PairEvaluator(batch, compiled=False)
    link, p = pairs(batch, rng, 90)
    x = (p - batch.st.centers[link]) / batch.st.scales[link, None]
    inside = np.linalg.norm(x, axis=1) < 0.99
    v, g = fast.evaluate(link[inside], p[inside])
    v0, g0 = ref.evaluate(link[inside], p[inside])
    np.testing.assert_allclose(v, v0, atol=1e-12)
    np.testing.assert_allclose(g, g0, atol=1e-10)
    v, g = fast.evaluate(np.zeros(0, int), np.zeros((0, 3)))
    assert v.shape == (0,) and g.shape == (0, 3)


@pytest.mark.parametrize("kind", ["dense", "cp"])
def test_compiled_gradient_matches_finite_differences(rdf, kind):
    """The gradient of the compiled pass is the derivative of its own values, inside, across
    the boundary (C^1 blending) and far outside."""
    rng = np.random.default_rng(5)
    batch = rdf._batch if kind == "dense" else rdf.compress(rank=16)._batch
    fast = PairEvaluator(batch)
    link, p = pairs(batch, rng, 60)
    _, g = fast.evaluate(link, p)
    eps = 1e-6
    fd = np.stack([(fast.evaluate(link, p + eps * e)[0] - fast.evaluate(link, p - eps * e)[0])
                   / (2 * eps) for e in np.eye(3)], axis=1)
    np.testing.assert_allclose(g, fd, atol=2e-6)


def test_robot_query_uses_the_compiled_pass_and_agrees(rdf):
    """RobotRdf.query (dense and CP) equals the same query through the numpy pair path."""
    rng = np.random.default_rng(6)
    q = rng.uniform(-1, 1, (2, 7))
    p = rng.uniform([-0.8, -0.8, -0.1], [0.8, 0.8, 1.2], (400, 3))
    for r in (rdf, rdf.compress(rank=8)):
        fast = r.query(q, p, gradient_q=True)
        saved = r._pairs
        r._pairs = PairEvaluator(r._batch, compiled=False)
        r._fk_cache = None
        try:
            ref = r.query(q, p, gradient_q=True)
        finally:
            r._pairs = saved
        np.testing.assert_allclose(fast.distance, ref.distance, atol=1e-12)
        np.testing.assert_allclose(fast.gradient_p, ref.gradient_p, atol=1e-10)
        np.testing.assert_allclose(fast.gradient_q, ref.gradient_q, atol=1e-10)
