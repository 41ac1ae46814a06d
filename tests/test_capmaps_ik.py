"""Capability maps: poses, UR and Panda IK, POE Jacobian, checked against Drake (issue 16).

Tolerances: the DH chains and Drake's plant of the registry URDF agree to ~1e-11 (the URDF
stores rounded rotations), so pose comparisons with Drake use 1e-8; the IK's own mask
keeps only solutions with FK residual <= 1e-9 (EPS_RESIDUAL), compared at 1e-8.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from ura.systems.capmaps import ik_panda, ik_ur, kinematics
from ura.systems.capmaps.poses import fibonacci_directions, pose_rotations, voxel_center_of
from ura.systems.capmaps.spec import ROBOTS, CapmapInputError, MapSpec, voxel_centers, voxel_poses

TOL_DRAKE = 1e-8  # [m, unitless] URDF rounding ~1e-11, margin for accumulated error
TOL_SELF = 1e-8


@functools.lru_cache(maxsize=2)
def _drake(name):
    """(name, pose(q) -> (4, 4), jacobian(q) -> (6, n), plant) of the registry model."""
    from pydrake.multibody.plant import MultibodyPlant

    from ura.models.registry import add_model, get_model

    info = get_model(name)
    plant = MultibodyPlant(0.0)
    add_model(plant, name)
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    base = plant.GetFrameByName(info.robot.base_link)
    tool = plant.GetFrameByName(info.robot.ee_frame)
    n = len(info.robot.joint_names)

    def pose(q):
        full = plant.GetPositions(ctx).copy()
        full[:n] = q
        plant.SetPositions(ctx, full)
        return tool.CalcPose(ctx, base).GetAsMatrix4()

    def jac(q):
        from pydrake.multibody.tree import JacobianWrtVariable

        pose(q)
        return plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kQDot, tool,
                                                 np.zeros(3), base, tool)[:, :n]

    return name, pose, jac, plant


@pytest.fixture(scope="module", params=["ur5", "panda"])
def drake_robot(request):
    return _drake(request.param)


def _random_q(name, n, seed):
    kin = ROBOTS[name]
    rng = np.random.default_rng(seed)
    return rng.uniform(np.maximum(kin.q_lower, -np.pi), np.minimum(kin.q_upper, np.pi),
                       (n, kin.n))


# ----------------------------------------------------------------------------- spec, poses
def test_spec_validation_and_fingerprint():
    with pytest.raises(CapmapInputError, match="known: ur5, ur5e, ur10, panda"):
        MapSpec("kuka", 10, 8, 4)
    for bad in (0, -3, 2.5, True):
        with pytest.raises(CapmapInputError, match="resolution"):
            MapSpec("ur5", bad, 8, 4)
    with pytest.raises(CapmapInputError, match="half_extent_m"):
        MapSpec("ur5", 4, 8, 4, half_extent_m=-1.0)
    a, b = MapSpec("ur5", 10, 8, 4), MapSpec("ur5", 10, 8, 4)
    assert a.fingerprint() == b.fingerprint() and len(a.fingerprint()) == 64
    assert a.fingerprint() != MapSpec("ur5", 10, 8, 5).fingerprint()
    assert a.fingerprint() != MapSpec("ur10", 10, 8, 4).fingerprint()
    assert "q7_samples" not in a.key() and MapSpec("panda", 4, 4, 2).key()["q7_samples"] == 8
    import json

    assert json.loads(json.dumps(a.key())) == a.key()


def test_fibonacci_directions_are_quasi_uniform():
    z = fibonacci_directions(500)
    assert np.allclose(np.linalg.norm(z, axis=1), 1.0, atol=1e-12)
    # uniform on the sphere: z-coordinate uniform on [-1, 1] (Archimedes), mean ~ 0
    assert abs(z.mean(axis=0)).max() < 0.01
    hist, _ = np.histogram(z[:, 2], bins=10, range=(-1, 1))
    assert hist.min() >= 49 and hist.max() <= 51  # 50 per band, stratified by construction


def test_voxel_grid_and_poses():
    spec = MapSpec("ur5", 5, 6, 3, half_extent_m=1.0)
    c = voxel_centers(spec)
    assert c.shape == (125, 3)
    assert np.allclose(c[0], [-0.8, -0.8, -0.8]) and np.allclose(c[-1], [0.8, 0.8, 0.8])
    assert np.allclose(c[1] - c[0], [0, 0, 0.4])  # id = ix r^2 + iy r + iz
    ids = np.array([7, 0, 124])
    assert np.allclose(voxel_center_of(spec, ids), c[ids], atol=1e-15)
    P = voxel_poses(spec, ids)
    assert P.shape == (3, 18, 4, 4)
    R = P[..., :3, :3]
    assert np.allclose(R @ np.swapaxes(R, -1, -2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0, atol=1e-12)
    assert np.allclose(P[..., :3, 3], c[ids][:, None], atol=1e-15)
    # the z axis of pose k * rolls + j is direction k, rolls turn about it
    z = fibonacci_directions(6)
    rot = pose_rotations(spec)
    assert np.allclose(rot[3 * 2 + 1][:, 2], z[2], atol=1e-12)
    with pytest.raises(CapmapInputError, match=r"\[0, 125\)"):
        voxel_poses(spec, [125])


# ----------------------------------------------------------------------------- FK vs Drake
def test_dh_fk_matches_drake(drake_robot):
    name, pose, _, _ = drake_robot
    for q in _random_q(name, 20, 1):
        assert np.abs(kinematics.fk(q, name) - pose(q)).max() < TOL_DRAKE


def test_body_jacobian_and_manipulability_match_drake(drake_robot):
    name, _, jac, _ = drake_robot
    qs = _random_q(name, 15, 2)
    J, _ = kinematics.body_jacobian(qs, name)
    m = kinematics.manipulability(qs, name)
    for i, q in enumerate(qs):
        Jd = jac(q)
        assert np.abs(J[i] - Jd).max() < TOL_DRAKE
        md = np.sqrt(np.linalg.det(Jd @ Jd.T))
        assert m[i] == pytest.approx(md, rel=1e-8, abs=1e-12)


# ----------------------------------------------------------------------------- UR IK
@pytest.mark.parametrize("robot", ["ur5", "ur5e", "ur10"])
def test_ur_ik_all_branches_reproduce_the_pose(robot):
    q0 = _random_q(robot, 400, 3)
    T = kinematics.fk(q0, robot)
    q, ok = ik_ur.ur_ik(T, robot)
    assert q.shape == (400, 8, 6) and ok.shape == (400, 8)
    err = np.abs(kinematics.fk(q, robot) - T[:, None]).max(axis=(-1, -2))
    assert err[ok].max() < TOL_SELF
    # the configuration the pose came from is among the branches (mod 2 pi)
    d = np.abs(np.angle(np.exp(1j * (q - q0[:, None])))).max(axis=-1)
    assert np.all(np.where(ok, d, np.inf).min(axis=1) < 1e-6)
    # generic poses: solutions come in pairs, and many poses have all 8
    counts = ok.sum(axis=1)
    assert np.all(counts % 2 == 0) and (counts == 8).mean() > 0.5
    # the 8 branches are distinct configurations
    full = ok.all(axis=1)
    qq = q[full]
    gaps = np.abs(np.angle(np.exp(1j * (qq[:, :, None] - qq[:, None, :])))).max(-1)
    assert np.all(gaps + np.eye(8) * 9 > 1e-6)


def test_ur5_ik_solutions_checked_with_drake():
    _, pose, _, _ = _drake("ur5")
    T = kinematics.fk(_random_q("ur5", 12, 4), "ur5")
    q, ok = ik_ur.ur_ik(T)
    n = 0
    for i in range(len(T)):
        for b in np.flatnonzero(ok[i]):
            assert np.abs(pose(q[i, b]) - T[i]).max() < TOL_DRAKE
            n += 1
    assert n >= 60  # most of the 12 x 8 branches exist


def test_ur_mask_rejects_what_it_must():
    kin = ROBOTS["ur5"]
    T = np.eye(4)
    T[:3, 3] = [2.0, 0.0, 0.3]  # beyond reach (~0.95 m)
    assert not ik_ur.ur_ik(T)[1].any()
    # a wrist singularity (theta5 = 0: joints 4 and 6 aligned): rejected, not returned
    q_sing = np.array([0.3, -1.0, 1.2, -0.5, 0.0, 0.7])
    q, ok = ik_ur.ur_ik(kinematics.fk(q_sing, "ur5"))
    assert np.all(np.abs(np.sin(q[ok][:, 4])) >= ik_ur.EPS_WRIST)
    # joint limits: narrow the elbow to [0, pi] and only elbow-up branches remain
    import dataclasses

    lo = list(kin.q_lower)
    lo[2] = 0.0
    narrow = dataclasses.replace(kin, q_lower=tuple(lo))
    T = kinematics.fk(_random_q("ur5", 50, 5), "ur5")
    q, ok = ik_ur.ur_ik(T, narrow)
    q_all, ok_all = ik_ur.ur_ik(T)
    assert np.all(q[ok][:, 2] >= 0.0)
    assert ok.sum() < ok_all.sum()
    # the narrowed limits take the angles-first path: a branch with theta3 within 1e-9 rad of
    # the new limit may round to either side there, so compare away from it
    away = np.abs(q_all[..., 2]) > 1e-9
    assert (ok == (ok_all & (q_all[..., 2] >= 0.0)))[away].all()


# A branch whose solution lies within these margins of a mask threshold may be admitted by
# one implementation and rejected by the other: the numba kernel ((cos, sin) pairs, square
# roots) and the numpy baseline (acos / atan2) round differently, and libm / CPU differences
# move the last bits. Margins: |sin th5| within 10x EPS_WRIST, th3 within 1e-6 rad of 0 or
# +-pi (|c3| within ~5e-13 of 1), an angle within 1e-9 rad of the +-pi wrap / a +-pi limit,
# the FK residual above EPS_RESIDUAL / 10.
NEAR_WRIST = 10 * ik_ur.EPS_WRIST
NEAR_ELBOW = 1e-6  # [rad]
NEAR_PI = 1e-9  # [rad]
MISMATCH_FRACTION = 1e-3  # of all (pose, branch) slots, and only near a threshold
TOL_Q = 1e-9  # [rad] the two formulas agree to rounding, amplified near singular branches


def _near_threshold(q, T, robot="ur5"):
    """(k,) bool: solutions q (k, 6) of targets T (k, 4, 4) within a margin of a mask test."""
    res = np.abs(kinematics.fk(q, robot) - T)[:, :3, :].max(axis=(1, 2))
    q3 = np.abs(q[:, 2])
    return ((np.abs(np.sin(q[:, 4])) < NEAR_WRIST) | (q3 < NEAR_ELBOW)
            | (np.pi - q3 < NEAR_ELBOW) | np.any(np.pi - np.abs(q) < NEAR_PI, axis=1)
            | (res > ik_ur.EPS_RESIDUAL / 10))


def test_ur_numpy_baseline_matches_kernel():
    T = kinematics.fk(_random_q("ur5", 300, 6), "ur5")
    q, ok = ik_ur.ur_ik(T)
    qn, okn = ik_ur.ur_ik_numpy(T)
    assert ok.sum() > 1000  # most of the 300 x 8 branches exist: a real comparison
    diff = ok != okn
    assert diff.mean() <= MISMATCH_FRACTION
    i, b = np.nonzero(diff)
    q_admitted = np.where(ok[i, b][:, None], q[i, b], qn[i, b])
    assert np.all(_near_threshold(q_admitted, T[i]))  # no mismatch away from a threshold
    both = ok & okn
    dq = np.angle(np.exp(1j * (q[both] - qn[both])))  # the +-pi wrap may differ
    assert np.abs(dq).max() < TOL_Q


@pytest.mark.parametrize("robot", ["ur5", "ur5e", "ur10"])
def test_ur_reach_counts_equal_solve_mask(robot):
    """The counts-only kernel (the benchmark's ``reach_counts_only``) admits exactly the
    branches ur_solve (what a build runs) admits: the same mask code, only no atan2."""
    from ura.systems.capmaps._kernels_ur import ur_reach_counts, ur_solve

    spec = MapSpec(robot, 5, 6, 4)
    prm = ik_ur.ur_params(robot)
    rots = np.ascontiguousarray(pose_rotations(spec))
    centers = np.ascontiguousarray(voxel_center_of(spec, np.arange(spec.n_voxels)))
    counts = ur_reach_counts(centers, rots, prm)
    _, ok = ur_solve(centers, rots, prm)
    assert counts.shape == ok.shape[:2]
    # the two specialisations of one kernel are compiled separately (LLVM may contract a
    # multiply-add differently), so a branch exactly at a mask threshold may round apart:
    # allow at most 1e-4 of the poses to differ, by one branch
    diff = np.abs(counts.astype(np.int64) - ok.sum(axis=2))
    assert diff.max(initial=0) <= 1 and diff.sum() <= max(1, 1e-4 * diff.size)
    assert 0.05 < (counts > 0).mean() < 0.95  # a map with reachable and unreachable poses


@pytest.mark.parametrize("robot", ["ur5", "ur5e", "ur10"])
@pytest.mark.parametrize("narrow", [False, True])
def test_ur_solve_rows_is_the_solve_mask_gathered(robot, narrow):
    """``ur_solve_rows`` (the build's kernel: rows gathered inside, the voxel-independent part
    of the DH targets precomputed, atan2 only for admitted branches) returns exactly
    ``np.nonzero`` of ur_solve's mask and its q rows, bit for bit (the stored map must not
    change). ``narrow``: joint limits inside [-pi, pi] (the angles are then taken before the
    residual check, for the limit test), which must also reject some branches."""
    from ura.systems.capmaps._kernels_ur import ur_solve, ur_solve_rows

    spec = MapSpec(robot, 5, 6, 4)
    prm = ik_ur.ur_params(robot)
    if narrow:
        prm[6:12], prm[12:18] = -2.0, 2.0  # [rad]
    rots = np.ascontiguousarray(pose_rotations(spec))
    centers = np.ascontiguousarray(voxel_center_of(spec, np.arange(spec.n_voxels)))
    q, ok = ur_solve(centers, rots, prm)
    reachable, counts, pose, branch, q_rows = ur_solve_rows(centers, rots, prm)
    b, p, k = np.nonzero(ok)
    assert np.array_equal(reachable, ok.any(axis=2))
    assert np.array_equal(counts, np.bincount(b, minlength=spec.n_voxels))
    assert np.array_equal(pose, p) and pose.dtype == np.int32
    assert np.array_equal(branch, k) and branch.dtype == np.int16
    assert q_rows.tobytes() == np.ascontiguousarray(q[b, p, k]).tobytes()  # bit-identical
    wide = ur_solve(centers, rots, ik_ur.ur_params(robot))[1].sum()
    assert (len(q_rows) < 0.9 * wide) if narrow else (len(q_rows) == wide)
    if narrow:
        assert np.all(np.abs(q_rows) <= 2.0)


def test_ik_rejects_bad_input():
    with pytest.raises(CapmapInputError, match=r"\(\.\.\., 4, 4\)"):
        ik_ur.ur_ik(np.eye(3))
    with pytest.raises(CapmapInputError, match="NaN"):
        ik_ur.ur_ik(np.full((4, 4), np.nan))
    with pytest.raises(CapmapInputError, match="not a UR"):
        ik_ur.ur_ik(np.eye(4), "panda")


# ----------------------------------------------------------------------------- Panda IK
def test_panda_ik_reproduces_poses_and_finds_the_source():
    _, pose, _, _ = _drake("panda")
    q0 = _random_q("panda", 150, 7)
    T = kinematics.fk(q0, "panda")
    found = 0
    checked = 0
    for i in range(len(q0)):
        q, ok = ik_panda.panda_ik(T[i], q0[i, 6])
        assert q.shape == (8, 7)
        if ok.any():
            err = np.abs(kinematics.fk(q[ok], "panda") - T[i]).max()
            assert err < TOL_SELF
        found += np.any(np.where(ok, np.abs(q - q0[i]).max(axis=-1), np.inf) < 1e-6)
        if i < 10:  # Drake's plant of the registry model, every admissible branch
            for b in np.flatnonzero(ok):
                assert np.abs(pose(q[b]) - T[i]).max() < TOL_DRAKE
                checked += 1
    assert found == len(q0)
    assert checked >= 20


def test_panda_q7_grid_and_limits():
    q0 = _random_q("panda", 40, 8)
    T = kinematics.fk(q0, "panda")
    grid = MapSpec("panda", 4, 4, 2, q7_samples=5).q7_grid()
    assert grid[0] == pytest.approx(-2.8973) and grid[-1] == pytest.approx(2.8973)
    q, ok = ik_panda.panda_ik(T, grid)
    assert q.shape == (40, 40, 7)
    kin = ROBOTS["panda"]
    sol = q[ok]
    assert np.all(sol >= np.array(kin.q_lower) - 1e-12)
    assert np.all(sol <= np.array(kin.q_upper) + 1e-12)
    # branch 8 j + k carries q7 = grid[j]
    j = np.nonzero(ok)[1] // 8
    assert np.allclose(sol[:, 6], grid[j], atol=0)
    err = np.abs(kinematics.fk(sol, "panda") - np.repeat(T, ok.sum(1), axis=0)).max()
    assert err < TOL_SELF
    # outside the q7 range: nothing
    assert not ik_panda.panda_ik(T[0], 3.0)[1].any()
