"""The capability maps' database (Sec. 3.4.4, Fig. 3.26): schema, round trip of a build,
refusals, queries, base placement; the same tests on SQLite and on a real PostgreSQL server
(tests/pg_helpers.py starts one; skipped with the reason where no server binary exists)."""

from __future__ import annotations

import numpy as np
import pytest
from pg_helpers import db_url, one_numba_thread, pg_server  # noqa: F401  (fixtures)

from ura.systems.capmaps.build import build_map
from ura.systems.capmaps.db import KINEMATIC, open_store, storage_figures
from ura.systems.capmaps.evaluate import evaluate_voxels
from ura.systems.capmaps.poses import pose_rotations, voxel_center_of
from ura.systems.capmaps.query import query_position, query_region, voxel_of
from ura.systems.capmaps.spec import CapmapInputError, MapSpec

pytestmark = pytest.mark.usefixtures("one_numba_thread")
KINDS = ["sqlite", "postgresql"]
# r = 6 over the UR5's reach cube: 216 voxels x 16 poses, a second to build
SPEC = MapSpec("ur5", 6, 8, 2)


@pytest.fixture(params=KINDS)
def url(request: pytest.FixtureRequest, tmp_path) -> str:
    return db_url(request.param, tmp_path, request)


def test_build_round_trip_equals_the_evaluation(url: str) -> None:
    report = build_map(url, SPEC, batch_voxels=50, progress=False)
    assert report.batches_written == 5 and report.voxels == SPEC.n_voxels
    store = open_store(url)
    m = store.find_map(SPEC)
    counts = store.table_counts()
    assert counts["voxel"] == counts["index_map"] == SPEC.n_voxels
    assert counts["batch_done"] == 5 and counts["capmap"] == counts["robot"] == 1
    ref = evaluate_voxels(SPEC, np.arange(SPEC.n_voxels))
    rows = store.voxel_indices(m, KINEMATIC)
    np.testing.assert_array_equal(rows["voxel_ids"], ref.voxel_ids)
    # stored as float64 (REAL / double precision): bit-exact round trip
    np.testing.assert_array_equal(rows["D"], ref.D)
    np.testing.assert_array_equal(rows["B"], ref.B)
    np.testing.assert_array_equal(np.isnan(rows["M"]), np.isnan(ref.M))
    ok = ~np.isnan(ref.M)
    np.testing.assert_array_equal(rows["M"][ok], ref.M[ok])
    # the voxels with solutions have a joint_values row; the others do not
    assert counts["joint_values"] == int((np.bincount(np.searchsorted(ref.voxel_ids,
                                                                        ref.sol_voxel),
                                                      minlength=SPEC.n_voxels) > 0).sum())
    # physics: the corner voxels (|c| = sqrt(3) * 5/6 * 1.19 m, beyond the UR5's ~0.95 m
    # reach) are unreachable; D_k > 0 somewhere
    far = np.linalg.norm(rows["center"], axis=1) > 1.2
    assert far.any() and (rows["D"][far] == 0).all() and rows["D"].max() > 0
    vid = int(np.argmax(ref.D))
    d = store.voxel_detail(m, vid, KINEMATIC)
    sel = ref.sol_voxel == vid
    np.testing.assert_array_equal(d["reachable"], ref.reachable[vid])
    np.testing.assert_array_equal(d["pose"], ref.sol_pose[sel])
    np.testing.assert_array_equal(d["branch"], ref.sol_branch[sel])
    # q stored as float32: 6e-8 relative, i.e. < 4e-7 rad on |q| <= 2 pi
    np.testing.assert_allclose(d["q"], ref.q[sel], rtol=0, atol=4e-7)
    np.testing.assert_allclose(d["manip"], ref.manip[sel], rtol=1e-6, atol=1e-9)


