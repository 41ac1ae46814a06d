"""Committed Panda weights at the higher orders (N = 12, 16): near-surface accuracy against
the exact distance of the repaired meshes and agreement of the fast query paths."""

from __future__ import annotations

import numpy as np
import pytest

from ura import models
from ura.systems.rdf import MissingWeightsError, RobotRdf
from ura.systems.rdf.meshes import MeshSdf
from ura.systems.rdf.training import band_samples

TARGET_MAE = {12: 6e-3, 16: 4e-3}  # [m] mean |error| within 5 cm of the surface (issue)


@pytest.mark.parametrize("order", [12, 16])
def test_higher_order_weights(order):
    try:
        rdf = RobotRdf.load("panda", order=order, train=False)
    except MissingWeightsError:
        pytest.skip(f"no committed panda_N{order} weights")
    assert all(m.model.order == order for m in rdf.weights.meshes)
    size = sum(rdf.source.with_suffix(e).stat().st_size for e in (".npz", ".json"))
    assert size < 10e6, f"panda_N{order} weights are {size / 1e6:.1f} MB (committed: < 10 MB)"
    rng = np.random.default_rng(order)
    errs = []
    for name in rdf.link_names[::2]:
        mesh = rdf.link_mesh(name)
        p, f = band_samples(mesh, MeshSdf(mesh), 0.05, 400, rng)
        errs.append(np.abs(rdf.link_sdf(name, p)[0] - f))
    assert np.concatenate(errs).mean() < TARGET_MAE[order]
    q = np.array(models.robot_info("panda").q_home)
    p = rng.uniform([-0.6, -0.6, 0.0], [0.6, 0.6, 1.1], (300, 3))
    full = rdf.query(q, p)
    x = rdf.link_poses(q)[4]
    d, _ = rdf.link_sdf(rdf.link_names[4], (p - x[:3, 3]) @ x[:3, :3])
    np.testing.assert_allclose(full.distance[0, 4], d, atol=1e-12)
    lm = rdf.link_minima(q, p, 0.3)
    ok = lm.found
    np.testing.assert_allclose(lm.distance[ok], full.distance[0, ok, lm.index[ok]], atol=1e-12)
