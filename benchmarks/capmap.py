"""``ura bench capmap``: capability-map throughput for the UR5 (thesis Sec. 3.4.5, Table 3.9).

The map is the thesis's benchmark size: r = 30 (27 000 voxels), N_p = 28 directions and
N_R = 40 rolls, 1 120 poses per voxel, 3.02e7 poses (Table 3.9: 3e7). Each figure is
wall-clock time (``time.perf_counter``; the numba kernels run on all of this process's
threads, ``numba_threads`` in the JSON, unless stated) and scaled to 3e7 poses:

- ``reach`` (the headline ``reach_poses_per_s`` / ``reach_seconds_3e7``): what a build does
  for D_k and B_k, :func:`~ura.systems.capmaps.evaluate.evaluate_voxels` with
  ``manipulability=False`` (``ur_solve_rows``: all 8 IK branches per pose with their joint
  values q, the full mask of Eq. 3.85-3.86, FK residual included, the admissible solution
  rows gathered inside the kernel; then D_k, B_k), on every voxel in batches of 200 voxels
  (full mode: the whole 3e7-pose map), quick mode on r = 8;
- ``reach_counts_only``: the lighter ``ur_reach_counts`` kernel (the same branches and mask,
  admissible-branch counts per pose only: no joint values, so no atan2), on the same map: an
  upper bound of what the IK alone costs, not what a build does;
- ``manip``: ``evaluate_voxels`` with manipulability (IK, solution rows, POE Jacobian and
  Yoshikawa m of every solution, M_k) on every ``voxel_stride``-th voxel of a seeded
  permutation (a uniform sample), scaled by poses;
- ``collision``: ``evaluate_voxels`` with a :class:`CollisionEnv` (self-collision + a
  table-top cloud of 1 089 points 5 cm under the base, epsilon 1 cm) on a sample of
  1/``voxel_stride`` of the voxels drawn the same way, scaled by poses;
- ``numpy_baseline``: :func:`~ura.systems.capmaps.ik_ur.ur_ik_numpy`, the same 8 branches and
  mask in plain vectorised numpy (q + mask), on all poses of a voxel sample drawn the same
  way (~1e5 poses, quick ~2e4; chunks of 20 000 poses; BLAS limited to one thread), against
  ``ur_solve`` (q + mask) on the same poses with numba set to ONE thread:
  ``speedup_vs_numpy`` is equal work on equal threads; ``parallel_speedup`` is ``ur_solve``
  on ``numba_threads`` threads over one thread, same poses.

The samples are uniform over the cube, so the reachable fraction of the measured part is
close to that of the whole map (both are reported). The storage figures come from
``ura.systems.capmaps.db.storage_figures(spec)`` on the benchmarked map's own spec (a
seeded uniform sample of its voxels built into SQLite; ``storage_measured_on`` says which)
where that module exists (else null).
"""

from __future__ import annotations

import os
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
    """The build's reachability stage (evaluate_voxels without manipulability) on every voxel."""
    from ura.systems.capmaps.evaluate import evaluate_voxels

    ids = np.arange(spec.n_voxels)
    evaluate_voxels(spec, ids[:1], manipulability=False)  # compile / load the cache
    reach, seconds, sols = 0, 0.0, 0
    for lo in range(0, len(ids), VOXEL_BATCH):
        t0 = time.perf_counter()
        vb = evaluate_voxels(spec, ids[lo:lo + VOXEL_BATCH], manipulability=False)
        seconds += time.perf_counter() - t0
        reach += int(vb.reachable.sum())
        sols += len(vb.q)
    poses = spec.n_voxels * spec.poses_per_voxel
    return {"what": "evaluate_voxels(manipulability=False): ur_solve_rows (q + mask, the "
                    "solution rows gathered in the kernel), D_k, B_k",
            "measured_on": "every voxel of the map",
            "poses": poses, "seconds": seconds, "poses_per_s": poses / seconds,
            "reachable_fraction": reach / poses, "solutions_per_pose": sols / poses}


def _reach_counts(spec) -> dict[str, Any]:
    """``ur_reach_counts`` (admissible-branch counts, no q) on every voxel of the map."""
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
    return {"what": "ur_reach_counts: branch counts per pose only (no q, no atan2)",
            "measured_on": "every voxel of the map",
            "poses": poses, "seconds": seconds, "poses_per_s": poses / seconds,
            "reachable_fraction": reach / poses, "solutions_per_pose": sols / poses}


