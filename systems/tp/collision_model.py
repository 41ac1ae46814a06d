"""The geometry of whole-body collision avoidance through RDFs (thesis Sec. 4.4.5), pure numpy.

The query math of the CA task (:class:`~ura.systems.tp.tasks.collision.CollisionAvoidanceTask`),
computed in a diagram once per instant by :class:`~ura.systems.tp.collision_query.
CollisionQuerySystem`. The rows:

* obstacle sets (Sec. 4.4.5): the environment cloud P^env, shared by all links (an input
  port, world frame), and the self cloud P^self: points sampled once on every link's
  (repaired) mesh, moved with the robots' forward kinematics, filtered per link through a
  precomputed :class:`SelfCollisionMap` (which link pairs can ever meet: not the link itself,
  not its kinematic neighbours, not pairs that are always or never within reach). With
  several robots the self cloud of one robot's links includes the other robots' links: the
  composite system of the dual-arm experiment (intra- and inter-robot SCA);
* the most critical point per link and set, p̄ = argmin f (Eq. 4.68), comes from the RDF's
  culled per-link minimum (``RobotRdf.link_minima``), with the robot-side point on the link's
  zero level set (Eq. 3.69);
* row J_j = -∇fᵀ J_j^lin (Eq. 4.69-4.70): ``link_minima`` gives ∂f/∂q at the fixed obstacle
  point, which equals -∇fᵀ J^lin at the obstacle point, and equals it at the projected robot
  point too (the two differ by ω × (p - p_robot) with p - p_robot ∥ ∇f, orthogonal to ∇f);
* activation a_jj = max(s_env, s_self) with s = s(f, d_min, d_max) of Eq. 4.8 (Eq. 4.71);
* reference Eq. 4.72: ẋ_j = K / (f_j - d_safe) [m/s], the rate at which the clearance should
  grow, capped at ``max_rate`` (the barrier stays finite at and below d_safe).

The obstacle side of a self pair moves with q as well; like the thesis, the row only accounts
for the motion of the link's own point (the other link has its own row pushing it away).

Units: m, m/s; K in m²/s. Robots must have fixed bases (their RDF joints are the robot's
controlled joints). Pure numpy: the RDF objects are ``ura.systems.rdf.RobotRdf`` (duck-typed:
``link_minima``, ``link_poses``, ``link_mesh``, ``link_names``, ``joint_names``, ``tree``).

No ``from __future__ import annotations``: the gains dataclass is loadable with Drake's
``yaml_load_typed``.
"""

import dataclasses as dc
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .activation import sigmoid
from .errors import TpParameterError

__all__ = [
    "CollisionAvoidanceGains",
    "CollisionModel",
    "CollisionRobot",
    "SelfCollisionMap",
    "barrier_rate",
    "chain_distances",
]


@dc.dataclass
class CollisionAvoidanceGains:
    """Thresholds and gains of the CA task (Eq. 4.71-4.72), uniform over links.

    d_min < d_max [m]: the environment activation band (1 below d_min, 0 above d_max);
    d_safe < d_min [m]: the barrier's minimum admissible clearance.
    d_min_self, d_max_self, d_safe_self: the same for self (and inter-robot) collisions;
      NaN -> the environment values.
    gain: K of Eq. 4.72 [m²/s] (> 0); max_rate: cap of the barrier reference [m/s] (> 0).
    """

    d_min: float = 0.2
    d_max: float = 0.4
    d_safe: float = 0.05
    d_min_self: float = float("nan")
    d_max_self: float = float("nan")
    d_safe_self: float = float("nan")
    gain: float = 0.02
    max_rate: float = 0.5

    def resolved(self) -> "CollisionAvoidanceGains":
        """A copy with the NaN self thresholds replaced by the environment ones."""
        def pick(v: float, default: float) -> float:
            return default if math.isnan(v) else float(v)
        return dc.replace(self, d_min_self=pick(self.d_min_self, self.d_min),
                          d_max_self=pick(self.d_max_self, self.d_max),
                          d_safe_self=pick(self.d_safe_self, self.d_safe))

    def validate(self, task: str = "collision_avoidance") -> None:
        g = self.resolved()
        for which, lo, hi, safe in (("", g.d_min, g.d_max, g.d_safe),
                                    ("_self", g.d_min_self, g.d_max_self, g.d_safe_self)):
            if not all(math.isfinite(x) for x in (lo, hi, safe)):
                raise TpParameterError(f"task '{task}': d_min{which}, d_max{which}, d_safe{which} "
                                       f"must be finite, got {lo}, {hi}, {safe}")
            if not 0.0 <= safe < lo < hi:
                raise TpParameterError(f"task '{task}': need 0 <= d_safe{which} < d_min{which} < "
                                       f"d_max{which}, got {safe}, {lo}, {hi}")
        for what, v in (("gain", g.gain), ("max_rate", g.max_rate)):
            if not (math.isfinite(v) and v > 0.0):
                raise TpParameterError(
                    f"task '{task}': {what} must be a finite number > 0, got {v}")


