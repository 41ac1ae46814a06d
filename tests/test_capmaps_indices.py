"""Capability maps: evaluate_voxels and the indices D, B, M, C (Eq. 3.87-3.94) (issue 16)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from ura.systems.capmaps.evaluate import evaluate_voxels
from ura.systems.capmaps.indices import CollisionEnv
from ura.systems.capmaps.kinematics import fk
from ura.systems.capmaps.poses import pose_rotations, voxel_center_of
from ura.systems.capmaps.spec import CapmapInputError, MapSpec

SPEC = MapSpec("ur5", 6, 8, 3)  # 216 voxels x 24 poses
HOME = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])


@pytest.fixture(scope="module")
def whole():
    return evaluate_voxels(SPEC, np.arange(SPEC.n_voxels))


def _fields(vb) -> tuple[str, ...]:
    return ("voxel_ids", "reachable", "D", "B", "sol_voxel", "sol_pose", "sol_branch", "q",
            "manip", "M")


def _drake_yoshikawa(qs: np.ndarray) -> np.ndarray:
    """sqrt(det(J J^T)) of the registry UR5 (Drake) at joint vectors qs (k, 6) [rad]."""
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import JacobianWrtVariable

    from ura.models.registry import add_model, get_model

    info = get_model("ur5")
    plant = MultibodyPlant(0.0)
    add_model(plant, "ur5")
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    base = plant.GetFrameByName(info.robot.base_link)
    tool = plant.GetFrameByName(info.robot.ee_frame)
    out = []
    for q in qs:
        full = plant.GetPositions(ctx).copy()
        full[:6] = q
        plant.SetPositions(ctx, full)
        J = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kQDot, tool,
                                              np.zeros(3), base, tool)[:, :6]
        out.append(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))
    return np.array(out)


def test_batches_and_order_give_the_same_rows(whole):
    parts = [evaluate_voxels(SPEC, np.arange(lo, min(lo + 37, SPEC.n_voxels)))
             for lo in range(0, SPEC.n_voxels, 37)]
    for name in _fields(whole):
        joined = np.concatenate([getattr(p, name) for p in parts])
        assert np.array_equal(joined, getattr(whole, name), equal_nan=True), name
    # a voxel's rows do not depend on its neighbours in the batch
    ids = np.array([200, 3, 117])
    vb = evaluate_voxels(SPEC, ids)
    for k, v in enumerate(ids):
        rows = whole.sol_voxel == v
        assert np.array_equal(vb.q[vb.sol_voxel == v], whole.q[rows])
        assert vb.D[k] == whole.D[v] and np.array_equal(vb.reachable[k], whole.reachable[v])


def test_kernel_calls_split_into_rows_voxels_give_the_same_batch(whole, monkeypatch):
    """evaluate_voxels cuts a large batch into ur_solve_rows calls of ROWS_VOXELS voxels (a
    bounded row buffer): the concatenation is the single call's batch, bit for bit."""
    from ura.systems.capmaps import evaluate

    monkeypatch.setattr(evaluate, "ROWS_VOXELS", 37)  # 216 voxels: 6 calls
    split = evaluate_voxels(SPEC, np.arange(SPEC.n_voxels))
    assert len(whole.q) > 0
    for name in _fields(whole):
        a, b = getattr(split, name), getattr(whole, name)
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), name


