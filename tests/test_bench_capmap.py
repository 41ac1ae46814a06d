"""``ura bench capmap`` measures what it says (issue 16 review): the headline reach figure
runs the build's path (q + mask), the numpy comparison is equal work on equal threads, the
collision-free fraction covers every batch and the storage figures name their map.

Small maps (r = 4, 6 directions x 4 rolls) keep this under a few seconds after compilation.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

from ura.benchmarks import capmap as bench
from ura.systems.capmaps.evaluate import evaluate_voxels
from ura.systems.capmaps.indices import CollisionEnv
from ura.systems.capmaps.spec import MapSpec

SPEC = MapSpec("ur5", 4, 6, 4)  # 64 voxels, 24 poses each


def test_reach_runs_the_build_path_and_counts_only_agrees():
    reach = bench._reach(SPEC)
    counts = bench._reach_counts(SPEC)
    assert "ur_solve" in reach["what"] and "no q" in counts["what"]
    assert reach["poses"] == counts["poses"] == SPEC.n_voxels * SPEC.poses_per_voxel
    # the same mask: identical reachable fraction and solutions per pose (integer counts)
    direct = evaluate_voxels(SPEC, np.arange(SPEC.n_voxels), manipulability=False)
    n = SPEC.n_voxels * SPEC.poses_per_voxel
    assert reach["reachable_fraction"] == pytest.approx(direct.reachable.sum() / n, abs=0.5 / n)
    assert counts["reachable_fraction"] == pytest.approx(reach["reachable_fraction"], abs=0.5 / n)
    assert counts["solutions_per_pose"] == pytest.approx(len(direct.q) / n, abs=0.5 / n)
    assert 0.0 < reach["reachable_fraction"] < 1.0


def test_numpy_baseline_is_equal_work_on_one_thread():
    threads = numba.get_num_threads()
    base = bench._numpy_baseline(SPEC, 100)  # ceil(100 / 24) = 5 voxels, all their poses
    assert numba.get_num_threads() == threads  # restored after the one-thread run
    assert base["poses"] == 5 * SPEC.poses_per_voxel and base["voxels"] == 5
    assert base["numba_threads"] == threads and base["blas_threads"] == 1
    # both sides solved the same poses: their masks agree (away from thresholds: all)
    assert base["mask_agreement"] > 0.999
    assert base["numba_1_thread_seconds"] > 0.0 and base["seconds"] > 0.0


def test_collision_free_fraction_aggregates_every_batch(monkeypatch):
    env = CollisionEnv(points=bench._table(spacing=0.2), epsilon=0.01)
    monkeypatch.setattr(bench, "VOXEL_BATCH", 3)  # 16 sampled voxels: 6 batches
    out = bench._evaluate(SPEC, 4, manipulability=False, collision=env)
    ids = bench._sample(SPEC, 4)
    whole = evaluate_voxels(SPEC, ids, manipulability=False, collision=env)
    assert out["voxels"] == len(ids) == 16 and out["solutions"] == len(whole.q) > 0
    expect = whole.collision_free.mean()
    assert 0.0 < expect < 1.0  # the table cuts some solutions: the fraction is informative
    assert out["collision_free_fraction"] == pytest.approx(expect, abs=0.5 / len(whole.q))
    # per-batch fractions differ (1.0 and 0.60 here): any single batch's figure is wrong
    fractions = [vb.collision_free.mean() for vb in
                 (evaluate_voxels(SPEC, ids[lo:lo + 3], manipulability=False, collision=env)
                  for lo in range(0, len(ids), 3)) if len(vb.q)]
    assert len(fractions) >= 2
    assert all(abs(f - expect) > 0.05 for f in fractions)


def test_storage_figures_are_measured_on_the_benchmarked_spec():
    st = bench._storage(SPEC)
    if st is None:
        pytest.skip("ura.systems.capmaps.db not importable")
    assert st["voxels"] == SPEC.n_voxels and st["poses"] == SPEC.n_voxels * SPEC.poses_per_voxel
    assert "r = 4" in st["storage_measured_on"] and "6 x 4" in st["storage_measured_on"]
    assert 1.0 < st["sqlite_bytes_per_pose"] < 1e4