def barrier_rate(f: ArrayLike, d_safe: ArrayLike, gain: float, max_rate: float) -> np.ndarray:
    """Eq. 4.72 with a bound: K / (f - d_safe), and ``max_rate`` where that exceeds it or
    f <= d_safe [m/s]; continuous in f (the cap starts at f = d_safe + K / max_rate)."""
    margin = np.asarray(f, float) - np.asarray(d_safe, float)
    knee = gain / max_rate
    return np.where(margin > knee, gain / np.maximum(margin, knee), max_rate)


@dc.dataclass
class CollisionRobot:
    """One robot of a CA task.

    name: robot (model-instance) name; rdf: its RobotRdf; X_WB: (4, 4) pose of its base in
    the world; links: the monitored links (rows of the task), default every link but the
    root (which no joint moves); lower, upper: (nq,) joint limits for the self-collision map.
    """

    name: str
    rdf: Any
    X_WB: np.ndarray = dc.field(default_factory=lambda: np.eye(4))
    links: Sequence[str] = ()
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None

    def __post_init__(self) -> None:
        X = np.asarray(getattr(self.X_WB, "GetAsMatrix4", lambda: self.X_WB)(), float)
        if X.shape != (4, 4) or not np.all(np.isfinite(X)):
            raise TpParameterError(f"robot '{self.name}': X_WB must be a finite 4x4 transform")
        self.X_WB = X
        names = list(self.rdf.link_names)
        self.links = list(self.links) if self.links else names[1:]
        unknown = [n for n in self.links if n not in names]
        if unknown:
            raise TpParameterError(
                f"robot '{self.name}': unknown links {unknown}; RDF links: {names}")
        self.rows = np.array([names.index(n) for n in self.links], dtype=int)