def test_query_position_and_region(url: str) -> None:
    build_map(url, SPEC, progress=False, voxel_ids=np.arange(0, SPEC.n_voxels, 2))
    store = open_store(url)
    m = store.find_map(SPEC)
    ref = evaluate_voxels(SPEC, np.arange(SPEC.n_voxels))
    vid = int(np.flatnonzero((ref.D > 0) & (np.arange(SPEC.n_voxels) % 2 == 0))[0])
    c = voxel_center_of(SPEC, np.array([vid]))[0]
    # a point inside the voxel (not its centre) answers the voxel's indices
    got = query_position(store, m, c + 0.3 * SPEC.voxel_size)
    assert got["voxel_id"] == vid and got["built"]
    assert got["D_k"] == pytest.approx(ref.D[vid], abs=1e-12)
    assert got["B_k"] is True and got["C_k"] is None
    assert got["M_k"] == pytest.approx(ref.M[vid], rel=1e-12)
    odd = query_position(store, m, voxel_center_of(SPEC, np.array([vid + 1]))[0])
    assert odd["voxel_id"] == vid + 1 and not odd["built"] and odd["D_k"] is None
    out = query_position(store, m, np.array([5.0, 0.0, 0.0]))
    assert out["voxel_id"] is None and out["D_k"] is None
    box = query_region(store, m, np.full(3, -0.6), np.full(3, 0.6))
    centers = voxel_center_of(SPEC, np.arange(0, SPEC.n_voxels, 2))
    inside = np.arange(0, SPEC.n_voxels, 2)[(np.abs(centers) <= 0.6).all(axis=1)]
    assert box["voxels"] == len(inside)
    assert box["mean_D"] == pytest.approx(ref.D[inside].mean(), rel=1e-12)
    assert box["fraction_B"] == pytest.approx(ref.B[inside].mean(), rel=1e-12)


def test_voxel_of_matches_the_centres() -> None:
    ids = np.arange(SPEC.n_voxels)
    np.testing.assert_array_equal(voxel_of(SPEC, voxel_center_of(SPEC, ids)), ids)
    with pytest.raises(CapmapInputError, match="3 finite"):
        voxel_of(SPEC, np.array([np.nan, 0, 0]))


def test_another_map_is_refused_and_nothing_is_touched(url: str) -> None:
    build_map(url, SPEC, progress=False, voxel_ids=np.arange(20))
    store = open_store(url)
    before = store.dump()
    for other in (MapSpec("ur5", 7, 8, 2), MapSpec("ur10", 6, 8, 2), MapSpec("ur5", 6, 8, 3)):
        with pytest.raises(CapmapInputError, match="built for another map"):
            build_map(url, other, progress=False)
        with pytest.raises(CapmapInputError, match="holds no map"):
            store.find_map(other)
    assert store.dump() == before


def test_unreachable_databases_are_one_clear_error(tmp_path) -> None:
    with pytest.raises(CapmapInputError, match="no directory"):
        open_store(tmp_path / "missing" / "x.sqlite", create=True)
    with pytest.raises(CapmapInputError, match="no capability-map database"):
        open_store(tmp_path / "absent.sqlite")
    with pytest.raises(CapmapInputError, match="cannot reach the database"):
        open_store(f"postgresql://nobody@/x?host={tmp_path}/nosock&port=5432")
    with pytest.raises(CapmapInputError, match="bad database URL"):
        open_store("nosuchdialect://x/y")
    assert not (tmp_path / "absent.sqlite").exists()


