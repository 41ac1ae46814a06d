"""Shared point clouds of the RDF tests (imported by test modules; not a test module)."""

from __future__ import annotations

import numpy as np


def workspace_cloud(rdf, q: np.ndarray, rng: np.random.Generator, n_env: int = 1500,
                    n_near: int = 12, spread: float = 0.03) -> np.ndarray:
    """(n_env + L n_near, 3) [m], shuffled: points uniform in the workspace box (some inside
    links) plus ``n_near`` points per link, sampled on its repaired mesh and offset by
    Gaussian noise of std ``spread`` (world frame, configuration q)."""
    env = rng.uniform([-1.0, -1.0, -0.2], [1.0, 1.0, 1.3], (n_env, 3))
    near = []
    for x, name in zip(rdf.link_poses(q), rdf.link_names, strict=True):
        s = rdf.link_mesh(name).sample(n_near, seed=int(rng.integers(1 << 30)))
        s = s + rng.normal(scale=spread, size=s.shape)
        near.append(s @ x[:3, :3].T + x[:3, 3])
    p = np.concatenate([env, *near])
    return p[rng.permutation(len(p))]


def minima_reference(rdf, q: np.ndarray, p: np.ndarray, cutoff: float,
                     mask: np.ndarray | None = None):
    """Per-link argmin over the dense ``query`` of the points with f <= cutoff (and not
    masked out): (full query result, distance (L,) [m], index (L,), -1 where none)."""
    full = rdf.query(q, p, gradient_q=True)
    d = full.distance[0].copy()
    d[d > cutoff] = np.inf
    if mask is not None:
        d[~mask] = np.inf
    idx = d.argmin(axis=1)
    dmin = d[np.arange(len(d)), idx]
    return full, dmin, np.where(np.isfinite(dmin), idx, -1)