def _to_base(p_W: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Points (P, 3) [m] from the world into a robot's base frame, R^T (p - t) (row form
    (p - t) R); the products by an identity rotation and a zero translation are skipped (they
    are exact, and on a large cloud they cost as much as the culled RDF query itself)."""
    if np.array_equal(R, np.eye(3)):
        return p_W if not np.any(t) else p_W - t
    return (p_W - t) @ R


def _rdf_neighbours(rdf: Any) -> set[tuple[int, int]]:
    """Pairs (a, b) of RDF link indices joined by one joint (through bodies without geometry,
    e.g. panda_link8 between panda_link7 and panda_hand)."""
    tree = rdf.tree
    index = {name: i for i, name in enumerate(rdf.link_names)}
    body = {tree.bodies.index(n): i for n, i in index.items()}
    pairs = set()
    for b, i in body.items():
        p = int(tree.parent[b])
        while p >= 0 and p not in body:
            p = int(tree.parent[p])
        if p >= 0:
            pairs.add((i, body[p]))
            pairs.add((body[p], i))
    return pairs


def chain_distances(rdf: Any) -> np.ndarray:
    """(L, L) int64 number of joints between RDF links along the kinematic tree (BFS over
    the neighbour pairs of :func:`_rdf_neighbours`; int64 max where not connected)."""
    L = len(rdf.link_names)
    adjacent = [[] for _ in range(L)]
    for a, b in _rdf_neighbours(rdf):
        adjacent[a].append(b)
    out = np.full((L, L), np.iinfo(np.int64).max)
    for start in range(L):
        out[start, start] = 0
        frontier = [start]
        while frontier:
            nxt = []
            for a in frontier:
                for b in adjacent[a]:
                    if out[start, b] > out[start, a] + 1:
                        out[start, b] = out[start, a] + 1
                        nxt.append(b)
            frontier = nxt
    return out


_chain_distances = chain_distances  # the former private name


class SelfCollisionMap:
    """Which (robot, link) pairs can collide (the precomputed collision map, Sec. 4.4.5).

    ``allowed[(r, a), (s, b)]`` is True if link a of robot r must watch link b of robot s.
    Within one robot a pair is kept unless the links are fewer than ``chain_gap`` joints
    apart along the kinematic chain (the same link, neighbours, and near neighbours whose
    contact the joint limits already prevent: the "adjacent" pairs an SRDF disables), or
    (over ``samples`` seeded configurations within the joint limits) they are always closer
    than ``always`` [m] (they touch by construction, e.g. the two fingers) or never closer
    than ``never`` [m]. Pairs of different robots are always kept (the query's culling makes
    far pairs cheap).
    """

    def __init__(self, allowed: Mapping[tuple[tuple[int, int], tuple[int, int]], bool]) -> None:
        self.allowed = dict(allowed)

    @classmethod
    def build(cls, robots: Sequence[CollisionRobot], points: Sequence[np.ndarray],
              never: float, always: float, samples: int = 200, seed: int = 0,
              chain_gap: int = 4) -> "SelfCollisionMap":
        """Map for ``robots`` with per-robot self points ``points[r]`` (L_r, S, 3) in link
        frames (see :class:`CollisionAvoidanceTask`)."""
        rng = np.random.default_rng(seed)
        allowed: dict = {}
        for r, robot in enumerate(robots):
            rdf, L = robot.rdf, len(robot.rdf.link_names)
            lo = np.asarray(robot.lower if robot.lower is not None else -np.pi * np.ones(rdf.nq))
            hi = np.asarray(robot.upper if robot.upper is not None else np.pi * np.ones(rdf.nq))
            qs = rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi), (samples, rdf.nq))
            dmin = np.full((L, L), np.inf)
            dmax = np.zeros((L, L))
            for q in qs:
                X = rdf.link_poses(q)  # (L, 4, 4)
                for b in range(L):
                    p = points[r][b] @ X[b, :3, :3].T + X[b, :3, 3]
                    m = rdf.link_minima(q, p, cutoff=never)
                    d = np.asarray(m.distance, float)
                    dmin[:, b] = np.minimum(dmin[:, b], d)
                    dmax[:, b] = np.maximum(dmax[:, b], np.where(np.isfinite(d), d, np.inf))
            chain = chain_distances(rdf)
            for a in range(L):
                for b in range(L):
                    ok = (chain[a, b] >= chain_gap and dmin[a, b] < never and dmin[b, a] < never
                          and not (dmax[a, b] < always and dmax[b, a] < always))
                    allowed[(r, a), (r, b)] = ok
            for s, other in enumerate(robots):
                if s != r:
                    for a in range(L):
                        for b in range(len(other.rdf.link_names)):
                            allowed[(r, a), (s, b)] = True
        return cls(allowed)

    def pairs(self, robot: int) -> list[tuple[int, tuple[int, int]]]:
        """[(link a, (robot s, link b))] that robot ``robot``'s links watch."""
        return [(mine[1], other) for (mine, other), ok in self.allowed.items()
                if ok and mine[0] == robot]