def test_indices_follow_their_equations(whole):
    P = SPEC.poses_per_voxel
    assert whole.reachable.shape == (SPEC.n_voxels, P)
    assert np.allclose(whole.D, 100.0 * whole.reachable.sum(axis=1) / P, atol=1e-12)
    assert np.array_equal(whole.B, whole.D > 0)
    # Eq. 3.92: M is the mean of m over the voxel's solutions, NaN without any
    for v in (np.flatnonzero(whole.B)[:5]):
        rows = whole.sol_voxel == v
        assert whole.M[v] == pytest.approx(whole.manip[rows].mean(), rel=1e-12)
    assert np.all(np.isnan(whole.M[~whole.B]))
    # Eq. 3.93's m against Drake: Yoshikawa's sqrt(det(J J^T)) of the registry UR5's Jacobian
    # (CalcJacobianSpatialVelocity of the tool frame, in the tool frame) at 25 solution rows
    # spread over the map (the kernel's own det route is not compared with itself)
    rows = np.linspace(0, whole.manip.size - 1, 25).astype(int)
    m_drake = _drake_yoshikawa(whole.q[rows])
    np.testing.assert_allclose(whole.manip[rows], m_drake, rtol=1e-8, atol=1e-12)
    # a pose is reachable exactly when it has solution rows
    has = np.zeros_like(whole.reachable)
    has[whole.sol_voxel, whole.sol_pose] = True
    assert np.array_equal(has, whole.reachable)
    assert whole.sol_branch.min() >= 0 and whole.sol_branch.max() <= 7


def test_solutions_reach_their_voxel_pose(whole):
    rot = pose_rotations(SPEC)
    T = fk(whole.q, "ur5")
    centre = voxel_center_of(SPEC, whole.sol_voxel)
    assert np.abs(T[:, :3, 3] - centre).max() < 1e-8
    assert np.abs(T[:, :3, :3] - rot[whole.sol_pose]).max() < 1e-8


def test_reachability_matches_the_robots_reach(whole):
    # the tool can be neither beyond the arm's reach nor on the base axis inside d4
    c = voxel_center_of(SPEC, np.arange(SPEC.n_voxels))
    dist = np.linalg.norm(c - [0.0, 0.0, 0.089159], axis=1)
    assert not whole.B[dist > 0.425 + 0.39225 + 0.10915 + 0.09465 + 0.0823].any()
    assert whole.B[(dist > 0.3) & (dist < 0.6)].mean() > 0.9
    assert whole.sol_voxel.size > 1000