def _sample(spec, stride: int) -> np.ndarray:
    """Every stride-th voxel of a seeded permutation (sorted): a uniform sample of the cube
    that no grid alignment can bias (a plain stride would pick the same rows of the grid)."""
    perm = np.random.default_rng(0).permutation(spec.n_voxels)
    return np.sort(perm[: max(1, spec.n_voxels // stride)])


def _evaluate(spec, stride: int, **opts) -> dict[str, Any]:
    from ura.systems.capmaps.evaluate import evaluate_voxels
    from ura.systems.capmaps.kinematics import manipulability

    ids = _sample(spec, stride)
    evaluate_voxels(spec, ids[:1], **opts)  # compile the kernels
    if opts.get("manipulability", True):  # ids[:1] may have no solution: compile m too
        manipulability(np.zeros((1, spec.kinematics.n)), spec.robot)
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


def _timed(fn, *args, repeats: int = 3) -> float:
    """Median wall-clock seconds of ``repeats`` calls fn(*args) (short calls: less noise)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(*args)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _numpy_baseline(spec, n_poses: int) -> dict[str, Any]:
    """numpy ur_ik_numpy vs numba ur_solve, both q + mask, on the same poses.

    The poses are all P poses of ceil(n_poses / P) sampled voxels. numpy runs with BLAS on
    one thread (its element-wise ufuncs are single-threaded anyway), timed once (~seconds);
    ``ur_solve`` on one numba thread (equal threads) and on the process's numba threads,
    each the median of 3 calls (tens of ms each).
    """
    import numba

    from ura.systems.capmaps._kernels_ur import ur_solve
    from ura.systems.capmaps.ik_ur import ur_ik_numpy, ur_params
    from ura.systems.capmaps.poses import pose_rotations, voxel_center_of, voxel_poses

    k = max(1, -(-n_poses // spec.poses_per_voxel))
    ids = _sample(spec, max(1, spec.n_voxels // k))[:k]
    T = voxel_poses(spec, ids).reshape(-1, 4, 4)
    prm = ur_params(spec.robot)
    rots = np.ascontiguousarray(pose_rotations(spec))
    centers = np.ascontiguousarray(voxel_center_of(spec, ids))
    ur_ik_numpy(T[:10])
    ur_solve(centers[:1], rots, prm)  # compile / load the cache

    def numpy_all() -> tuple[np.ndarray, np.ndarray]:
        parts = [ur_ik_numpy(T[lo:lo + 20000]) for lo in range(0, len(T), 20000)]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])

    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl comes with the locked env
        threadpool_limits = None
    t0 = time.perf_counter()
    if threadpool_limits is not None:
        with threadpool_limits(limits=1):
            qn, okn = numpy_all()
    else:  # pragma: no cover
        qn, okn = numpy_all()
    seconds = time.perf_counter() - t0
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        seconds_1 = _timed(ur_solve, centers, rots, prm)
    finally:
        numba.set_num_threads(threads)
    seconds_n = _timed(ur_solve, centers, rots, prm)
    _, ok = ur_solve(centers, rots, prm)
    ok = ok.reshape(-1, 8)
    return {"poses": len(T), "voxels": len(ids), "seconds": seconds,
            "poses_per_s": len(T) / seconds,
            "blas_threads": 1 if threadpool_limits is not None else None,
            "numba_1_thread_seconds": seconds_1, "numba_1_thread_poses_per_s": len(T) / seconds_1,
            "numba_threads": threads, "numba_n_threads_seconds": seconds_n,
            "numba_n_threads_poses_per_s": len(T) / seconds_n,
            "mask_agreement": float((ok == okn).mean()),
            "admissible_fraction_numpy": float(okn.mean())}


def _table(spacing: float = 0.05, half: float = 0.8, z: float = -0.05) -> np.ndarray:
    g = np.arange(-half, half + 1e-9, spacing)
    x, y = np.meshgrid(g, g, indexing="ij")
    return np.stack([x.ravel(), y.ravel(), np.full(x.size, z)], axis=1)


def _storage(spec) -> dict[str, Any] | None:
    """SQLite figures of a seeded uniform sample of ``spec``'s own voxels (db.storage_figures)."""
    try:
        from ura.systems.capmaps.db import storage_figures
    except ImportError:
        return None
    out = dict(storage_figures(spec))
    out["storage_measured_on"] = (
        f"{out.get('voxels')} voxels drawn uniformly (seeded) from the benchmarked map "
        f"({spec.robot}, r = {spec.resolution}, {spec.directions} x {spec.rolls} poses per "
        f"voxel): {out.get('poses')} poses")
    return out


def run(quick: bool = False) -> dict[str, Any]:
    """Benchmark the UR5 maps (quick: r = 8 for everything, smaller fractions)."""
    from ura.systems.capmaps.indices import CollisionEnv

    spec = _spec(quick)
    reach = _reach(spec)
    counts = _reach_counts(spec)
    numpy_base = _numpy_baseline(spec, 20000 if quick else 100000)
    manip = _evaluate(spec, 4 if quick else 30, manipulability=True)
    env = CollisionEnv(points=_table(), epsilon=0.01)
    coll = _evaluate(spec, 32 if quick else 300, manipulability=False, collision=env)
    storage = _storage(spec)
    out = _summary(spec, quick, reach, counts, numpy_base, manip, coll)
    out["details"]["collision_env"] = {"points": len(env.points), "epsilon_m": env.epsilon,
                                       "self_collision": env.self_collision}
    out["sqlite_bytes_per_pose"] = None
    out["storage_measured_on"] = None
    if storage is not None:
        out["storage"] = storage
        out["sqlite_bytes_per_pose"] = storage.get("sqlite_bytes_per_pose")
        out["storage_measured_on"] = storage["storage_measured_on"]
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return out


def _summary(spec, quick: bool, reach: dict, counts: dict, numpy_base: dict, manip: dict,
             coll: dict) -> dict[str, Any]:
    poses_per_s = reach["poses_per_s"]
    return {
        "benchmark": "capmap",
        "quick": quick,
        "robot": "ur5",
        "map": spec.key(),
        "poses": spec.n_voxels * spec.poses_per_voxel,
        "numba_threads": numpy_base["numba_threads"],
        # set to PASSIVE by the capmaps kernels unless the caller chose (see _kernels_ur)
        "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
        "timing": "wall clock (perf_counter), numba kernels on numba_threads threads "
                  "(speedup_vs_numpy: one thread each)",
        "reach_poses_per_s": poses_per_s,
        "reach_seconds_3e7": POSES_3E7 / poses_per_s,
        "reach_what": reach["what"],
        "reach_measured": "whole map" if not quick else "whole r = 8 map",
        "reach_counts_only_poses_per_s": counts["poses_per_s"],
        "reach_counts_only_seconds_3e7": POSES_3E7 / counts["poses_per_s"],
        "manip_seconds_3e7": manip["seconds_3e7"],
        "collision_seconds_3e7": coll["seconds_3e7"],
        "scaled": {"manip": f"1/{manip['voxel_stride']} of the voxels, scaled by poses",
                   "collision": f"1/{coll['voxel_stride']} of the voxels, scaled by poses"},
        "numpy_baseline_poses_per_s": numpy_base["poses_per_s"],
        "numba_1_thread_poses_per_s": numpy_base["numba_1_thread_poses_per_s"],
        "speedup_vs_numpy": numpy_base["numba_1_thread_poses_per_s"] / numpy_base["poses_per_s"],
        "speedup_vs_numpy_what": "ur_solve on 1 numba thread vs ur_ik_numpy (BLAS 1 thread), "
                                 "both q + mask, the same poses",
        "parallel_speedup": numpy_base["numba_n_threads_poses_per_s"]
        / numpy_base["numba_1_thread_poses_per_s"],
        "thesis_seconds": THESIS_SECONDS,
        "ratio_to_thesis": {
            "reach": THESIS_SECONDS["reach"] / (POSES_3E7 / poses_per_s),
            "manip": THESIS_SECONDS["manip"] / manip["seconds_3e7"],
            "collision": THESIS_SECONDS["collision"] / coll["seconds_3e7"],
        },
        "target_reach_poses_per_s": TARGET_REACH_POSES_PER_S,
        "meets_reach_target": bool(poses_per_s >= TARGET_REACH_POSES_PER_S),
        "details": {"reach": reach, "reach_counts_only": counts, "manip": manip,
                    "collision": coll, "numpy_baseline": numpy_base},
    }