class CollisionModel:
    """What the CA rows are made of (Eq. 4.68-4.72), fixed at construction: the robots and
    their RDFs, the gains, the self cloud's link-frame points and the self-collision map.

    :meth:`analyse` is the per-link query of one control instant, a pure function of the
    robots' configurations and the environment cloud. It returns a dict of per-row arrays
    (m rows, ``row_labels`` order "robot::link"): ``distance`` (m,) [m] the critical
    distance f(p̄) (the smaller-margin set among the active ones; inf: no point within
    d_max), ``env_distance`` / ``self_distance`` (m,) [m], ``source`` ("env" / "self" / ""),
    ``p_robot_W`` (m, 3) [m] the link's point on its zero level set (Eq. 3.69),
    ``p_obstacle_W`` (m, 3) [m] the critical obstacle point p̄ (Eq. 4.68), ``normal_W``
    (m, 3) ∇f at p̄ (pointing away from the link), ``activation`` (m,) Eq. 4.71, ``rate``
    (m,) [m/s] the barrier reference Eq. 4.72, and ``jacobian_q``: per robot (m_r, n_r)
    rows ∂f/∂q_r (Eq. 4.69-4.70).

    Args: as :class:`CollisionAvoidanceTask` (``name`` only names errors).
    """

    def __init__(self, name: str, robots: Sequence[CollisionRobot],
                 gains: CollisionAvoidanceGains | None = None, environment: bool = True,
                 self_collision: bool = True, self_points: int = 48,
                 self_map: SelfCollisionMap | None = None, seed: int = 0,
                 chain_gap: int = 4) -> None:
        if not robots:
            raise TpParameterError(f"task '{name}': give at least one robot")
        self.name = name
        self.robots = list(robots)
        self.gains = (gains or CollisionAvoidanceGains()).resolved()
        self.gains.validate(name)
        self.environment, self.self_collision = bool(environment), bool(self_collision)
        if not (self.environment or self.self_collision):
            raise TpParameterError(f"task '{name}': enable environment and/or self_collision")
        self.row_labels = [f"{r.name}::{link}" for r in self.robots for link in r.links]
        self.self_map: SelfCollisionMap | None = None
        # self cloud: S points per link in the link frame, (L_r, S, 3) per robot
        rng = np.random.default_rng(seed)
        self.local_points: list[np.ndarray] = []
        self._masks: list[np.ndarray] = []
        if self.self_collision:
            import trimesh

            for robot in self.robots:
                pts = []
                for link in robot.rdf.link_names:
                    mesh = robot.rdf.link_mesh(link)
                    p, _ = trimesh.sample.sample_surface(mesh, self_points,
                                                         seed=int(rng.integers(2**31)))
                    pts.append(np.asarray(p, float))
                self.local_points.append(np.stack(pts))
            g = self.gains
            self.self_map = self_map or SelfCollisionMap.build(
                self.robots, self.local_points, never=g.d_max_self, always=g.d_min_self,
                seed=seed, chain_gap=chain_gap)
            self._masks = self._build_masks()

    @property
    def dim(self) -> int:
        """m: number of rows (monitored links of all robots)."""
        return len(self.row_labels)

    @property
    def max_clearance(self) -> float:
        """The clearance reported for a row without a point within reach: max(d_max,
        d_max_self) [m] (the CA task's error is min(distance, this))."""
        return max(self.gains.d_max, self.gains.d_max_self)

    def _build_masks(self) -> list[np.ndarray]:
        """Per robot r: (L_r, S_total) mask of the stacked self cloud's points."""
        counts = [p.shape[0] * p.shape[1] for p in self.local_points]
        offsets = np.concatenate([[0], np.cumsum(counts)])
        masks = []
        for r, robot in enumerate(self.robots):
            L = len(robot.rdf.link_names)
            mask = np.zeros((L, int(offsets[-1])), dtype=bool)
            for a, (s, b) in self.self_map.pairs(r):
                S = self.local_points[s].shape[1]
                start = int(offsets[s]) + b * S
                mask[a, start:start + S] = True
            masks.append(mask)
        return masks

    def self_cloud_W(self, q_by_robot: Sequence[np.ndarray]) -> np.ndarray:
        """The stacked self cloud (S_total, 3) [m] in the world for each robot's q."""
        parts = []
        for robot, local, q in zip(self.robots, self.local_points, q_by_robot, strict=True):
            X = robot.X_WB @ robot.rdf.link_poses(q)  # (L, 4, 4) world
            parts.append((np.einsum("lij,lsj->lsi", X[:, :3, :3], local)
                          + X[:, None, :3, 3]).reshape(-1, 3))
        return np.concatenate(parts) if parts else np.zeros((0, 3))

    def analyse(self, q_by_robot: Sequence[np.ndarray], env_W: ArrayLike | None = None
                ) -> dict[str, Any]:
        """The per-link minima of every monitored row for the robots' configurations
        ``q_by_robot`` [rad] and the environment cloud ``env_W`` (P, 3) [m] (None or empty:
        no environment obstacle); see the class docstring for the keys. Pure: no state."""
        g = self.gains
        env = np.zeros((0, 3)) if env_W is None else np.asarray(env_W, float).reshape(-1, 3)
        self_W = self.self_cloud_W(q_by_robot) if self.self_collision else None
        m = self.dim
        out = {k: np.full(m, np.inf) for k in ("distance", "env_distance", "self_distance")}
        out.update(p_robot_W=np.zeros((m, 3)), p_obstacle_W=np.zeros((m, 3)),
                   normal_W=np.zeros((m, 3)), activation=np.zeros(m), rate=np.zeros(m),
                   source=[""] * m, jacobian_q=[])
        row = 0
        for r, (robot, q) in enumerate(zip(self.robots, q_by_robot, strict=True)):
            R, t = robot.X_WB[:3, :3], robot.X_WB[:3, 3]
            k = robot.rows
            n = len(k)
            sets = []
            if self.environment and env.shape[0]:
                me = robot.rdf.link_minima(q, _to_base(env, R, t), cutoff=g.d_max)
                sets.append(("env", me, g.d_min, g.d_max, g.d_safe))
            if self_W is not None:
                ms = robot.rdf.link_minima(q, _to_base(self_W, R, t), cutoff=g.d_max_self,
                                           point_mask=self._masks[r])
                sets.append(("self", ms, g.d_min_self, g.d_max_self, g.d_safe_self))
            best_a = np.zeros(n)
            best_margin = np.full(n, np.inf)
            J = np.zeros((n, robot.rdf.nq))
            for label, res, lo, hi, safe in sets:
                d = np.asarray(res.distance, float)[k]
                out[f"{label}_distance"][row:row + n] = d
                a = np.where(np.isfinite(d), sigmoid(np.minimum(d, hi), lo, hi), 0.0)
                margin = d - safe
                take = (a > best_a) | ((a == best_a) & (margin < best_margin))
                take &= np.isfinite(d)
                if not take.any():
                    continue
                sl = np.arange(row, row + n)[take]
                best_a[take], best_margin[take] = a[take], margin[take]
                out["distance"][sl] = d[take]
                out["activation"][sl] = a[take]
                out["rate"][sl] = barrier_rate(d[take], safe, g.gain, g.max_rate)
                out["p_robot_W"][sl] = np.asarray(res.p_robot_W)[k[take]] @ R.T + t
                p_obs = (env if label == "env" else self_W)[np.asarray(res.index)[k[take]]]
                out["p_obstacle_W"][sl] = p_obs
                out["normal_W"][sl] = np.asarray(res.gradient_p)[k[take]] @ R.T
                J[take] = np.asarray(res.jacobian_q)[k[take]]
                for i in sl:
                    out["source"][i] = label
            out["jacobian_q"].append(J)
            row += n
        return out

