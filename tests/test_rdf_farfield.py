"""The exact far field of the RDF (issue 20, :mod:`ura.systems.rdf.farfield`): the shell
table reproduces the exact distance at its nodes, the blended link field is continuous and
far more accurate 3-40 cm from the link than the plain extension, its gradient follows the
exact one, and every query path (query, link_sdf, link_minima, filter_points) evaluates the
same function. Small tables of one or two links (the full ones take ~2 min per robot to build)."""

from __future__ import annotations

import numpy as np
import pytest
from rdf_helpers import minima_reference, workspace_cloud

from ura import models
from ura.systems.rdf import RobotRdf
from ura.systems.rdf.accuracy import sample_heldout
from ura.systems.rdf.farfield import D0, D1, blend, build_far_field
from ura.systems.rdf.meshes import MeshSdf

Q_HOME = np.array(models.robot_info("panda").q_home)
LINKS = ("panda_link4", "panda_hand")
SEED = 61_000  # neither the benchmark's, the calibration's nor the training's


@pytest.fixture(scope="module")
def plain() -> RobotRdf:
    return RobotRdf.load("panda", order=8, train=False)


@pytest.fixture(scope="module")
def tables(plain) -> dict:
    """Far fields (grid 17, 56 radii: 97k exact queries each, ~3 s) of the LINKS' meshes."""
    out = {}
    for name in LINKS:
        i = plain.weights.links[name][0]
        m = plain.weights.meshes[i]
        out[i] = build_far_field(m.mesh, m.model.normalisation, grid=17, radii=56)
    return out


@pytest.fixture(scope="module")
def far(plain, tables) -> RobotRdf:
    return RobotRdf(plain.robot_name, plain.weights, plain.tree, plain.joint_names,
                    far_fields=tables)


def test_table_is_exact_at_its_nodes(plain, tables):
    """At the grid nodes the trilinear interpolant is the stored exact distance (to float
    rounding of the node coordinates, 1e-9 in normalised units)."""
    name = LINKS[0]
    i = plain.weights.links[name][0]
    ff, m = tables[i], plain.weights.meshes[i]
    rng = np.random.default_rng(SEED)
    face, iu, iv, it = (rng.integers(0, 6, 50), rng.integers(0, ff.grid, 50),
                        rng.integers(0, ff.grid, 50), rng.integers(0, len(ff.t), 50))
    g = np.linspace(-1.0, 1.0, ff.grid)
    a = face // 2
    d = np.zeros((50, 3))
    rows = np.arange(50)
    d[rows, a] = np.where(face % 2, -1.0, 1.0)
    d[rows, (a + 1) % 3], d[rows, (a + 2) % 3] = g[iu], g[iv]
    x = d / np.linalg.norm(d, axis=1)[:, None] * np.exp(ff.t[it])[:, None]
    v, _ = ff.evaluate(x)
    np.testing.assert_allclose(v, ff.values[face, iu, iv, it], rtol=0, atol=1e-9)
    exact = MeshSdf(m.mesh)(m.model.normalisation.center + m.model.normalisation.scale * x)
    np.testing.assert_allclose(v * m.model.normalisation.scale, exact, rtol=0, atol=1e-9)


def test_far_bands_accuracy_and_near_band_unchanged(plain, far):
    """On held-out points 3-40 cm from the link the far field's max relative error is below
    5 % (the issue's goal; the coarse test table's own interpolation error is ~2 %) and at
    most a quarter of the plain extension's; within D0 of the surface the field is the fit's
    own (the blend weight is 0 there: identical to rounding)."""
    for li, name in enumerate(LINKS):
        mesh = far.link_mesh(name)
        h = sample_heldout(mesh, MeshSdf(mesh), 400, 800, np.random.default_rng(SEED + li))
        fp, ff = plain.link_sdf(name, h.p)[0], far.link_sdf(name, h.p)[0]
        sel = (h.f > 0.03) & (h.f <= 0.40)
        rel_p = np.max(np.abs(fp[sel] - h.f[sel]) / h.f[sel])
        rel_f = np.max(np.abs(ff[sel] - h.f[sel]) / h.f[sel])
        assert rel_f < 0.05, (name, rel_f)
        assert rel_f < 0.25 * rel_p, (name, rel_f, rel_p)
        # closer than D0 - 5 mm to the surface by the exact distance (the table's own error,
        # below 5 mm there, decides the weight) the blend is off
        near = h.f < D0 - 0.005
        np.testing.assert_allclose(ff[near], fp[near], rtol=0, atol=1e-12)


