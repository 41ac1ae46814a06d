"""Discrete distance models of the robot links, fitted from the same repaired meshes as the RDF
(the baselines of thesis Table 3.7, Sec. 3.3.10).

Pure numpy/scipy/trimesh (no Drake). Units: metres; every model lives in its link's frame
(the frame of :meth:`~.robot.RobotRdf.link_mesh`) and returns signed distances (P,) [m] of
link-frame points (P, 3) [m].

* :class:`SphereSet`: a set of spheres INSCRIBED in the link (cuRobo-style collision
  spheres), d(p) = min_i |p - c_i| - r_i. Fitted by :func:`fit_sphere_set`: candidate
  centres inside the mesh (uniform interior points and inward normal offsets of surface
  points, so the medial region is sampled) with their maximal inscribed radius r = -f_exact(c);
  the spheres are then chosen greedily, each the candidate that most reduces the mean
  surface error sum_s min_i (|s - c_i| - r_i) over area-uniform surface samples s (every
  sphere lies inside the mesh, so the error on the surface is >= 0 and the model is an
  UPPER bound of the exact distance outside the link: d >= f_exact). The greedy order is
  nested: the first k spheres are the k-sphere fit.
* :class:`Capsule`: one capsule (segment a-b, radius r) per link, d(p) = |p - proj_ab(p)| - r,
  fitted by least squares of the surface residual (|s - proj_ab(s)| - r over surface
  samples), started from the principal axis of the vertices.
* :class:`VoxelSdf`: the exact signed distance sampled on a regular grid over the link's
  bounding box grown by ``pad``, trilinearly interpolated; outside the grid a coarser
  ``outer`` grid over a larger box where given (two levels, as sparse voxel SDFs are), and
  beyond every grid the value at the clamped point plus the distance to the grid box.
* point sets (Chamfer): :func:`surface_points`, area-uniform surface samples; the distance of
  a point is the distance to its nearest sample (k-d tree), unsigned.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.optimize import least_squares

from .meshes import MeshSdf

__all__ = ["Capsule", "SphereSet", "VoxelSdf", "fit_capsule", "fit_sphere_set",
           "segment_distance", "surface_points"]


@dataclass(frozen=True)
class SphereSet:
    """Spheres centres (S, 3) [m] and radii (S,) [m] in the link frame."""

    centers: np.ndarray
    radii: np.ndarray

    def __len__(self) -> int:
        return len(self.radii)

    def prefix(self, k: int) -> SphereSet:
        """The first k spheres (the k-sphere greedy fit)."""
        return SphereSet(self.centers[:k], self.radii[:k])

    def distance(self, p: np.ndarray) -> np.ndarray:
        """min_i |p - c_i| - r_i (P,) [m] of points p (P, 3) [m]."""
        d2 = (np.sum(p * p, axis=1)[:, None] - 2.0 * p @ self.centers.T
              + np.sum(self.centers**2, axis=1)[None])
        return np.min(np.sqrt(np.maximum(d2, 0.0)) - self.radii[None], axis=1)


def _interior_candidates(mesh: trimesh.Trimesh, sdf: MeshSdf, n: int,
                         rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """About n points inside the mesh (half uniform in the box, half inward normal offsets of
    surface points up to the box's half width) and their inscribed radii -f_exact [m]."""
    lo, hi = mesh.bounds
    half = 0.5 * float(np.min(hi - lo))
    pts = [rng.uniform(lo, hi, (2 * n, 3))]
    surf, face = trimesh.sample.sample_surface(mesh, n, seed=int(rng.integers(2**31)))
    depth = rng.uniform(0.0, 1.0, n) ** 0.7 * half
    pts.append(np.asarray(surf) - np.asarray(mesh.face_normals)[face] * depth[:, None])
    p = np.concatenate(pts)
    f = sdf(p)
    inside = f < -1e-4
    return p[inside], -f[inside]


def fit_sphere_set(mesh: trimesh.Trimesh, n_spheres: int, rng: np.random.Generator,
                   sdf: MeshSdf | None = None, n_candidates: int = 1500,
                   n_surface: int = 1500) -> SphereSet:
    """Greedy inscribed sphere set of ``n_spheres`` spheres (see the module docstring)."""
    sdf = sdf or MeshSdf(mesh)
    c, r = _interior_candidates(mesh, sdf, n_candidates, rng)
    s = np.asarray(trimesh.sample.sample_surface(mesh, n_surface,
                                                 seed=int(rng.integers(2**31)))[0])
    err = np.sqrt(np.maximum(np.sum(c * c, 1)[:, None] - 2.0 * c @ s.T
                             + np.sum(s * s, 1)[None], 0.0)) - r[:, None]  # (cand, surf)
    err = np.maximum(err, 0.0)
    cur = np.full(len(s), np.inf)
    chosen: list[int] = []
    for _ in range(min(n_spheres, len(c))):
        gain = np.minimum(cur[None], err).sum(axis=1)
        k = int(np.argmin(gain))
        chosen.append(k)
        cur = np.minimum(cur, err[k])
    return SphereSet(c[chosen].copy(), r[chosen].copy())


def segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|p - proj(p)| (P,) [m] of points p (P, 3) to the segment a-b (3,) [m]."""
    ab = b - a
    t = np.clip((p - a) @ ab / max(float(ab @ ab), 1e-18), 0.0, 1.0)
    return np.linalg.norm(p - a - t[:, None] * ab, axis=1)


@dataclass(frozen=True)
class Capsule:
    """Segment a-b (3,) [m] and radius r [m] in the link frame."""

    a: np.ndarray
    b: np.ndarray
    radius: float

    def distance(self, p: np.ndarray) -> np.ndarray:
        """Signed distance (P,) [m] of points p (P, 3) [m] to the capsule."""
        return segment_distance(p, self.a, self.b) - self.radius


def fit_capsule(mesh: trimesh.Trimesh, rng: np.random.Generator, n_surface: int = 1500
                ) -> Capsule:
    """Least-squares capsule of the surface (see the module docstring)."""
    s = np.asarray(trimesh.sample.sample_surface(mesh, n_surface,
                                                 seed=int(rng.integers(2**31)))[0])
    mu = s.mean(axis=0)
    _, _, vt = np.linalg.svd(s - mu, full_matrices=False)
    ax = vt[0]
    t = (s - mu) @ ax
    r0 = float(np.median(np.linalg.norm((s - mu) - t[:, None] * ax, axis=1)))
    lo, hi = np.percentile(t, 2), np.percentile(t, 98)
    x0 = np.concatenate([mu + (lo + r0) * ax, mu + (hi - r0) * ax, [r0]])

    def resid(x: np.ndarray) -> np.ndarray:
        return segment_distance(s, x[:3], x[3:6]) - x[6]

    x = least_squares(resid, x0, method="trf", x_scale="jac").x
    return Capsule(x[:3].copy(), x[3:6].copy(), float(abs(x[6])))


class VoxelSdf:
    """Exact signed distance on a grid of spacing ``h`` [m] over the link's bounding box grown
    by ``pad`` [m], trilinear (see the module docstring)."""

    def __init__(self, mesh: trimesh.Trimesh, h: float, pad: float = 0.05,
                 sdf: MeshSdf | None = None, outer: VoxelSdf | None = None) -> None:
        sdf = sdf or MeshSdf(mesh)
        self.outer = outer
        lo = np.asarray(mesh.bounds[0], float) - pad
        hi = np.asarray(mesh.bounds[1], float) + pad
        self.shape = np.maximum(np.ceil((hi - lo) / h).astype(int) + 1, 2)
        self.lo, self.h = lo, float(h)
        self.hi = lo + (self.shape - 1) * h
        axes = [lo[i] + h * np.arange(self.shape[i]) for i in range(3)]
        nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        self.values = sdf(nodes).reshape(tuple(self.shape))

    @property
    def n_voxels(self) -> int:
        """Number of grid nodes (of both levels)."""
        return int(np.prod(self.shape)) + (self.outer.n_voxels if self.outer else 0)

    def distance(self, p: np.ndarray) -> np.ndarray:
        """Trilinear signed distance (P,) [m] at points p (P, 3) [m]."""
        if self.outer is None:
            return self._trilinear(p)
        inner = np.all((p >= self.lo) & (p <= self.hi), axis=1)
        out = self.outer.distance(p)
        if inner.any():
            out[inner] = self._trilinear(p[inner])
        return out

    def _trilinear(self, p: np.ndarray) -> np.ndarray:
        """This level's interpolant (P,) [m] (clamped + distance to the box outside)."""
        q = np.clip(p, self.lo, self.hi)
        outside = np.linalg.norm(p - q, axis=1)
        u = (q - self.lo) / self.h
        i = np.minimum(np.floor(u).astype(int), self.shape - 2)
        w = u - i
        v = self.values
        out = np.zeros(len(p))
        for dx in (0, 1):
            wx = w[:, 0] if dx else 1.0 - w[:, 0]
            for dy in (0, 1):
                wy = w[:, 1] if dy else 1.0 - w[:, 1]
                for dz in (0, 1):
                    wz = w[:, 2] if dz else 1.0 - w[:, 2]
                    out += wx * wy * wz * v[i[:, 0] + dx, i[:, 1] + dy, i[:, 2] + dz]
        return out + outside


def surface_points(mesh: trimesh.Trimesh, n: int, rng: np.random.Generator) -> np.ndarray:
    """n area-uniform surface samples (n, 3) [m] of the mesh."""
    return np.asarray(trimesh.sample.sample_surface(mesh, int(n),
                                                    seed=int(rng.integers(2**31)))[0])
