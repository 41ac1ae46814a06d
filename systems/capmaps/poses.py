"""Workspace voxels and candidate poses (thesis Sec. 3.4.1-3.4.2, Eq. 3.83).

Grid: the cube [-h, h]^3 centred at the robot base origin (model base frame), r cells per
axis; voxel (ix, iy, iz) has centre -h + (i + 1/2) * 2h / r per axis and id
``ix * r**2 + iy * r + iz`` (x slowest), so :func:`voxel_centers` row ``i`` is voxel ``i``.

Poses: for each of the N_p Fibonacci directions z_k (Eq. 3.83) a reference frame R0(z_k)
whose third column is z_k, then N_R rolls psi_j = 2 pi j / N_R about it:
R_kj = R0(z_k) Rz(psi_j); pose index p = k * N_R + j. Every pose of a voxel has the voxel
centre as translation (P_c of Sec. 3.4.2: t_i = c). The rotations are shared by all voxels
(:func:`pose_rotations`), which is what the IK kernels take.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .spec import MapSpec

__all__ = [
    "check_voxel_ids",
    "fibonacci_directions",
    "pose_rotations",
    "voxel_centers",
    "voxel_poses",
]


def fibonacci_directions(n: int) -> np.ndarray:
    """(n, 3) unit vectors on the Fibonacci spiral (Eq. 3.83).

    phi_k = arccos(1 - 2 (k + 0.5) / n), theta_k = pi (1 + sqrt 5) k, k = 0..n-1;
    z_k = (sin phi cos theta, sin phi sin theta, cos phi).
    """
    k = np.arange(n, dtype=np.float64)
    phi = np.arccos(1.0 - 2.0 * (k + 0.5) / n)
    theta = np.pi * (1.0 + np.sqrt(5.0)) * k
    return np.stack([np.sin(phi) * np.cos(theta), np.sin(phi) * np.sin(theta), np.cos(phi)],
                    axis=1)


def _frame_of(z: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations with third column z: x0 = helper x z normalised, y0 = z x x0.

    helper = world z, or world x where |z_z| > 0.9 (so the cross product is well conditioned).
    """
    helper = np.where(np.abs(z[:, 2:3]) > 0.9, [[1.0, 0.0, 0.0]], [[0.0, 0.0, 1.0]])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=2)


def pose_rotations(spec: MapSpec) -> np.ndarray:
    """(P, 3, 3) tool orientations in the model base frame, P = directions * rolls.

    Row p = k * rolls + j is R0(z_k) Rz(2 pi j / rolls) (module docstring).
    """
    r0 = _frame_of(fibonacci_directions(spec.directions))
    psi = 2.0 * np.pi * np.arange(spec.rolls) / spec.rolls
    c, s = np.cos(psi), np.sin(psi)
    rz = np.zeros((spec.rolls, 3, 3))
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = c, -s, s, c, 1.0
    return np.einsum("kab,jbc->kjac", r0, rz).reshape(-1, 3, 3)


def voxel_centers(spec: MapSpec) -> np.ndarray:
    """(N, 3) voxel centres [m] in the robot's model base frame; voxel id = row index."""
    r, h = spec.resolution, spec.half_extent
    axis = -h + (np.arange(r) + 0.5) * (2.0 * h / r)
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1)
    return grid.reshape(-1, 3)


def check_voxel_ids(spec: MapSpec, voxel_ids: np.ndarray) -> np.ndarray:
    """``voxel_ids`` as a (B,) int64 array; CapmapInputError if not integers in [0, N)."""
    from .spec import CapmapInputError

    ids = np.asarray(voxel_ids)
    if ids.ndim != 1 or not (ids.size == 0 or np.issubdtype(ids.dtype, np.integer)):
        raise CapmapInputError(f"voxel_ids must be a 1-D integer array, got shape {ids.shape} "
                               f"dtype {ids.dtype}")
    ids = ids.astype(np.int64)
    if ids.size and (ids.min() < 0 or ids.max() >= spec.n_voxels):
        raise CapmapInputError(f"voxel ids must lie in [0, {spec.n_voxels}) for resolution "
                               f"{spec.resolution}, got {ids.min()}..{ids.max()}")
    return ids


def voxel_center_of(spec: MapSpec, voxel_ids: np.ndarray) -> np.ndarray:
    """(B, 3) centres [m] of the given voxel ids (without building the whole grid)."""
    ids = check_voxel_ids(spec, voxel_ids)
    r, h = spec.resolution, spec.half_extent
    idx = np.stack([ids // (r * r), (ids // r) % r, ids % r], axis=1)
    return -h + (idx + 0.5) * (2.0 * h / r)


def voxel_poses(spec: MapSpec, voxel_ids: np.ndarray) -> np.ndarray:
    """(B, P, 4, 4) candidate tool poses (model tool frame in model base frame) [m].

    Pose [b, p] has rotation :func:`pose_rotations` row p and translation the centre of
    voxel ``voxel_ids[b]``.
    """
    c = voxel_center_of(spec, voxel_ids)
    rot = pose_rotations(spec)
    out = np.zeros((c.shape[0], rot.shape[0], 4, 4))
    out[:, :, :3, :3] = rot[None]
    out[:, :, :3, 3] = c[:, None, :]
    out[:, :, 3, 3] = 1.0
    return out