def test_blend_is_continuous_and_its_gradient_consistent():
    """The blended value is C^0 across the blend's edges (distances D0 and D0 + D1), and its
    gradient is the derivative of the blend (finite differences, with linear test fields
    whose gradients are exact)."""
    rng = np.random.default_rng(SEED + 7)
    x = rng.normal(size=(400, 3))
    x *= (rng.uniform(0.0, 0.3, 400) / np.linalg.norm(x, axis=1))[:, None]
    a, b = np.array([0.3, -0.2, 0.5]), np.array([-0.1, 0.4, 0.2])
    scale = 0.1

    def f(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        fit = 0.05 + x @ a
        far = (D0 + 0.5 * D1) / scale + x @ b
        return blend(np.linalg.norm(x, axis=1), x, fit, np.broadcast_to(a, x.shape),
                     far, np.broadcast_to(b, x.shape), scale)

    v, g = f(x)
    h = 1e-6
    fd = np.stack([(f(x + h * e)[0] - f(x - h * e)[0]) / (2 * h) for e in np.eye(3)], 1)
    np.testing.assert_allclose(g, fd, rtol=0, atol=1e-6)  # FD truncation ~ h^2 * 1e3
    # C^0: a step of 1e-9 changes the value by at most ~1e-8 everywhere (no jump)
    step = f(x + 1e-9)[0] - v
    assert np.abs(step).max() < 1e-7


def test_gradient_follows_the_exact_one(plain, far):
    """Beyond 3 cm the far field's gradient is within 10 degrees of the exact SDF's (the unit
    vector from the closest surface point) on 95 % of the points (the rest: near the medial
    axis, where the exact gradient jumps and the table interpolates across the jump), and
    closer than the plain extension's on average."""
    name = LINKS[1]
    mesh = far.link_mesh(name)
    sdf = MeshSdf(mesh)
    h = sample_heldout(mesh, sdf, 300, 600, np.random.default_rng(SEED + 11))
    sel = (h.f > 0.03) & (h.f <= 0.4)
    p = h.p[sel]
    f, c, _ = sdf.query(p)
    g_ex = (p - c) / f[:, None]
    ang = {}
    for lab, r in (("plain", plain), ("far", far)):
        g = r.link_sdf(name, p)[1]
        cos = np.sum(g * g_ex, 1) / np.linalg.norm(g, axis=1)
        ang[lab] = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    assert np.percentile(ang["far"], 95) < 10.0, np.percentile(ang["far"], 95)
    assert ang["far"].mean() < ang["plain"].mean(), (ang["far"].mean(), ang["plain"].mean())


def test_every_query_path_evaluates_the_far_field(far):
    """query == link_sdf per link (to rounding); link_minima (its numpy path: the compiled
    kernel's bounds follow the plain extension) == the dense query's per-link argmin;
    filter_points == query's min distance > tolerance."""
    rng = np.random.default_rng(SEED + 3)
    p = workspace_cloud(far, Q_HOME, rng, n_env=800, n_near=20)
    res = far.query(Q_HOME, p)
    x_wl = far.link_poses(Q_HOME)
    for name in LINKS:
        li = far.link_names.index(name)
        p_l = (p - x_wl[li][:3, 3]) @ x_wl[li][:3, :3]
        d, _ = far.link_sdf(name, p_l)
        np.testing.assert_allclose(res.distance[0, li], d, rtol=0, atol=1e-12)
    m = far.link_minima(Q_HOME, p, 0.3)
    _, dmin, idx = minima_reference(far, Q_HOME, p, 0.3)
    np.testing.assert_allclose(m.distance, dmin, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(m.index, idx)
    _, keep = far.filter_points(Q_HOME, p, 0.02)
    np.testing.assert_array_equal(keep, res.min_distance[0] > 0.02)
    assert far.margins is None  # the plain field's stored margins do not apply


@pytest.fixture(scope="module")
def calibrated(plain, tables) -> tuple[RobotRdf, dict]:
    """A far-field robot (the same small tables) with near margins (5000 points per mesh) and
    far margins (20000 points 3-40 cm from each of the LINKS' meshes) calibrated."""
    r = RobotRdf(plain.robot_name, plain.weights, plain.tree, plain.joint_names,
                 far_fields=tables)
    return r, r.calibrate_margins(n=5000, far_n=20_000)


def test_conservative_far_field_is_one_sided(calibrated):
    """Issue 20 (B1): the far field's trilinear interpolant overestimates beyond 3 cm (the
    dangerous side); with its calibrated far margin the conservative query overestimates by
    at most 0.1 mm on fresh held-out points 3-40 cm from the link (the margin is calibrated
    to leave at most 0.05 mm on its own points; 0.1 mm allows for the fresh draw's tail),
    and beyond the margins' transition (D0 + 2 D1 + delta_near + 5 mm) it gives up little
    more than the far field's own error (not the near margin, 5-15 mm)."""
    far, recs = calibrated
    x_wl = far.link_poses(Q_HOME)
    for li, name in enumerate(LINKS):
        rec = recs[name]["far_field_margin"]
        assert rec is not None and rec["n"] == 20_000
        assert far.far_margins[name] < far.margins[name]
        mesh = far.link_mesh(name)
        h = sample_heldout(mesh, MeshSdf(mesh), 1000, 3000,
                           np.random.default_rng(SEED + 21 + li))
        sel = (h.f > 0.03) & (h.f <= 0.40)
        k = far.link_names.index(name)
        p_w = h.p[sel] @ x_wl[k][:3, :3].T + x_wl[k][:3, 3]
        f_ex = h.f[sel]
        f_plain = far.query(Q_HOME, p_w).distance[0, k]
        f_cons = far.query(Q_HOME, p_w, conservative=True).distance[0, k]
        assert np.max(f_plain - f_ex) > 1e-4, name  # the uncorrected far field overshoots
        assert np.max(f_cons - f_ex) <= 1e-4, (name, np.max(f_cons - f_ex))
        beyond = f_ex > D0 + 2 * D1 + far.margins[name] + 0.005  # the far margin alone
        under = (f_ex - f_cons)[beyond]
        # there it underestimates by at most the far margin + the coarse test table's own
        # interpolation error (< 5 % of the distance), typically far less than the near
        # margin would cost
        assert np.all(under <= far.far_margins[name] + 0.05 * f_ex[beyond]), name
        assert np.median(under) < 0.25 * far.margins[name], (name, np.median(under))


def test_conservative_far_gradient_and_minima(calibrated):
    """The conservative gradient is the field's gradient times the shift's slope d f_c / d f
    (measured by central differences of both fields, 1e-6 m, at points 2-8 cm from the
    links, where the margin changes from the near one to the far one; the far field's own
    gradient is its interpolated exact gradient, not the interpolant's derivative, so the
    slope is compared, not the raw derivative), and conservative link_minima == the per-link
    minimum of the conservative query."""
    far, _ = calibrated
    rng = np.random.default_rng(SEED + 31)
    p = workspace_cloud(far, Q_HOME, rng, n_env=1500, n_near=40)
    res = far.query(Q_HOME, p, conservative=True)
    plain_res = far.query(Q_HOME, p)
    ks = [far.link_names.index(n) for n in LINKS]
    d = res.distance[0, ks]
    pick = np.argwhere((d > 0.02) & (d < 0.08))[:60]
    assert len(pick) >= 10
    h = 1e-6
    slopes = []
    for row, j in pick:
        k = ks[row]

        def fd(cons: bool, k=k, j=j) -> np.ndarray:
            return np.array([(far.query(Q_HOME, p[j] + h * e, conservative=cons).distance[0, k, 0]
                              - far.query(Q_HOME, p[j] - h * e, conservative=cons
                                          ).distance[0, k, 0]) / (2 * h) for e in np.eye(3)])

        fc, fp = fd(True), fd(False)
        slope = fc @ fp / (fp @ fp)
        slopes.append(slope)
        np.testing.assert_allclose(fc, slope * fp, rtol=0, atol=1e-4)  # FD rounding ~1e-9/h
        np.testing.assert_allclose(res.gradient_p[0, k, j], slope * plain_res.gradient_p[0, k, j],
                                   rtol=0, atol=1e-4)
    assert max(slopes) > 1.05  # some points lie where the margin changes
    m = far.link_minima(Q_HOME, p, 0.3, conservative=True)
    dense = res.distance[0]
    for k in ks:
        want = dense[k].min()
        if want <= 0.3:
            np.testing.assert_allclose(m.distance[k], want, rtol=0, atol=1e-12)
            assert m.index[k] == int(np.argmin(dense[k]))
