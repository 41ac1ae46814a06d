"""An exact far field for the link SDFs away from the surface (issue 20).

Pure numpy (+ the exact mesh distance of :class:`~.meshes.MeshSdf` to build the tables).

Outside the training ball |x| <= 1 (normalised coordinates x = (p - c)/s, Eq. 3.35) the
Bernstein field is extended by projection (Eq. 3.37-3.40, :mod:`.projection`):
f_B(pi(x)) + d. That extension overestimates by construction: the radial projection pi(x) is
not on the segment from x to its closest surface point, so by the triangle inequality
f_B(pi) + |x - pi| >= f_exact(x) (for an exact f_B), and it carries the fit's error at pi;
inside the ball, a few centimetres from the surface, the order-8 fit's own error is up to a
third of the distance (``ura bench rdf``: ``tails.far_by_radius``). The far field here is
the EXACT signed distance sampled on a spherical shell grid around each mesh and
interpolated, and the link field blends into it where the distance exceeds a few
centimetres:

* nodes: directions on a cube map (6 faces of G x G nodes, face coordinates u, v in
  [-1, 1], the direction normalise(+-e_a + u e_b + v e_c)) times R radii
  r_k = exp(t_k), t uniform in [log R_MIN, log r_max], r_max = 1 + REACH/s (the spacing
  grows with the radius, as the distances do; the table covers the whole space: a link's
  normalisation centre can lie outside a concave link, centimetres from its surface); per
  node the exact distance / s and the exact gradient (the unit vector from the closest
  surface point);
* evaluation: trilinear in (u, v, t) on the point's face (face-edge nodes are shared by the
  adjacent faces, so the interpolant is continuous across the seams); below R_MIN the value
  at R_MIN n (off by at most R_MIN s, 1-Lipschitz); beyond r_max the value at r_max n plus
  (|x| - r_max) (the radial extension from a far sphere, whose relative error decays as
  1/|x|); the gradient is the interpolated exact gradient;
* blending (:func:`blend`): f = (1 - b) f_B + b f_far with b = S((f_far - D0) / D1), S the
  smoothstep 3 s^2 - 2 s^3 on [0, 1] (f_B: the Bernstein field, extended outside the
  ball): the fit within D0 = 1.5 cm of the
  surface, the exact table beyond D0 + D1 = 3 cm (the issue's far bands), C^1 between; the
  gradient is (1 - b) g_B + b g_far + (f_far - f_B) grad b.

Interpolation error: the exact SDF is smooth away from the medial axis with curvature
<= 1/d, so the relative error of the trilinear interpolant is ~ (h/d)^2/8 with h the node
spacing at distance d (it overestimates where the field is convex, i.e. mostly: the review
of issue 20 measured f - f_exact > 0 on 84-95 % of the held-out points beyond 3 cm, by up
to 0.55-0.93 mm with the default tables).

One-sided far field (the conservative queries): a second per-mesh margin delta_far is
calibrated like the near-surface one (:func:`~.margins.one_sided_margin`: f - delta_far <=
f_exact on >= 99.9 % with 99 % confidence, and no calibration point left overestimated by
more than :data:`FAR_EXCESS` = 0.05 mm) on :data:`FAR_CALIBRATION_POINTS` normal-offset
points per mesh whose exact distance is in (D0 + D1, 40 cm] (seed
:data:`FAR_CALIBRATION_SEED` + mesh index). The conservative field is
f_c = f - delta(f) with (:func:`conservative_shift`) delta(f) = delta_n + w (delta_far -
delta_n), delta_n = max(delta_near, delta_far), w = S((f - D0 - D1 - delta_n) / D1): the
near margin wherever f <= D0 + D1 + delta_n (every point within D0 + D1 of the surface
whose overestimate the near margin bounds has f there), the far margin beyond
D0 + D1 + delta_n + D1; f_c is strictly increasing in f (slope 1 + (delta_n - delta_far)
S' / D1 >= 1), so a link's argmin and the sign of its gradient are unchanged and the
conservative gradient is that slope times f's.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import trimesh

from .errors import RdfInputError
from .fast import PairEvaluator
from .link import SdfBatch
from .meshes import MeshSdf
from .model import Normalisation

if TYPE_CHECKING:
    from .robot import RobotRdf

__all__ = ["D0", "D1", "FAR_CALIBRATION_POINTS", "FAR_CALIBRATION_SEED", "FAR_EXCESS", "R_MIN",
           "FarField", "FarFieldPairs", "blend", "build_far_field", "conservative_shift",
           "far_points", "load_or_build"]

R_MIN = 0.005  # the tables' smallest normalised radius (radial coordinate t = log r)
D0 = 0.015  # [m] the fit alone within D0 of the surface
D1 = 0.015  # [m] blending width: the table alone beyond D0 + D1
REACH = 0.6  # [m] the table reaches this far beyond the ball; radial extension beyond
VERSION = 4  # of the tables' layout (part of the cache file name)
FAR_CALIBRATION_SEED = 525_252  # + mesh index (not the near margins', bench's or tests' seed)
FAR_CALIBRATION_POINTS = 50_000  # far calibration points per mesh
FAR_BAND = (D0 + D1, 0.40)  # [m] exact distance of the far calibration points
FAR_EXCESS = 5e-5  # [m] largest calibration overestimate left by the far margin


@dataclass
class FarField:
    """Shell tables of one mesh (normalised units): ``values`` (6, G, G, R) f/s, ``grads``
    (6, G, G, R, 3), ``t`` (R,) the radial nodes t_k, ``r_max``, ``scale`` s [m]."""

    values: np.ndarray
    grads: np.ndarray
    t: np.ndarray
    r_max: float
    scale: float

    @property
    def grid(self) -> int:
        return int(self.values.shape[1])

    def evaluate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """f/s (K,) and gradient (K, 3) at normalised points x (K, 3)."""
        r = np.maximum(np.linalg.norm(x, axis=1), 1e-300)
        n = x / r[:, None]
        rc = np.clip(r, R_MIN, self.r_max)
        a = np.argmax(np.abs(n), axis=1)
        k = len(x)
        rows = np.arange(k)
        na = n[rows, a]
        face = 2 * a + (na < 0)
        b, c = (a + 1) % 3, (a + 2) % 3
        inv = 1.0 / np.abs(na)
        g1 = self.grid - 1
        fu = np.clip((n[rows, b] * inv + 1.0) * 0.5 * g1, 0.0, g1)
        fv = np.clip((n[rows, c] * inv + 1.0) * 0.5 * g1, 0.0, g1)
        tt = np.log(rc)
        dt = self.t[1] - self.t[0]
        ft = np.clip((tt - self.t[0]) / dt, 0.0, len(self.t) - 1.0)
        iu = np.minimum(fu.astype(int), g1 - 1)
        iv = np.minimum(fv.astype(int), g1 - 1)
        it = np.minimum(ft.astype(int), len(self.t) - 2)
        wu, wv, wt = fu - iu, fv - iv, ft - it
        val = np.zeros(k)
        grad = np.zeros((k, 3))
        for du in (0, 1):
            w1 = wu if du else 1.0 - wu
            for dv in (0, 1):
                w2 = w1 * (wv if dv else 1.0 - wv)
                for dz in (0, 1):
                    w = w2 * (wt if dz else 1.0 - wt)
                    idx = (face, iu + du, iv + dv, it + dz)
                    val += w * self.values[idx]
                    grad += w[:, None] * self.grads[idx]
        return val + np.maximum(r - self.r_max, 0.0), grad


def _directions(g: int) -> np.ndarray:
    """(6, G, G, 3) unit directions of the cube-map nodes (face 2a + (sign < 0))."""
    u = np.linspace(-1.0, 1.0, g)
    uu, vv = np.meshgrid(u, u, indexing="ij")
    out = np.empty((6, g, g, 3))
    for a in range(3):
        b, c = (a + 1) % 3, (a + 2) % 3
        for s, sign in enumerate((1.0, -1.0)):
            d = np.zeros((g, g, 3))
            d[..., a], d[..., b], d[..., c] = sign, uu, vv
            out[2 * a + s] = d / np.linalg.norm(d, axis=-1, keepdims=True)
    return out


def build_far_field(mesh: trimesh.Trimesh, norm: Normalisation, grid: int = 33,
                    radii: int = 80, reach: float = REACH, sdf: MeshSdf | None = None
                    ) -> FarField:
    """The shell tables of ``mesh`` (its own frame, metres) for normalisation ``norm``:
    6 G^2 R exact distance queries (~25 us each with libigl)."""
    sdf = sdf or MeshSdf(mesh)
    r_max = 1.0 + reach / norm.scale
    t = np.linspace(np.log(R_MIN), np.log(r_max), radii)
    r = np.exp(t)
    dirs = _directions(grid)
    x = dirs[..., None, :] * r[:, None]  # (6, G, G, R, 3)
    p = norm.center + norm.scale * x.reshape(-1, 3)
    f, closest, _ = sdf.query(p)
    g = (p - closest) / np.maximum(np.abs(f), 1e-12)[:, None] * np.sign(f)[:, None]
    shape = (6, grid, grid, radii)
    return FarField((f / norm.scale).reshape(shape), g.reshape(shape + (3,)), t, float(r_max),
                    float(norm.scale))


def _smooth(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smoothstep S(s) = 3 s^2 - 2 s^3 clipped to [0, 1] and its derivative."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s)


def blend(r: np.ndarray, x: np.ndarray, v_fit: np.ndarray, g_fit: np.ndarray,
          v_far: np.ndarray, g_far: np.ndarray, scale: np.ndarray | float
          ) -> tuple[np.ndarray, np.ndarray]:
    """The blended value (K,) and gradient (K, 3) (see the module docstring), normalised
    units, at normalised points x (K, 3), |x| = r (K,), from the fit's and the far field's
    values and gradients; ``scale`` s [m] (K,) or scalar."""
    b, db = _smooth((v_far * scale - D0) / D1)
    grad_b = (db * scale / D1)[:, None] * g_far
    dv = v_far - v_fit
    return v_fit + b * dv, g_fit + b[:, None] * (g_far - g_fit) + dv[:, None] * grad_b


def conservative_shift(f: np.ndarray, delta_near: np.ndarray | float,
                       delta_far: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """The one-sided far-field correction (see the module docstring): f_c = f - delta(f) [m]
    and its slope d f_c / d f (both shaped like the broadcast of f [m], delta_near and
    delta_far [m], the per-link margins)."""
    dn = np.maximum(delta_near, delta_far)
    w, dw = _smooth((f - (D0 + D1 + dn)) / D1)
    return f - dn - w * (delta_far - dn), 1.0 + (dn - delta_far) * dw / D1


def far_points(mesh: trimesh.Trimesh, sdf: MeshSdf, n: int, rng: np.random.Generator
               ) -> tuple[np.ndarray, np.ndarray]:
    """n points (n, 3) [m] of the mesh's frame whose exact distance (n,) [m] lies in
    :data:`FAR_BAND` (3-40 cm): normal offsets of area-uniform surface points
    (:mod:`.accuracy`'s sampler)."""
    from .accuracy import _offset_samples

    h = _offset_samples(mesh, sdf, FAR_BAND[0], FAR_BAND[1], n, rng)
    return h.p, h.f


def load_or_build(mesh: trimesh.Trimesh, norm: Normalisation, key: str, folder: Path | None,
                  grid: int = 33, radii: int = 80) -> FarField:
    """The far field of a mesh, cached as ``<folder>/farfield_v<VERSION>_<tag>_G<grid>_R<radii>
    .npz`` (``tag``: a hash of ``key``, the repaired mesh's hash, the normalisation and the
    layout constants; folder None: not cached)."""
    import hashlib

    tag = hashlib.sha256(f"{key}|{np.round(norm.center, 12).tolist()}|{norm.scale:.12g}|"
                         f"{REACH}|{R_MIN}".encode()).hexdigest()[:20]
    name = f"farfield_v{VERSION}_{tag}_G{grid}_R{radii}.npz"
    path = None if folder is None else Path(folder) / name
    if path is not None and path.exists():
        with np.load(path) as z:
            return FarField(z["values"].astype(float), z["grads"].astype(float), z["t"],
                            float(z["r_max"]), float(z["scale"]))
    ff = build_far_field(mesh, norm, grid, radii)
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(".tmp.npz")
            np.savez(tmp, values=ff.values.astype(np.float32),
                     grads=ff.grads.astype(np.float32), t=ff.t, r_max=ff.r_max,
                     scale=ff.scale)
            tmp.replace(path)
        except OSError:
            pass
    return ff


class FarFieldPairs(PairEvaluator):
    """:class:`~.fast.PairEvaluator` whose values and gradients beyond the training ball are
    blended into each link's :class:`FarField` (``fields``: one per link of the batch, None:
    the plain extension). Every pair evaluation (``evaluate*``, ``values*``) goes through
    :meth:`evaluate_x` / :meth:`values_x`, so all of them carry the far field."""

    def __init__(self, batch: SdfBatch, fields: list[FarField | None], **kw) -> None:
        super().__init__(batch, **kw)
        if len(fields) != self.L:
            raise ValueError(f"{len(fields)} far fields for {self.L} links")
        self.far = list(fields)

    def _outside(self, link: np.ndarray, x: np.ndarray, r2: np.ndarray | None
                 ) -> tuple[np.ndarray, np.ndarray]:
        if r2 is None:
            r2 = x[0] * x[0] + x[1] * x[1] + x[2] * x[2]
        return np.arange(len(r2)), np.sqrt(r2)

    def _far(self, link: np.ndarray, xo: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Far-field values (K,), gradients (K, 3) and a has-table mask (K,) at the outside
        points xo (K, 3) of links ``link`` (K,)."""
        v, g = np.zeros(len(xo)), np.zeros((len(xo), 3))
        has = np.zeros(len(xo), bool)
        for li in np.unique(link):
            ff = self.far[int(li)]
            if ff is None:
                continue
            s = link == li
            v[s], g[s] = ff.evaluate(xo[s])
            has[s] = True
        return v, g, has

    def evaluate_x(self, link: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        v, g = super().evaluate_x(link, x)
        out, r = self._outside(link, x, None)
        if len(out):
            lo, xo = link[out], x[:, out].T
            vf, gf, has = self._far(lo, xo)
            s = self.scales[lo]
            vb, gb = blend(r, xo, v[out] / s, g[:, out].T, vf, gf, s)
            v[out] = np.where(has, vb * s, v[out])
            g[:, out] = np.where(has[:, None], gb, g[:, out].T).T
        return v, g

    def values_x(self, link: np.ndarray, x: np.ndarray, r2: np.ndarray | None = None
                 ) -> np.ndarray:
        v = super().values_x(link, x, r2)
        out, r = self._outside(link, x, r2)
        if len(out):
            lo, xo = link[out], x[:, out].T
            vf, gf, has = self._far(lo, xo)
            s = self.scales[lo]
            vb, _ = blend(r, xo, v[out] / s, gf, vf, gf, s)
            v[out] = np.where(has, vb * s, v[out])
        return v


class FarFieldMixin:
    """The far-field methods of :class:`~.robot.RobotRdf` (``far_fields``: {mesh index:
    FarField}; ``weights``, ``_sdfs``, ``projection``, ``tau`` of the robot)."""

    def with_far_field(self, grid: int = 33, radii: int = 80,
                       cache: str | Path | None | bool = True) -> RobotRdf:
        """A copy whose link fields blend, farther than D0 + D1 = 3 cm from the surface, into
        the exact far field of :mod:`.farfield` (the exact mesh distance on a spherical grid of
        6 grid^2 radii nodes per mesh, trilinear; built on first use, ~25 us per node with
        libigl: ~13 s per mesh at the default 523k nodes, 6.3 MB of float32 per mesh
        cached as npz in ``cache``: True = <URA cache>/rdf/, a folder, or
        False/None = not cached). Spherical extension only. Its conservative queries need
        :meth:`calibrate_margins` first (the stored margins are for the plain field)."""
        if self.projection != "sphere":
            raise RdfInputError("the far field blends the spherical extension only")
        folder: Path | None
        if cache is True:
            from ura.models import cache_dir

            folder = cache_dir() / "rdf"
        else:
            folder = Path(cache) if cache else None
        far = {i: load_or_build(m.mesh, m.model.normalisation, m.repaired_hash, folder,
                                grid, radii) for i, m in enumerate(self.weights.meshes)}
        return type(self)(self.robot_name, self.weights, self.tree, self.joint_names,
                        self.projection, self.tau, self.cp_fields or None, self.source, None,
                        far)

    def _mesh_field(self, i: int, p_M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance (P,) [m] and gradient (P, 3) of mesh i at mesh-frame p_M (P, 3)
        [m]: its LinkSdf, blended into its far field where it has one."""
        d, g = self._sdfs[i](p_M)
        ff = self.far_fields.get(i)
        if ff is None:
            return d, g
        norm = self.weights.meshes[i].model.normalisation
        x = (p_M - norm.center) / norm.scale
        r = np.linalg.norm(x, axis=1)
        out = np.ones(len(r), bool)
        if out.any():
            vf, gf = ff.evaluate(x[out])
            vb, gb = blend(r[out], x[out], d[out] / norm.scale, g[out], vf, gf, norm.scale)
            d, g = d.copy(), g.copy()
            d[out], g[out] = vb * norm.scale, gb
        return d, g

    def _calibrate_far(self, n: int, seed: int) -> list[dict]:
        """Margin records (:func:`~.margins.calibrate_margin`) of the far-field evaluator,
        per mesh, on n near-surface points drawn with seed + mesh index."""
        from .margins import calibrate_margin

        recs = []
        for i, m in enumerate(self.weights.meshes):
            rec = calibrate_margin(m.mesh, MeshSdf(m.mesh),
                                   lambda p, i=i: self._mesh_field(i, p)[0], n, seed + i)
            rec.update(projection=self.projection, tau=float(self.tau),
                       order=int(m.model.order), far_field=True)
            recs.append(rec)
        return recs

    def _calibrate_beyond(self, n: int, seed: int) -> list[dict | None]:
        """Far margin records (:func:`~.margins.one_sided_margin` with ``excess`` =
        :data:`FAR_EXCESS`) per mesh with a far field (None for the others), on n points
        3-40 cm from the mesh (:func:`far_points`) drawn with seed + mesh index."""
        from .margins import one_sided_margin

        recs: list[dict | None] = []
        for i, m in enumerate(self.weights.meshes):
            if i not in self.far_fields:
                recs.append(None)
                continue
            sdf = MeshSdf(m.mesh)
            p, f = far_points(m.mesh, sdf, n, np.random.default_rng(seed + i))
            rec = one_sided_margin(self._mesh_field(i, p)[0] - f, excess=FAR_EXCESS)
            rec.update(seed=int(seed + i), band_m=list(FAR_BAND), far_field=True)
            recs.append(rec)
        return recs