def test_fresh_process_gives_the_same_map(whole):
    code = ("import json, numpy as np;"
            "from ura.systems.capmaps.evaluate import evaluate_voxels;"
            "from ura.systems.capmaps.spec import MapSpec;"
            "vb = evaluate_voxels(MapSpec('ur5', 6, 8, 3), np.arange(60, 90));"
            "print(json.dumps([vb.q.sum().hex(), vb.D.tolist()]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=300)
    qsum, D = json.loads(out.stdout)
    rows = (whole.sol_voxel >= 60) & (whole.sol_voxel < 90)
    assert float.fromhex(qsum) == whole.q[rows].sum()  # bit-identical sum, same order
    assert D == whole.D[60:90].tolist()


def test_panda_map():
    spec = MapSpec("panda", 4, 6, 2, half_extent_m=0.8, q7_samples=3)
    vb = evaluate_voxels(spec, np.arange(spec.n_voxels))
    assert vb.B.any() and not vb.B.all()
    assert vb.sol_branch.max() < 8 * 3 and vb.q.shape[1] == 7
    assert np.allclose(vb.q[:, 6], spec.q7_grid()[vb.sol_branch // 8], atol=0)
    T = fk(vb.q, "panda")
    assert np.abs(T[:, :3, 3] - voxel_center_of(spec, vb.sol_voxel)).max() < 1e-8
    assert np.all(np.isfinite(vb.M[vb.B])) and np.all(vb.manip >= 0)


# ----------------------------------------------------------------------------- collision
@pytest.fixture(scope="module")
def self_env():
    pytest.importorskip("trimesh")
    return CollisionEnv(epsilon=0.01)


# trimesh's barycentric coordinates on degenerate faces of the repaired meshes
@pytest.mark.filterwarnings("ignore:divide by zero:RuntimeWarning")
@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")
def test_self_collision_agrees_with_exact_mesh_distances(self_env):
    """The RDF classification against exact signed distances to the repaired meshes (trimesh)
    on the same link pairs and surface points: the fit's 1-4 mm error only flips
    configurations whose closest pair lies within a few mm of epsilon."""
    import trimesh

    qs = np.random.default_rng(5).uniform(-np.pi, np.pi, (16, 6))
    free = self_env.collision_free(qs, "ur5")
    setup = self_env._setup("ur5")
    rdf, pairs, pts = setup["rdf"], setup["pairs"], setup["link_points"]
    assert (0, 3) in pairs and (2, 3) not in pairs  # chain gap 3: base-forearm, not neighbours
    exact = np.empty(len(qs))
    for i, q in enumerate(qs):
        X = rdf.link_poses(q)
        dmin = np.inf
        for a, b in pairs:
            mesh = rdf.link_mesh(rdf.link_names[a])
            mesh.apply_transform(X[a])
            pb = pts[b] @ X[b, :3, :3].T + X[b, :3, 3]
            lo, hi = mesh.bounds  # points beyond the box grown by 3 cm are not needed
            near = np.all((pb > lo - 0.03) & (pb < hi + 0.03), axis=1)
            if near.any():
                dmin = min(dmin, -float(trimesh.proximity.signed_distance(mesh, pb[near]).max()))
        exact[i] = dmin
    clear = np.abs(exact - 0.01) > 0.006  # outside the fit's error band around epsilon
    assert clear.sum() >= 10
    assert np.array_equal(free[clear], exact[clear] >= 0.01)
    assert (~free).any() and free.any()
    assert self_env.collision_free(HOME[None], "ur5")[0]


def test_environment_points(self_env):
    rdf = self_env._setup("ur5")["rdf"]
    X = rdf.link_poses(HOME)
    li = rdf.link_names.index("forearm_link")
    surf = np.asarray(rdf.link_mesh("forearm_link").vertices)[::40] @ X[li, :3, :3].T + X[li,
                                                                                        :3, 3]
    surf = surf[np.hypot(surf[:, 0], surf[:, 1]) > 0.2]  # away from the joint-1 axis
    qs = np.stack([HOME, HOME + [np.pi, 0, 0, 0, 0, 0]])  # the second turned away
    on = CollisionEnv(points=surf, epsilon=0.01, self_collision=False)
    assert on.collision_free(qs, "ur5").tolist() == [False, True]
    far = CollisionEnv(points=np.array([[5.0, 5.0, 5.0]]), self_collision=False)
    assert far.collision_free(qs, "ur5").all()
    # the index of a batch: C in [0, 1], NaN where a voxel has no solution
    spec = MapSpec("ur5", 4, 6, 2)
    vb = evaluate_voxels(spec, np.arange(spec.n_voxels), manipulability=False,
                         collision=CollisionEnv(points=surf))
    assert vb.manip is None and vb.M is None
    assert np.all(np.isnan(vb.C[~vb.B])) and np.all((vb.C[vb.B] >= 0) & (vb.C[vb.B] <= 1))
    assert len(vb.collision_free) == len(vb.q)


def test_collision_env_rejects_bad_input():
    with pytest.raises(CapmapInputError, match="NaN"):
        CollisionEnv(points=np.array([[0.0, np.nan, 0.0]]))
    with pytest.raises(CapmapInputError, match="epsilon"):
        CollisionEnv(epsilon=-0.1)
    with pytest.raises(CapmapInputError, match="no registry model"):
        CollisionEnv().collision_free(np.zeros((1, 6)), "ur10")
    with pytest.raises(CapmapInputError, match=r"\(S, 6\)"):
        CollisionEnv().collision_free(np.zeros((1, 7)), "ur5")


@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_collision_link_poses_match_the_rdf_kinematics(robot):
    """The POE link-pose kernel of the collision test against the RDF's own tree FK
    (URDF rounding ~1e-11 for the UR5)."""
    env = CollisionEnv()
    rdf = env._setup(robot)["rdf"]
    qs = np.random.default_rng(1).uniform(-2.5, 2.5, (20, rdf.nq))
    XL, XM = env._poses(rdf, qs)
    ref = rdf.link_poses(qs)
    assert np.abs(XL - ref).max() < 1e-9
    assert np.abs(XM - ref @ rdf.X_LM[None]).max() < 1e-9
