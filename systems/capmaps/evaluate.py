"""Evaluate voxels of a capability map: IK of every candidate pose, then the indices.

:func:`evaluate_voxels` is a pure, deterministic function of (spec, voxel_ids, options):
the rows come out in (voxel in the given order, pose index, branch id) order and every
kernel writes its own slots, so any split of the voxel ids into batches, serial or on Ray
workers, concatenates to the same arrays. Only caches (the pose rotations, the robot's POE
model, loaded RDF weights) persist between calls.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from .indices import (
    CollisionEnv,
    collision_index,
    manipulability_index,
    reachability_index,
)
from .kinematics import manipulability as _manipulability
from .poses import check_voxel_ids, pose_rotations, voxel_center_of
from .spec import MapSpec

__all__ = ["VoxelBatch", "evaluate_voxels", "solution_rows", "solve_voxels"]


@dataclasses.dataclass
class VoxelBatch:
    """The evaluation of B voxels (S admissible IK solutions among their poses).

    Attributes:
        voxel_ids: (B,) int64 voxel ids, in the order asked.
        reachable: (B, P) bool, pose p of voxel b has >= 1 admissible solution (the Point
            flag; P = directions * rolls, pose index as in :mod:`.poses`).
        D: (B,) float64 reachability index [%] (Eq. 3.87).
        B: (B,) bool, boolean reachability (Eq. 3.88).
        sol_voxel: (S,) int64 voxel id of each admissible solution.
        sol_pose: (S,) int32 pose index 0..P-1 within its voxel.
        sol_branch: (S,) int16 IK branch id: UR 0..7 (4 shoulder + 2 wrist + elbow, see
            :mod:`.ik_ur`); Panda 8 * (q7 grid index) + 0..7 (see :mod:`.ik_panda`).
        q: (S, n) float64 joint values [rad], model joint order.
        manip: (S,) Yoshikawa m (Eq. 3.91), None when not asked.
        M: (B,) mean m over the voxel's solutions (Eq. 3.92), NaN if none; None if not asked.
        collision_free: (S,) bool (Eq. 3.93), None when no CollisionEnv was given.
        C: (B,) collision index (Eq. 3.94), NaN if no solution; None without a CollisionEnv.
    """

    voxel_ids: np.ndarray
    reachable: np.ndarray
    D: np.ndarray
    B: np.ndarray
    sol_voxel: np.ndarray
    sol_pose: np.ndarray
    sol_branch: np.ndarray
    q: np.ndarray
    manip: np.ndarray | None = None
    M: np.ndarray | None = None
    collision_free: np.ndarray | None = None
    C: np.ndarray | None = None


ROWS_VOXELS = 512  # voxels per ur_solve_rows call (bounds its worst-case row buffer)


@functools.lru_cache(maxsize=8)
def _rotations(spec: MapSpec) -> np.ndarray:
    rot = np.ascontiguousarray(pose_rotations(spec))
    rot.setflags(write=False)
    return rot


def solve_voxels(spec: MapSpec, voxel_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """IK of every candidate pose of the voxels: q (B, P, K, n) [rad], ok (B, P, K) bool.

    K = spec.branches (8 for the UR robots, 8 * q7_samples for the Panda); ``ok`` is the
    feasibility mask (Eq. 3.85-3.86); q is undefined where ok is False.
    """
    ids = check_voxel_ids(spec, voxel_ids)
    centers = np.ascontiguousarray(voxel_center_of(spec, ids))
    rots = _rotations(spec)
    if spec.kinematics.family == "ur":
        from ._kernels_ur import ur_solve
        from .ik_ur import ur_params

        return ur_solve(centers, rots, ur_params(spec.robot))
    from .ik_panda import panda_solve_grid

    return panda_solve_grid(centers, rots, spec.q7_grid())


def solution_rows(spec: MapSpec, ids: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The admissible IK solutions of the voxels ``ids`` (B,), in (voxel, pose, branch) order.

    Returns reachable (B, P) bool, rows (S,) int64 (the voxel's position 0..B-1 in ``ids``),
    pose (S,) int32, branch (S,) int16 and q (S, n) [rad]: ``np.nonzero`` of the mask of
    :func:`solve_voxels` and its q rows. The UR robots gather the rows inside the kernel
    (``ur_solve_rows``: no (B, P, 8, 6) array); the Panda through numpy.
    """
    if spec.kinematics.family == "ur":
        from ._kernels_ur import ur_solve_rows
        from .ik_ur import ur_params

        centers = np.ascontiguousarray(voxel_center_of(spec, ids))
        rots, prm = _rotations(spec), ur_params(spec.robot)
        # the kernel's worst-case buffer is 56 B x 8 P per voxel (virtual; only the rows
        # written are touched): calls of <= ROWS_VOXELS voxels keep it <= ~0.3 GB at P = 1120
        parts = [ur_solve_rows(centers[lo:lo + ROWS_VOXELS], rots, prm)
                 for lo in range(0, len(ids), ROWS_VOXELS)]
        if len(parts) == 1:
            reachable, counts, pose, branch, q = parts[0]
        else:
            reachable, counts, pose, branch, q = (np.concatenate(x)
                                                  for x in zip(*parts, strict=True))
        return reachable, np.repeat(np.arange(len(ids)), counts), pose, branch, q
    q, ok = solve_voxels(spec, ids)
    b_idx, p_idx, k_idx = np.nonzero(ok)
    return (ok.any(axis=2), b_idx, p_idx.astype(np.int32), k_idx.astype(np.int16),
            np.ascontiguousarray(q[b_idx, p_idx, k_idx]))


def evaluate_voxels(spec: MapSpec, voxel_ids: np.ndarray, *, manipulability: bool = True,
                    collision: CollisionEnv | None = None) -> VoxelBatch:
    """Evaluate the voxels ``voxel_ids`` (B,) of ``spec``: IK, D, B and optionally M and C.

    Args:
        spec: the map's discretisation.
        voxel_ids: (B,) voxel ids in [0, r**3) (row indices of :func:`.poses.voxel_centers`).
        manipulability: compute m per solution and M per voxel (Eq. 3.89-3.92).
        collision: environment and self-collision settings; None: no collision index.
    """
    ids = check_voxel_ids(spec, voxel_ids)
    reachable, b_idx, p_idx, k_idx, qs = solution_rows(spec, ids)
    D, Bk = reachability_index(reachable)
    out = VoxelBatch(
        voxel_ids=ids, reachable=reachable, D=D, B=Bk,
        sol_voxel=ids[b_idx], sol_pose=p_idx, sol_branch=k_idx, q=qs,
    )
    if manipulability:
        out.manip = _manipulability(qs, spec.robot) if len(qs) else np.zeros(0)
        out.M = manipulability_index(b_idx, out.manip, len(ids))
    if collision is not None:
        out.collision_free = collision.collision_free(qs, spec.robot)
        out.C = collision_index(b_idx, out.collision_free, len(ids))
    return out