def test_a_new_environment_adds_index_map_rows_only(tmp_path) -> None:
    url = str(tmp_path / "env.sqlite")
    ids = np.array([93, 94])  # two reachable voxels near the shoulder (few solutions)
    build_map(url, SPEC, progress=False, voxel_ids=ids)
    store = open_store(url)
    before = store.dump()
    build_map(url, SPEC, collision="self", progress=False, voxel_ids=ids)
    after = store.dump()
    for table in ("robot", "capmap", "voxel", "joint_values"):
        assert after[table] == before[table], table
    assert len(after["index_map"]) == 2 * len(before["index_map"])
    m = store.find_map(SPEC)
    assert set(store.evaluations(m)) == {KINEMATIC, "collision:self"}
    c = store.voxel_indices(m, "collision:self")["C"]
    assert np.isfinite(c).all() and ((c >= 0) & (c <= 1)).all()
    # a voxel outside the collision build: M_k from the kinematic evaluation, C_k null
    build_map(url, SPEC, progress=False, voxel_ids=np.array([95]))
    ref = evaluate_voxels(SPEC, np.array([93, 95]))
    q95 = query_position(store, m, voxel_center_of(SPEC, np.array([95]))[0])
    assert q95["evaluation"] == "collision:self" and q95["C_k"] is None
    assert q95["M_k"] == pytest.approx(ref.M[1], rel=1e-12)
    q93 = query_position(store, m, voxel_center_of(SPEC, np.array([93]))[0])
    assert q93["C_k"] == pytest.approx(c[0], abs=0) and q93["M_k"] == pytest.approx(ref.M[0])


def test_storage_figures_are_compact() -> None:
    fig = storage_figures(MapSpec("ur5", 10, 28, 2), voxels=128)
    n = 6
    # joint values (2 + 2 + 4 n B) + manipulability (4 B) + B-tree/page overhead per solution
    assert 4 * n + 8 <= fig["sqlite_bytes_per_solution"] <= 4 * n + 8 + 24
    assert fig["solutions"] > 1000 and fig["build_seconds_with_writes"] > 0
    # every pose costs its share of its solutions plus 1 bit of reach flag
    per_pose = fig["sqlite_bytes_per_solution"] * fig["solutions"] / fig["poses"]
    assert fig["sqlite_bytes_per_pose"] >= per_pose


def test_base_placement_matches_a_direct_ik_check(url: str) -> None:
    from ura.systems.capmaps.ik_ur import ur_ik
    from ura.systems.capmaps.kinematics import manipulability
    from ura.systems.capmaps.placement import base_placement, base_transform

    spec = MapSpec("ur5", 8, 8, 2)
    build_map(url, spec, progress=False)
    store = open_store(url)
    m = store.find_map(spec)
    # task poses: three reachable samples of the map, seen from a base at b_true
    ref = evaluate_voxels(spec, np.arange(spec.n_voxels))
    b_idx, p_idx = np.nonzero(ref.reachable)
    pick = [0, len(b_idx) // 3, 2 * len(b_idx) // 3]
    rots = pose_rotations(spec)
    T_B = np.array([np.eye(4)] * 3)
    T_B[:, :3, :3] = rots[p_idx[pick]]
    T_B[:, :3, 3] = voxel_center_of(spec, ref.voxel_ids[b_idx[pick]])
    b_true = np.array([0.8, -0.3, 0.0])
    tasks = base_transform(b_true, 0.0)[None] @ T_B
    # candidates on a grid of voxel-size steps through b_true: every candidate sees the task
    # poses on voxel centres with sampled orientations, so the map's answer is exact
    step = spec.voxel_size
    grid = b_true + step * np.stack(np.meshgrid([-2, -1, 0, 1, 2], [-2, -1, 0, 1, 2], [0],
                                                indexing="ij"), -1).reshape(-1, 3)
    ranked = base_placement(store, m, tasks, grid, top=len(grid))
    best, worst = ranked[0], ranked[-1]
    assert best.reached.all() and not worst.reached.all()
    assert best.score >= [c for c in ranked if np.allclose(c.position, b_true)][0].score
    assert np.max(best.position_error) < 1e-9 and np.max(best.angle_error) < 1e-6
    # direct check: IK of the exact task poses in the best base's frame, best m per pose
    T = np.linalg.inv(base_transform(best.position, 0.0))[None] @ tasks
    q, ok = ur_ik(T, "ur5")
    assert ok.any(axis=1).all()
    m_best = [manipulability(q[k][ok[k]], "ur5").max() for k in range(3)]
    # stored m is float32: 1e-6 relative
    assert best.score == pytest.approx(1.0 + np.mean(m_best), rel=1e-6)
