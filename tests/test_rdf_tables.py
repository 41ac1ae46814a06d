"""The baselines of thesis Table 3.7 (:mod:`ura.systems.rdf.baselines`) are proper fits of the
same repaired meshes, and the table rows carry the thesis's values beside ours (issue 20)."""

from __future__ import annotations

import numpy as np
import pytest

from ura.systems.rdf import RobotRdf
from ura.systems.rdf import baselines as bl
from ura.systems.rdf.accuracy import sample_heldout
from ura.systems.rdf.meshes import MeshSdf
from ura.systems.rdf.tables import (
    THESIS_TABLE_3_6,
    THESIS_TABLE_3_6_NOTES,
    THESIS_TABLE_3_7,
    RobotExact,
    env_points,
    table_3_7,
)

LINK = "panda_link4"
SEED = 63_000


@pytest.fixture(scope="module")
def rdf() -> RobotRdf:
    return RobotRdf.load("panda", order=8, train=False)


@pytest.fixture(scope="module")
def mesh_sdf(rdf):
    mesh = rdf.link_mesh(LINK)
    sdf = MeshSdf(mesh)
    h = sample_heldout(mesh, sdf, 300, 300, np.random.default_rng(SEED))
    return mesh, sdf, h


def test_sphere_set_is_inscribed_and_the_greedy_fit_improves(mesh_sdf):
    """Every sphere lies inside the link (its distance is an upper bound of the exact one
    everywhere, to float rounding) and the mean surface-band error falls as spheres are
    added (nested greedy prefixes): 24 spheres at most half the error of 3."""
    mesh, sdf, h = mesh_sdf
    ss = bl.fit_sphere_set(mesh, 24, np.random.default_rng(SEED + 1), sdf, 600, 600)
    assert len(ss) == 24 and np.all(ss.radii > 0)
    u = ss.distance(h.p)
    assert np.all(u >= h.f - 1e-9)
    near = np.abs(h.f) <= 0.01
    err = [np.mean(ss.prefix(k).distance(h.p[near]) - h.f[near]) for k in (3, 8, 24)]
    assert err[0] > err[1] > err[2] and err[2] < 0.5 * err[0], err


def test_capsule_fit_beats_its_start(mesh_sdf):
    """The least-squares capsule's surface residual is below the principal-axis start's and
    its band error is a few mm, not a strawman's cm."""
    mesh, _, h = mesh_sdf
    rng = np.random.default_rng(SEED + 2)
    cap = bl.fit_capsule(mesh, rng)
    s = bl.surface_points(mesh, 2000, rng)
    mu = s.mean(0)
    ax = np.linalg.svd(s - mu)[2][0]
    t = (s - mu) @ ax
    start = bl.Capsule(mu + t.min() * ax, mu + t.max() * ax,
                       float(np.median(np.linalg.norm(s - mu - t[:, None] * ax, axis=1))))
    assert np.sqrt(np.mean(cap.distance(s) ** 2)) < np.sqrt(np.mean(start.distance(s) ** 2))
    band = (h.f > 0) & (h.f <= 0.03)
    assert np.mean(np.abs(cap.distance(h.p[band]) - h.f[band])) < 0.015


def test_voxel_grid_exact_at_nodes_and_two_levels(mesh_sdf):
    """The trilinear grid reproduces the exact distance at its nodes (1e-12 m); inside its
    box the fine level answers, outside the coarse outer level (not the box fallback): a
    point 30 cm away is within the outer grid's interpolation error (5 mm) of exact."""
    mesh, sdf, _ = mesh_sdf
    outer = bl.VoxelSdf(mesh, 0.04, 0.4, sdf)
    vox = bl.VoxelSdf(mesh, 0.02, 0.03, sdf, outer)
    i = np.array([[1, 2, 3], [0, 0, 0], [4, 1, 2]])
    nodes = vox.lo + vox.h * i
    np.testing.assert_allclose(vox.distance(nodes), vox.values[tuple(i.T)], rtol=0, atol=1e-12)
    far = np.asarray(mesh.bounds[1]) + np.array([0.3, 0.0, 0.0])
    np.testing.assert_allclose(vox.distance(far[None]), sdf(far[None]), rtol=0, atol=0.005)
    assert vox.n_voxels == int(np.prod(vox.shape)) + outer.n_voxels


def test_table_3_7_rows_carry_the_thesis_values(rdf):
    """One low-resolution row per method on 60 environment points whose exact distance to the
    robot is in (0, 40 cm]; MAE finite, the RDF's below the coarse sphere set's, the thesis's
    values beside."""
    exact = RobotExact(rdf)
    q = np.zeros(7)
    p, f = env_points(exact, q, 60, np.random.default_rng(SEED + 3))
    assert len(p) == 60 and np.all((f > 0) & (f <= 0.4))
    rows = table_3_7(lambda order: rdf if order == 8 else None, q[None], ("L",), 1,
                     n_env=60, quick=True)
    by = {r["method"]: r for r in rows}
    assert set(by) == {"point_to_point", "sphere_to_point", "voxel", "segment_to_point",
                       "rdf_to_point"}
    for m, r in by.items():
        assert np.isfinite(r["mae_mm"]) and r["time_ms"] > 0
        assert r["thesis"]["mae_mm"] == THESIS_TABLE_3_7[(m, "L")][1]
    assert by["rdf_to_point"]["mae_mm"] < by["sphere_to_point"]["mae_mm"]
    # issue 20 (B2): our voxel row is a link SDF grid, the thesis's beside it Sphere-to-Voxel
    assert "SDF" in by["voxel"]["label"]
    assert by["voxel"]["thesis_label"].startswith("Sphere-to-Voxel")
    assert all(r["label"] and r["thesis_label"] for r in rows)


def test_thesis_table_notes_match_the_printed_values():
    """The Table 3.6 rows noted as inconsistent are exactly those whose printed spherical max
    is below the mean (plus the order-16 speed-up that disagrees with its times by > 2x);
    the thesis's Sphere-to-Sphere rows (L/M/H) are carried with its values."""
    bad = {(o, n, col) for o, rows in THESIS_TABLE_3_6.items() for n, r in rows.items()
           for col, k in (("spherical", 0), ("ellipsoidal", 3))
           if r is not None and r[k] < r[k + 1]}
    assert bad == {(8, 1000, "spherical"), (8, 10000, "spherical"), (8, 1000000, "spherical"),
                   (8, 10000, "ellipsoidal")}
    for o, n, col in bad:
        assert f"{col} max" in THESIS_TABLE_3_6_NOTES[o, n]
    assert {k for k in THESIS_TABLE_3_6_NOTES if k[0] == 8} == {(o, n) for o, n, _ in bad}
    assert THESIS_TABLE_3_7[("sphere_to_sphere", "L")][1:] == (105, 32, 0.1)
    assert THESIS_TABLE_3_7[("sphere_to_sphere", "H")][1:] == (21, 1, 2.9)
