"""``ura bench capmap``: capability-map throughput for the UR5 (thesis Sec. 3.4.5, Table 3.9).

The map is the thesis's benchmark size: r = 30 (27 000 voxels), N_p = 28 directions and
N_R = 40 rolls, 1 120 poses per voxel, 3.02e7 poses (Table 3.9: 3e7). Each figure is
wall-clock time (``time.perf_counter``; the numba kernels run on all of this process's
threads, ``numba_threads`` in the JSON) and scaled to 3e7 poses:

- ``reach``: the reachability kernel (all 8 IK branches per pose and the full mask of
  Eq. 3.85-3.86, FK residual included; counts per pose, what D_k and B_k need), run on
  every voxel in batches of 200 voxels (full mode: measured whole), quick mode on r = 8;
- ``manip``: :func:`~ura.systems.capmaps.evaluate.evaluate_voxels` with manipulability
  (IK, solution rows, POE Jacobian and Yoshikawa m of every solution, M_k) on every
  ``voxel_stride``-th voxel of a seeded permutation (a uniform sample), scaled by poses;
- ``collision``: ``evaluate_voxels`` with a :class:`CollisionEnv` (self-collision + a
  table-top cloud of 1 089 points 5 cm under the base, epsilon 1 cm) on a sample of
  1/``voxel_stride`` of the voxels drawn the same way, scaled by poses;
- ``numpy_baseline``: :func:`~ura.systems.capmaps.ik_ur.ur_ik_numpy`, the same 8 branches and
  mask in plain vectorised numpy, timed in the same run on 1e5 poses (quick: 2e4) of a
  voxel sample drawn the same way (chunks of 20 000 poses).

The samples are uniform over the cube, so the reachable fraction of the measured part is
close to that of the whole map (both are reported). ``sqlite_bytes_per_pose`` comes from the store's
``ura.systems.capmaps.db.storage_figures(spec)`` where that module exists (else null).
"""

from __future__ import annotations

import resource
import time
from typing import Any

import numpy as np

# Table 3.9 (RTX 4060 Ti): 0.147, 1.31 and 30.57 min
THESIS_SECONDS = {"reach": 8.8, "manip": 78.6, "collision": 1834.0}
TARGET_REACH_POSES_PER_S = 3.4e6  # the thesis's 3e7 poses in 8.8 s
POSES_3E7 = 3.0e7
VOXEL_BATCH = 200


def _spec(quick: bool):
    from ura.systems.capmaps.spec import MapSpec

    return MapSpec("ur5", 8 if quick else 30, 28, 40)


def _reach(spec) -> dict[str, Any]:
    from ura.systems.capmaps._kernels_ur import ur_reach_counts
    from ura.systems.capmaps.ik_ur import ur_params
    from ura.systems.capmaps.poses import pose_rotations, voxel_center_of

    prm = ur_params(spec.robot)
    rots = np.ascontiguousarray(pose_rotations(spec))
    ur_reach_counts(np.zeros((1, 3)), rots[:1], prm)  # compile / load the cache
    ids = np.arange(spec.n_voxels)
    reach, seconds, sols = 0, 0.0, 0
    for lo in range(0, len(ids), VOXEL_BATCH):
        c = np.ascontiguousarray(voxel_center_of(spec, ids[lo:lo + VOXEL_BATCH]))
        t0 = time.perf_counter()
        counts = ur_reach_counts(c, rots, prm)
        seconds += time.perf_counter() - t0
        reach += int((counts > 0).sum())
        sols += int(counts.sum())
    poses = spec.n_voxels * spec.poses_per_voxel
    return {"poses": poses, "seconds": seconds, "poses_per_s": poses / seconds,
            "reachable_fraction": reach / poses, "solutions_per_pose": sols / poses}


