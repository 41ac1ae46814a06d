"""Inverse reachability for base placement, answered from a stored map (thesis Sec. 3.4.5
"Usage": base placement is the maps' offline use).

Given task poses T_W_task (K,4,4) in the world and candidate base poses (positions on a grid
[m], yaws [rad] about the world z), each task pose is expressed in the candidate's base frame
(T_B_task = T_W_B^-1 T_W_task), mapped to its voxel (position) and nearest sampled
orientation p (``query.nearest_pose_index``), and looked up in the map: the pose counts as
reached when the stored solutions of that voxel include one for pose p (collision-free, if
the evaluation has a collision check, Eq. 3.94). Its manipulability is the best stored m of
those solutions (Eq. 3.91). Score of a base = fraction of task poses reached + mean
manipulability of the reached ones (0 if none): reach dominates, manipulability breaks ties.

With a collision evaluation, a voxel it does not cover (a partial collision build) counts
as not reached: ask for ``evaluation="kinematic"`` to ignore collisions there.

The answer is exact for task poses on the map's samples (voxel centre, sampled orientation);
otherwise it is the map's approximation, and ``position_error`` / ``angle_error`` say how far
the nearest sample was.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .db import KINEMATIC, MapRecord, Store
from .query import nearest_pose_index, voxel_of
from .spec import CapmapInputError

__all__ = ["BaseCandidate", "base_placement", "base_grid", "base_transform"]


@dataclass(frozen=True)
class BaseCandidate:
    """One scored base pose: ``position`` (3,) [m], ``yaw`` [rad], ``score`` (reach fraction +
    mean manipulability), ``reach_fraction``, ``mean_manipulability``, per task pose
    ``reached`` (K,) and ``manipulability`` (K,) (NaN where not reached), the nearest
    samples' ``position_error`` (K,) [m] and ``angle_error`` (K,) [rad]."""

    position: np.ndarray
    yaw: float
    score: float
    reach_fraction: float
    mean_manipulability: float
    reached: np.ndarray
    manipulability: np.ndarray
    position_error: np.ndarray
    angle_error: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"position": [float(x) for x in self.position], "yaw": float(self.yaw),
                "score": float(self.score), "reach_fraction": float(self.reach_fraction),
                "mean_manipulability": float(self.mean_manipulability),
                "reached": [bool(x) for x in self.reached],
                "manipulability": [None if np.isnan(x) else float(x)
                                   for x in self.manipulability],
                "max_position_error": float(np.max(self.position_error, initial=0.0)),
                "max_angle_error": float(np.max(self.angle_error, initial=0.0))}


def base_transform(position: np.ndarray, yaw: float) -> np.ndarray:
    """T_W_B (4,4): the base at ``position`` [m] turned by ``yaw`` [rad] about world z."""
    c, s = np.cos(yaw), np.sin(yaw)
    t = np.eye(4)
    t[:2, :2] = [[c, -s], [s, c]]
    t[:3, 3] = position
    return t


def base_grid(lower: np.ndarray, upper: np.ndarray, step: float) -> np.ndarray:
    """(G,3) base positions on a grid from ``lower`` to ``upper`` (3,) [m], ``step`` [m]
    (an axis with lower == upper has one value)."""
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    if step <= 0 or lo.shape != (3,) or hi.shape != (3,) or not (lo <= hi).all():
        raise CapmapInputError(f"a base grid is lower <= upper (3,) [m] and step > 0 [m], got "
                               f"{lo}, {hi}, {step}")
    axes = [np.arange(a, b + 0.5 * step, step) if b > a else np.array([a])
            for a, b in zip(lo, hi, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


class _VoxelCache:
    """Per voxel: pose index -> best (collision-free) manipulability, loaded once."""

    def __init__(self, store: Store, m: MapRecord, evaluation: str | None) -> None:
        self.store, self.m, self.evaluation = store, m, evaluation
        self.cache: dict[int, dict[int, float] | None] = {}

    def best(self, vid: int, pose: int) -> float | None:
        if vid not in self.cache:
            d = self.store.voxel_detail(self.m, vid, self.evaluation)
            if d is None:
                self.cache[vid] = None
            else:
                ok = np.ones(len(d["pose"]), bool)
                if d["collision_free"] is not None:
                    ok &= d["collision_free"]
                elif self.evaluation not in (None, KINEMATIC):
                    ok[:] = False  # the collision evaluation does not cover this voxel
                manip = d["manip"] if d["manip"] is not None else np.zeros(len(d["pose"]))
                table: dict[int, float] = {}
                for p, mv in zip(d["pose"][ok], manip[ok], strict=True):
                    table[int(p)] = max(table.get(int(p), -np.inf), float(mv))
                self.cache[vid] = table
        table = self.cache[vid]
        return None if table is None else table.get(int(pose))


def base_placement(store: Store, m: MapRecord, task_poses: np.ndarray,
                   positions: np.ndarray, yaws: np.ndarray | None = None,
                   evaluation: str | None = None, top: int = 5) -> list[BaseCandidate]:
    """Score every candidate base (positions (G,3) [m] x yaws (Y,) [rad], default yaw 0) for
    the task poses (K,4,4) in the world; the ``top`` best, best first (ties: grid order)."""
    tasks = np.asarray(task_poses, dtype=float)
    if tasks.ndim != 3 or tasks.shape[1:] != (4, 4) or not np.isfinite(tasks).all():
        raise CapmapInputError(f"task poses are (K,4,4) finite transforms, got {tasks.shape}")
    pos = np.atleast_2d(np.asarray(positions, dtype=float))
    yaw_list = np.zeros(1) if yaws is None else np.atleast_1d(np.asarray(yaws, dtype=float))
    name = evaluation or store.default_evaluation(m)
    cache = _VoxelCache(store, m, name)
    from .poses import voxel_center_of

    out: list[tuple[float, int, BaseCandidate]] = []
    for g, (b, yaw) in enumerate((b, y) for b in pos for y in yaw_list):
        t_bt = np.linalg.inv(base_transform(b, yaw))[None] @ tasks
        vids = voxel_of(m.spec, t_bt[:, :3, 3])
        pidx, ang = nearest_pose_index(m.spec, t_bt[:, :3, :3])
        reached = np.zeros(len(tasks), bool)
        manip = np.full(len(tasks), np.nan)
        perr = np.full(len(tasks), np.inf)
        for k, (vid, p) in enumerate(zip(vids, pidx, strict=True)):
            if vid < 0:
                continue
            perr[k] = float(np.linalg.norm(voxel_center_of(m.spec, np.array([vid]))[0]
                                           - t_bt[k, :3, 3]))
            best = cache.best(int(vid), int(p))
            if best is not None:
                reached[k], manip[k] = True, best
        frac = float(reached.mean())
        mm = float(np.nanmean(manip)) if reached.any() else 0.0
        cand = BaseCandidate(b.copy(), float(yaw), frac + mm, frac, mm, reached, manip, perr,
                             ang)
        out.append((-cand.score, g, cand))
    out.sort(key=lambda t: (t[0], t[1]))
    return [c for _, _, c in out[:max(1, int(top))]]
