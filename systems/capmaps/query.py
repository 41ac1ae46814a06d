"""Queries of a stored capability map (thesis Sec. 3.4.3-3.4.4): the indices of the voxel
that contains a position, aggregates over a region, a pose's nearest sampled orientation.

Positions are in the robot's model base frame [m] (the frame of ``voxel_centers``). A value is
None where the map has no value: the voxel is outside the cube or not built (D_k, B_k), or
the evaluation has no such index (M_k without manipulability, C_k without collision).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .db import MapRecord, Store
from .poses import pose_rotations
from .spec import CapmapInputError, MapSpec

__all__ = ["nearest_pose_index", "query_position", "query_region", "voxel_of"]


def voxel_of(spec: MapSpec, position: np.ndarray) -> np.ndarray:
    """Voxel ids (K,) of positions (K,3) or (3,) [m] (id = ix r^2 + iy r + iz, see
    ``poses``); -1 outside the cube [-h, h]^3 (a point on a shared face goes to the upper
    voxel, the cube's top face to the last one)."""
    p = np.atleast_2d(np.asarray(position, dtype=float))
    if p.shape[-1] != 3 or not np.isfinite(p).all():
        raise CapmapInputError(f"a position is 3 finite coordinates [m], got {position!r}")
    r, h = spec.resolution, spec.half_extent
    idx = np.floor((p + h) / spec.voxel_size).astype(np.int64)
    inside = ((p >= -h) & (p <= h)).all(axis=1)
    idx = np.clip(idx, 0, r - 1)
    ids = idx[:, 0] * r * r + idx[:, 1] * r + idx[:, 2]
    return np.where(inside, ids, -1)


def _none_if_nan(x: float | None) -> float | None:
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else float(x)


def query_position(store: Store, m: MapRecord, position: np.ndarray,
                   evaluation: str | None = None) -> dict[str, Any]:
    """D_k [%] (Eq. 3.87), B_k (Eq. 3.88), M_k (Eq. 3.92), C_k (Eq. 3.94) of the voxel
    containing ``position`` (3,) [m], with its id and centre; None where not built."""
    vid = int(voxel_of(m.spec, position)[0])
    name = evaluation or store.default_evaluation(m)
    out: dict[str, Any] = {"robot": m.robot, "position": [float(x) for x in position],
                           "voxel_id": None if vid < 0 else vid, "center": None,
                           "evaluation": name, "D_k": None, "B_k": None, "M_k": None,
                           "C_k": None, "built": False}
    if vid < 0:
        return out
    rows = store.voxel_indices(m, name, voxel_ids=np.array([vid]))
    if rows["voxel_ids"].size == 0:
        return out
    out.update(center=[float(x) for x in rows["center"][0]], built=True,
               D_k=float(rows["D"][0]), B_k=bool(rows["B"][0]),
               M_k=_none_if_nan(float(rows["M"][0])), C_k=_none_if_nan(float(rows["C"][0])))
    return out


def query_region(store: Store, m: MapRecord, lower: np.ndarray, upper: np.ndarray,
                 evaluation: str | None = None) -> dict[str, Any]:
    """Aggregates over the built voxels whose centres lie in the box [lower, upper] [m]:
    ``voxels`` (count), ``mean_D`` [%], ``fraction_B``, ``mean_M`` (over voxels with a value),
    ``mean_C``; None for an empty selection."""
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    if lo.shape != (3,) or hi.shape != (3,) or not (lo <= hi).all():
        raise CapmapInputError(f"a region is lower (3,) <= upper (3,) [m], got {lo}, {hi}")
    rows = store.voxel_indices(m, evaluation)
    sel = ((rows["center"] >= lo) & (rows["center"] <= hi)).all(axis=1) \
        if rows["center"].size else np.zeros(0, bool)

    def mean(a: np.ndarray) -> float | None:
        a = a[np.isfinite(a)]
        return float(a.mean()) if a.size else None

    return {"voxels": int(sel.sum()),
            "mean_D": mean(rows["D"][sel]),
            "fraction_B": mean(rows["B"][sel].astype(float)),
            "mean_M": mean(rows["M"][sel]), "mean_C": mean(rows["C"][sel])}


def nearest_pose_index(spec: MapSpec, rotations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For rotations (K,3,3): the index p of the nearest sampled orientation (Sec. 3.4.1) and
    the geodesic angle to it [rad] (angle = arccos((tr(R_p^T R) - 1) / 2))."""
    rots = pose_rotations(spec)
    tr = np.einsum("pab,kab->kp", rots, np.asarray(rotations, dtype=float))
    p = np.argmax(tr, axis=1)
    cos = np.clip((tr[np.arange(len(p)), p] - 1.0) / 2.0, -1.0, 1.0)
    return p, np.arccos(cos)
