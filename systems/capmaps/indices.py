"""Per-voxel indices (Eq. 3.87, 3.88, 3.92, 3.94) and the collision test (Eq. 3.93).

:class:`CollisionEnv` classifies IK solutions as collision-free or not with the project's
learned Robotic Distance Function (:class:`ura.systems.rdf.RobotRdf`, thesis Sec. 3.3):

- environment: a configuration q collides when some environment point p_j (M, 3) [m] in the
  robot base frame has f_R(p_j, q) < epsilon (Eq. 3.93), f_R the minimum over the links;
- self-collision: every link carries surface points (vertices of its repaired RDF mesh,
  subsampled to at most ``self_points`` per link); link b's points are tested against the
  field of link a for the pairs (a, b) at least ``chain_gap`` joints apart along the
  kinematic chain (the CA task's rule, :mod:`ura.systems.tp.collision_model`), leaving out
  pairs that are within epsilon in >= 95 % of 64 seeded random configurations (they touch
  by construction); a q collides when any such point has f_a < epsilon.

Pairs whose point lies outside the link's bounding ball or its mesh's bounding box, grown by
epsilon, are not evaluated (a point that far is farther than epsilon from the link's mesh;
Sec. 3.3.10's culling), nor configurations already found in collision. Distances
are those of the plain fitted field (no safety margin), whose held-out error within 5 cm of
the surface is 1-4 mm (models/rdf/*.json): epsilon should be chosen above it.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from .spec import CapmapInputError, robot_kinematics

__all__ = [
    "DEFAULT_CHAIN_GAP",
    "DEFAULT_EPSILON",
    "RDF_ORDER",
    "CollisionEnv",
    "collision_index",
    "manipulability_index",
    "reachability_index",
]

DEFAULT_EPSILON = 0.01  # [m] Eq. 3.93 threshold: above the fits' ~1-4 mm held-out error
DEFAULT_CHAIN_GAP = 3  # links fewer joints apart are never tested against each other
RDF_ORDER = 8  # Bernstein order of the RDF weights used (models/rdf/<robot>_N8)
SELF_POINTS = 96  # surface points per link for self-collision
_ALWAYS_FRACTION = 0.95
_ALWAYS_SAMPLES = 64
_BATCH = 4096  # configurations per RDF evaluation pass (bounds memory)


def reachability_index(reachable: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """D (B,) [%] (Eq. 3.87) and B (B,) bool (Eq. 3.88) from reachable (B, P) bool."""
    reachable = np.asarray(reachable, dtype=bool)
    if reachable.shape[1] == 0:
        return np.zeros(len(reachable)), np.zeros(len(reachable), dtype=bool)
    return reachable.mean(axis=1) * 100.0, reachable.any(axis=1)


def _per_voxel_mean(rows: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    count = np.bincount(rows, minlength=n).astype(np.float64)
    total = np.bincount(rows, weights=np.asarray(values, dtype=np.float64), minlength=n)
    out = np.full(n, np.nan)
    np.divide(total, count, out=out, where=count > 0)
    return out


def manipulability_index(rows: np.ndarray, m: np.ndarray, n: int) -> np.ndarray:
    """M (n,) (Eq. 3.92): mean of m over each voxel's solutions; NaN where it has none.

    rows (S,): the voxel's position 0..n-1 in the batch for each solution.
    """
    return _per_voxel_mean(rows, m, n)


def collision_index(rows: np.ndarray, free: np.ndarray, n: int) -> np.ndarray:
    """C (n,) (Eq. 3.94): fraction of collision-free solutions per voxel; NaN where none."""
    return _per_voxel_mean(rows, np.asarray(free, dtype=np.float64), n)


@functools.lru_cache(maxsize=4)
def _rdf(model: str):
    from ura.systems.rdf import RobotRdf

    return RobotRdf.load(model, RDF_ORDER, train=False, progress=False)


@functools.lru_cache(maxsize=4)
def _boxes_of(rdf) -> np.ndarray:
    out = np.empty((len(rdf.link_names), 2, 3))
    for li, name in enumerate(rdf.link_names):
        v = np.asarray(rdf.link_mesh(name).vertices, dtype=np.float64)  # link frame
        X = rdf.X_LM[li]
        v_m = (v - X[:3, 3]) @ X[:3, :3]  # mesh frame
        out[li, 0], out[li, 1] = v_m.min(axis=0), v_m.max(axis=0)
    out.setflags(write=False)
    return out


@functools.lru_cache(maxsize=4)
def _link_chain(rdf, robot: str) -> tuple:
    """(screws, moved_by, X0, X_LM) of :func:`._kernels_kin.link_poses` for the RDF's links.

    moved_by[l]: how many leading joints move link l (found by moving each joint in turn);
    X0: the links' poses at q = 0 from the RDF's own kinematics.
    """
    from .kinematics import poe_model

    screws, _ = poe_model(robot)
    n = len(screws)
    X0 = np.ascontiguousarray(rdf.link_poses(np.zeros(n)))
    moved_by = np.zeros(len(X0), dtype=np.int64)
    for k in range(n):
        dq = np.zeros(n)
        dq[k] = 0.3
        moved = np.abs(rdf.link_poses(dq) - X0).max(axis=(1, 2)) > 1e-9
        moved_by[moved] = k + 1
    return (np.ascontiguousarray(screws), moved_by, X0,
            np.ascontiguousarray(rdf.X_LM, dtype=np.float64))


def _mesh_boxes(rdf) -> np.ndarray:
    """(L, 2, 3) [m] min / max corners of every link mesh in its mesh frame (cached)."""
    return _boxes_of(rdf)


def _chain(rdf) -> np.ndarray:
    from ura.systems.tp.collision_model import chain_distances

    return chain_distances(rdf)


@dataclasses.dataclass(frozen=True, eq=False)
class CollisionEnv:
    """What the collision index tests (Eq. 3.93-3.94), see the module docstring.

    Attributes:
        points: (M, 3) environment points [m] in the robot base frame (M may be 0).
        epsilon: [m] threshold of Eq. 3.93 (a configuration with f_R < epsilon collides).
        self_collision: test the link pairs >= chain_gap joints apart.
        chain_gap: see the module docstring.
        self_points: surface points per link for the self-collision test.
    """

    points: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))
    epsilon: float = DEFAULT_EPSILON
    self_collision: bool = True
    chain_gap: int = DEFAULT_CHAIN_GAP
    self_points: int = SELF_POINTS

    def __post_init__(self) -> None:
        p = np.asarray(self.points, dtype=np.float64).reshape(-1, 3) if np.size(
            self.points) else np.zeros((0, 3))
        if not np.all(np.isfinite(p)):
            raise CapmapInputError("environment points contain NaN or inf")
        p = np.ascontiguousarray(p)
        p.setflags(write=False)
        object.__setattr__(self, "points", p)
        if not (np.isfinite(self.epsilon) and self.epsilon >= 0.0):
            raise CapmapInputError(f"epsilon must be a finite length >= 0 [m], got "
                                   f"{self.epsilon!r}")

    def key(self) -> dict:
        """JSON-able description (the environment's sha256, not its points)."""
        import hashlib

        return {"points_sha256": hashlib.sha256(self.points.tobytes()).hexdigest(),
                "n_points": len(self.points), "epsilon_m": float(self.epsilon),
                "self_collision": bool(self.self_collision), "chain_gap": int(self.chain_gap),
                "self_points": int(self.self_points), "rdf_order": RDF_ORDER}

    # ------------------------------------------------------------------ set-up (cached)
    def _setup(self, robot: str) -> dict:
        cache = self.__dict__.setdefault("_cache", {})
        if robot not in cache:
            kin = robot_kinematics(robot)
            if kin.model is None:
                raise CapmapInputError(f"{robot} has no registry model, so no RDF: the "
                                       "collision index needs one (ur5, panda)")
            rdf = _rdf(kin.model)
            cache[robot] = {"rdf": rdf, **self._self_pairs(rdf, kin)}
        return cache[robot]

    def _self_pairs(self, rdf, kin) -> dict:
        L = len(rdf.link_names)
        pts = []
        for name in rdf.link_names:
            v = np.asarray(rdf.link_mesh(name).vertices, dtype=np.float64)
            step = max(1, int(np.ceil(len(v) / self.self_points)))
            pts.append(v[::step][: self.self_points])
        if not self.self_collision:
            return {"pairs": [], "link_points": pts}
        chain = _chain(rdf)
        cand = [(a, b) for a in range(L) for b in range(L)
                if a != b and chain[a, b] >= self.chain_gap]
        rng = np.random.default_rng(0)
        lo = np.maximum(np.asarray(kin.q_lower), -np.pi)
        hi = np.minimum(np.asarray(kin.q_upper), np.pi)
        qs = rng.uniform(lo, hi, (_ALWAYS_SAMPLES, kin.n))
        hits = self._pair_hits(rdf, qs, cand, pts)  # (C, len(cand))
        keep = [c for c, frac in zip(cand, hits.mean(axis=0), strict=True)
                if frac < _ALWAYS_FRACTION]
        return {"pairs": keep, "link_points": pts}

    def _pair_hits(self, rdf, qs: np.ndarray, pairs, pts) -> np.ndarray:
        """(C, len(pairs)) bool: some point of link b within epsilon of link a."""
        XL, XM = self._poses(rdf, qs)
        flat, off = self._flat(pts)
        out = np.zeros((len(qs), len(pairs)), dtype=bool)
        none = np.zeros(len(qs), dtype=bool)
        from ._kernels_coll import env_grid

        empty = env_grid(np.zeros((0, 3)))
        for k, (a, b) in enumerate(pairs):
            out[:, k] = self._hits(rdf, XL, XM, a, np.array([b]), flat, off, empty, none)
        return out

    def _env_grid(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        cache = self.__dict__.setdefault("_cache", {})
        if "grid" not in cache:
            from ._kernels_coll import env_grid

            cache["grid"] = env_grid(self.points)
        return cache["grid"]

    def _poses(self, rdf, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Link and mesh-frame poses (C, L, 4, 4) of the RDF's links (POE kernel)."""
        from ._kernels_kin import link_poses

        chain = _link_chain(rdf, rdf.robot_name)
        return link_poses(np.ascontiguousarray(qs, dtype=np.float64), *chain)

    @staticmethod
    def _flat(pts) -> tuple[np.ndarray, np.ndarray]:
        off = np.concatenate([[0], np.cumsum([len(p) for p in pts])]).astype(np.int64)
        return np.ascontiguousarray(np.concatenate(pts)), off

    def _hits(self, rdf, XL, XM, a: int, partners: np.ndarray, flat, off, env, skip
              ) -> np.ndarray:
        """(C,) bool: a partner's surface point or an environment point has f_a < epsilon.

        ``env``: (sorted points, grid, cells) of :func:`._kernels_coll.env_grid`.
        Configurations with ``skip`` True are not evaluated (reported False).
        """
        from ._kernels_coll import cull_link

        pts_env, grid, cells = env
        cfg, p_m = cull_link(XL, XM, a, partners.astype(np.int64), rdf.sphere_center_L,
                             rdf.sphere_radius, _mesh_boxes(rdf), flat, off, pts_env, grid,
                             cells, float(self.epsilon), skip)
        hit = np.zeros(len(XL), dtype=bool)
        if len(cfg):
            d, _ = rdf.link_fields(np.full(len(cfg), a), p_m)
            hit[cfg[d < self.epsilon]] = True
        return hit

    # ------------------------------------------------------------------ the test
    def collision_free(self, q: np.ndarray, robot: str) -> np.ndarray:
        """(S,) bool: q (S, n) [rad] has no environment or self collision (Eq. 3.93)."""
        q = np.asarray(q, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != robot_kinematics(robot).n:
            raise CapmapInputError(f"q must have shape (S, {robot_kinematics(robot).n}), got "
                                   f"{q.shape}")
        free = np.ones(len(q), dtype=bool)
        if len(q) == 0:
            return free
        s = self._setup(robot)
        rdf, pairs, pts = s["rdf"], s["pairs"], s["link_points"]
        flat, off = self._flat(pts)
        env = self._env_grid()
        L = len(rdf.link_names)
        partners = [np.array([b for (a2, b) in pairs if a2 == a], dtype=np.int64)
                    for a in range(L)]
        for lo in range(0, len(q), _BATCH):
            XL, XM = self._poses(rdf, q[lo: lo + _BATCH])
            hit = np.zeros(len(XL), dtype=bool)
            for a in range(L):
                if len(partners[a]) or len(self.points):
                    hit |= self._hits(rdf, XL, XM, a, partners[a], flat, off, env, hit)
            free[lo: lo + _BATCH] = ~hit
        return free