def _sample(spec, stride: int) -> np.ndarray:
    """Every stride-th voxel of a seeded permutation (sorted): a uniform sample of the cube
    that no grid alignment can bias (a plain stride would pick the same rows of the grid)."""
    perm = np.random.default_rng(0).permutation(spec.n_voxels)
    return np.sort(perm[: max(1, spec.n_voxels // stride)])


def _evaluate(spec, stride: int, **opts) -> dict[str, Any]:
    from ura.systems.capmaps.evaluate import evaluate_voxels

    ids = _sample(spec, stride)
    evaluate_voxels(spec, ids[:1], **opts)  # compile the kernels
    if opts.get("collision") is not None:  # load the RDF, build the pair map, compile
        opts["collision"].collision_free(np.zeros((1, spec.kinematics.n)), spec.robot)
    seconds, sols, reach, free = 0.0, 0, 0, 0
    for lo in range(0, len(ids), VOXEL_BATCH):
        t0 = time.perf_counter()
        vb = evaluate_voxels(spec, ids[lo:lo + VOXEL_BATCH], **opts)
        seconds += time.perf_counter() - t0
        sols += len(vb.q)
        reach += int(vb.reachable.sum())
        if vb.collision_free is not None:
            free += int(vb.collision_free.sum())
    poses = len(ids) * spec.poses_per_voxel
    out = {"voxel_stride": stride, "voxels": len(ids), "poses": poses, "solutions": sols,
           "seconds": seconds, "poses_per_s": poses / seconds,
           "reachable_fraction": reach / poses,
           "seconds_3e7": seconds * POSES_3E7 / poses}
    if opts.get("collision") is not None:
        out["solutions_per_s"] = sols / seconds
        out["collision_free_fraction"] = free / sols if sols else None  # of all solutions
    return out


def _numpy_baseline(spec, n_poses: int) -> dict[str, Any]:
    from ura.systems.capmaps.ik_ur import ur_ik_numpy
    from ura.systems.capmaps.poses import voxel_poses

    ids = _sample(spec, max(1, spec.n_voxels * spec.poses_per_voxel // n_poses))
    T = voxel_poses(spec, ids).reshape(-1, 4, 4)[:n_poses]
    ur_ik_numpy(T[:10])
    t0 = time.perf_counter()
    for lo in range(0, len(T), 20000):
        ur_ik_numpy(T[lo:lo + 20000])
    seconds = time.perf_counter() - t0
    return {"poses": len(T), "seconds": seconds, "poses_per_s": len(T) / seconds}


def _table(spacing: float = 0.05, half: float = 0.8, z: float = -0.05) -> np.ndarray:
    g = np.arange(-half, half + 1e-9, spacing)
    x, y = np.meshgrid(g, g, indexing="ij")
    return np.stack([x.ravel(), y.ravel(), np.full(x.size, z)], axis=1)


def _storage(spec) -> dict[str, Any] | None:
    try:
        from ura.systems.capmaps.db import storage_figures
    except ImportError:
        return None
    return storage_figures(spec)


def run(quick: bool = False) -> dict[str, Any]:
    """Benchmark the UR5 maps (quick: r = 8 for everything, smaller fractions)."""
    import numba

    from ura.systems.capmaps.indices import CollisionEnv

    spec = _spec(quick)
    reach = _reach(spec)
    numpy_base = _numpy_baseline(spec, 20000 if quick else 100000)
    manip = _evaluate(spec, 4 if quick else 30, manipulability=True)
    env = CollisionEnv(points=_table(), epsilon=0.01)
    coll = _evaluate(spec, 32 if quick else 300, manipulability=False, collision=env)
    storage = _storage(_spec(True))
    poses_per_s = reach["poses_per_s"]
    out: dict[str, Any] = {
        "benchmark": "capmap",
        "quick": quick,
        "robot": "ur5",
        "map": spec.key(),
        "poses": spec.n_voxels * spec.poses_per_voxel,
        "numba_threads": numba.get_num_threads(),
        "timing": "wall clock (perf_counter), numba kernels on numba_threads threads",
        "reach_poses_per_s": poses_per_s,
        "reach_seconds_3e7": POSES_3E7 / poses_per_s,
        "reach_measured": "whole map" if not quick else "whole r = 8 map",
        "manip_seconds_3e7": manip["seconds_3e7"],
        "collision_seconds_3e7": coll["seconds_3e7"],
        "scaled": {"manip": f"1/{manip['voxel_stride']} of the voxels, scaled by poses",
                   "collision": f"1/{coll['voxel_stride']} of the voxels, scaled by poses"},
        "numpy_baseline_poses_per_s": numpy_base["poses_per_s"],
        "speedup_vs_numpy": poses_per_s / numpy_base["poses_per_s"],
        "thesis_seconds": THESIS_SECONDS,
        "ratio_to_thesis": {
            "reach": THESIS_SECONDS["reach"] / (POSES_3E7 / poses_per_s),
            "manip": THESIS_SECONDS["manip"] / manip["seconds_3e7"],
            "collision": THESIS_SECONDS["collision"] / coll["seconds_3e7"],
        },
        "target_reach_poses_per_s": TARGET_REACH_POSES_PER_S,
        "meets_reach_target": bool(poses_per_s >= TARGET_REACH_POSES_PER_S),
        "details": {"reach": reach, "manip": manip, "collision": coll,
                    "numpy_baseline": numpy_base,
                    "collision_env": {"points": len(env.points), "epsilon_m": env.epsilon,
                                      "self_collision": env.self_collision}},
        "sqlite_bytes_per_pose": None,
    }
    if storage is not None:
        out["storage"] = storage
        out["sqlite_bytes_per_pose"] = storage.get("sqlite_bytes_per_pose")
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return out
