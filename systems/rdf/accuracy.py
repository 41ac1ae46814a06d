"""Held-out accuracy of a link SDF by band and sign, and its one-sided safety margin.

Pure numpy/scipy/trimesh (no Drake). Units: metres (the mesh's), errors reported by callers in
mm. The reference is the exact signed distance (Eq. 3.26) of the repaired mesh the field was
trained on (:class:`~.meshes.MeshSdf`: libigl's AABB tree + winding-number sign where igl is
installed).

Held-out points (:func:`sample_heldout`) are drawn by this module, not by the training sampler
(Sec. 3.3.3: Gaussian offsets of two scales in normalised coordinates + uniform in the unit
ball): points uniform in the link's bounding box grown by 40 cm, and points per band of true
distance, a surface point (area-uniform) moved along its face normal by an offset uniform in
the band plus an isotropic jitter (a quarter of the offset), kept when the exact distance falls
in the band. Each point is binned by its EXACT distance into :data:`BANDS` (inside; 0-1, 1-3,
3-10, 10-40 cm).

Error e = f - f_exact; |e| is the accuracy, max(e, 0) the overestimate: the dangerous side
for collision avoidance (the field says farther than the link is).

The one-sided safety margin built on these samples is in :mod:`.margins`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import trimesh

from .meshes import MeshSdf

__all__ = [
    "BANDS",
    "NEAR_BAND",
    "HeldOut",
    "band_table",
    "near_surface_points",
    "sample_heldout",
    "sharp_faces",
    "tails_report",
]

# bands of TRUE distance [m]: (name, lo, hi), lo < f_exact <= hi (inside: f_exact <= 0)
BANDS: tuple[tuple[str, float, float], ...] = (
    ("inside", -np.inf, 0.0),
    ("0-1cm", 0.0, 0.01),
    ("1-3cm", 0.01, 0.03),
    ("3-10cm", 0.03, 0.10),
    ("10-40cm", 0.10, 0.40),
)
NEAR_BAND = (0.0, 0.03)  # [m] the near-surface band of the goals and of the margin
INSIDE_DEPTH = 0.03  # [m] inward offsets of the inside samples are uniform in [-3 cm, 0]
BOX_GROW = 0.40  # [m] the uniform samples fill the link's bounding box grown by this
JITTER = 0.25  # isotropic jitter of the band samples, relative to their normal offset
SHARP_ANGLE = np.deg2rad(30.0)  # a face is "sharp" if it has an edge of dihedral >= this


@dataclass
class HeldOut:
    """Held-out points of one mesh: p (P, 3) [m] mesh (or link) frame, their exact signed
    distance f (P,) [m] and the closest triangle tri (P,)."""

    p: np.ndarray
    f: np.ndarray
    tri: np.ndarray

    def __len__(self) -> int:
        return len(self.f)


def _offset_samples(mesh: trimesh.Trimesh, sdf: MeshSdf, lo: float, hi: float, n: int,
                    rng: np.random.Generator, max_rounds: int = 30) -> HeldOut:
    """n points whose exact distance lies in (lo, hi] (lo = -inf: inside), by normal offset
    of area-uniform surface points (see the module docstring)."""
    a = -INSIDE_DEPTH if not np.isfinite(lo) else lo
    keep: list[HeldOut] = []
    total = 0
    for _ in range(max_rounds):
        m = int(1.5 * (n - total)) + 64
        surf, face = trimesh.sample.sample_surface(mesh, m, seed=int(rng.integers(2**31)))
        t = rng.uniform(a, hi, m)
        jit = rng.normal(size=(m, 3)) * (JITTER * np.abs(t))[:, None]
        p = np.asarray(surf) + np.asarray(mesh.face_normals)[face] * t[:, None] + jit
        f, _, tri = sdf.query(p)
        sel = (f > lo) & (f <= hi) if np.isfinite(lo) else f <= hi
        keep.append(HeldOut(p[sel], f[sel], tri[sel]))
        total += int(sel.sum())
        if total >= n:
            break
    out = HeldOut(*(np.concatenate([getattr(k, a_) for k in keep]) for a_ in ("p", "f", "tri")))
    return HeldOut(out.p[:n], out.f[:n], out.tri[:n])


def sample_heldout(mesh: trimesh.Trimesh, sdf: MeshSdf, n_per_band: int, n_box: int,
                   rng: np.random.Generator) -> HeldOut:
    """Held-out points of a mesh [m]: ``n_per_band`` per band of :data:`BANDS` (normal
    offsets) plus ``n_box`` uniform in the bounding box grown by 40 cm (binned by their exact
    distance like the others; those farther than 40 cm belong to no band)."""
    parts = [_offset_samples(mesh, sdf, lo, hi, n_per_band, rng) for _, lo, hi in BANDS]
    lo, hi = np.asarray(mesh.bounds[0]) - BOX_GROW, np.asarray(mesh.bounds[1]) + BOX_GROW
    pb = rng.uniform(lo, hi, (n_box, 3))
    fb, _, tb = sdf.query(pb)
    parts.append(HeldOut(pb, fb, tb))
    return HeldOut(*(np.concatenate([getattr(k, a) for k in parts]) for a in ("p", "f", "tri")))


def near_surface_points(mesh: trimesh.Trimesh, sdf: MeshSdf, n: int,
                        rng: np.random.Generator) -> HeldOut:
    """n points with exact distance in :data:`NEAR_BAND` (0 < f <= 3 cm), normal offsets."""
    return _offset_samples(mesh, sdf, NEAR_BAND[0], NEAR_BAND[1], n, rng)


def _stats(err: np.ndarray, f: np.ndarray) -> dict[str, float | int]:
    """Statistics [mm] of e = f - f_exact for one band (``f`` the exact distances [m])."""
    if len(err) == 0:
        return {"points": 0}
    a = np.abs(err) * 1e3
    over = np.maximum(err, 0.0) * 1e3
    out: dict[str, float | int] = {
        "points": int(len(a)), "mean_mm": float(a.mean()),
        "p95_mm": float(np.percentile(a, 95)), "p99_mm": float(np.percentile(a, 99)),
        "max_mm": float(a.max()), "max_overestimate_mm": float(over.max()),
        "p99_overestimate_mm": float(np.percentile(over, 99)),
        "overestimated_fraction": float(np.mean(err > 0)),
    }
    pos = f > 0.03  # beyond 3 cm the goal is relative to the true distance
    if pos.any():
        out["max_relative_error"] = float(np.max(np.abs(err[pos]) / f[pos]))
    return out


def band_table(err: np.ndarray, f_exact: np.ndarray) -> dict[str, dict]:
    """Per band of :data:`BANDS` (binned by the exact distance f_exact [m]) the statistics of
    e = f - f_exact (P,) [m]: points, mean_mm, p95_mm, p99_mm, max_mm (of |e|),
    max_overestimate_mm, p99_overestimate_mm (of max(e, 0)), overestimated_fraction, and
    beyond 3 cm max_relative_error = max |e| / f_exact."""
    out = {}
    for name, lo, hi in BANDS:
        sel = (f_exact > lo) & (f_exact <= hi)
        out[name] = _stats(err[sel], f_exact[sel])
    return out


def sharp_faces(mesh: trimesh.Trimesh, angle: float = SHARP_ANGLE) -> np.ndarray:
    """(F,) bool: faces with an edge whose dihedral angle (between the face normals) is
    >= ``angle`` [rad] (sharp features of the repaired mesh)."""
    out = np.zeros(len(mesh.faces), bool)
    adj = np.asarray(mesh.face_adjacency)
    sharp = np.asarray(mesh.face_adjacency_angles) >= angle
    out[adj[sharp, 0]] = True
    out[adj[sharp, 1]] = True
    return out


R_BINS = (0.0, 0.6, 0.8, 0.9, 1.0, 1.2, 2.0, np.inf)  # normalised radius |x| bins, near
FAR_R_BINS = (0.0, 1.0, 1.5, 2.5, np.inf)  # and beyond 3 cm (|x| > 1: the extension)


def _bin_name(lo: float, hi: float) -> str:
    return f"{lo:g}-{hi:g}" if np.isfinite(hi) else f">{lo:g}"


def _share(mask: np.ndarray, sel: np.ndarray) -> float:
    return float(mask[sel].mean()) if sel.any() else 0.0


def tails_report(rows: dict[str, np.ndarray], link_names: list[str]) -> dict[str, Any]:
    """Where the largest errors sit (``rows``: per held-out point e = f - f_exact, f_exact,
    normalised radius r, sharp closest feature, link index; all (P,)): the top 0.1 % of |e|
    near the surface (0-3 cm) by link,
    sharp feature and radius |x| against their base shares, errors by radius and feature,
    and beyond 3 cm the relative error and its sign by radius (|x| > 1: the extension)."""
    e, f, r, sharp, link = (rows[k] for k in ("e", "f", "r", "sharp", "link"))
    a = np.abs(e)
    near = (f > 0) & (f <= 0.03)
    thr = float(np.quantile(a[near], 0.999))
    top = near & (a >= thr)
    out: dict[str, Any] = {"near_top_threshold_mm": thr * 1e3, "near_top_points": int(top.sum())}
    out["near_top_link_share"] = {n: _share(link == k, top) for k, n in enumerate(link_names)}
    out["near_top_sharp_share"] = _share(sharp, top)
    out["near_sharp_base_share"] = _share(sharp, near)
    out["near_by_feature"] = {
        lab: {"points": int(s.sum()), "mean_mm": float(a[s].mean() * 1e3),
              "p99_mm": float(np.percentile(a[s], 99) * 1e3), "max_mm": float(a[s].max() * 1e3)}
        for lab, s in (("sharp", near & sharp), ("smooth", near & ~sharp)) if s.any()}
    by_r, far_r = {}, {}
    for lo, hi in zip(R_BINS[:-1], R_BINS[1:], strict=True):
        s = near & (r > lo) & (r <= hi)
        if s.any():
            by_r[_bin_name(lo, hi)] = {
                "points": int(s.sum()), "base_share": float(s.sum() / near.sum()),
                "top_share": _share((r > lo) & (r <= hi), top),
                "mean_mm": float(a[s].mean() * 1e3), "max_mm": float(a[s].max() * 1e3)}
    out["near_by_radius"] = by_r
    far = (f > 0.03) & (f <= 0.40)
    for lo, hi in zip(FAR_R_BINS[:-1], FAR_R_BINS[1:], strict=True):
        s = far & (r > lo) & (r <= hi)
        if s.any():
            rel = a[s] / f[s]
            far_r[_bin_name(lo, hi)] = {
                "points": int(s.sum()), "max_relative_error": float(rel.max()),
                "p99_relative_error": float(np.percentile(rel, 99)),
                "overestimated_fraction": float(np.mean(e[s] > 0))}
    out["far_by_radius"] = far_r
    worst = np.argsort(-np.where(near, a, -1.0))[:10]
    out["near_worst"] = [{"link": link_names[int(link[k])], "error_mm": float(e[k] * 1e3),
                          "true_mm": float(f[k] * 1e3), "radius": float(r[k]),
                          "sharp": bool(sharp[k])} for k in worst]
    return out
