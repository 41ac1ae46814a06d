"""Spurious depth returns near the robot (the specular artefacts of thesis Sec. 4.5).

Lighting changes and reflections on a moving robot make a depth camera report clusters of
points "often projected near or even onto the robot surface". :class:`ReflectionModel` makes
such clusters, seeded and reproducible per camera frame, so that the iso-surface filter of
the camera pipeline has real work to do (and the tests can check it does it).

Shapes: points (S, 3) [m] in the world frame. No ``from __future__ import annotations``:
ReflectionParams is a scenario section loaded by Drake's ``yaml_load_typed``.
"""

import dataclasses as dc
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["ReflectionModel", "ReflectionParams"]


@dc.dataclass
class ReflectionParams:
    """clusters: mean number of clusters per frame (Poisson); points: points per cluster;
    radius: cluster radius on the surface [m]; max_offset: largest distance from the surface
    along its normal [m] (both sides); links: links that reflect ("robot::link"; empty: all);
    seed: base seed (frame k uses seed + k)."""

    clusters: float = 2.0
    points: int = 40
    radius: float = 0.03
    max_offset: float = 0.008
    links: list[str] = dc.field(default_factory=list)
    seed: int = 0

    def validate(self) -> None:
        if not (self.clusters >= 0 and self.points >= 0 and self.radius >= 0
                and self.max_offset >= 0):
            raise ValueError(f"ReflectionParams: counts and lengths must be >= 0, got {self}")


class ReflectionModel:
    """Seeded spurious clusters on the surfaces of robots' links.

    ``robots``: objects with ``name``, ``rdf`` (RobotRdf) and ``X_WB`` (4, 4). Each link's
    mesh is sampled once (surface points and normals, link frame); a frame's clusters pick a
    link and a seed point, take the surface samples within ``radius`` of it and push each
    along its normal by a uniform offset in [-max_offset, max_offset].
    """

    def __init__(self, robots: Sequence[Any], params: ReflectionParams | None = None,
                 samples_per_link: int = 600) -> None:
        import trimesh

        self.params = params or ReflectionParams()
        self.params.validate()
        self.robots = list(robots)
        rng = np.random.default_rng(self.params.seed)
        self._links: list[tuple[int, int, np.ndarray, np.ndarray]] = []
        wanted = set(self.params.links)
        for r, robot in enumerate(self.robots):
            for li, link in enumerate(robot.rdf.link_names):
                if wanted and f"{robot.name}::{link}" not in wanted:
                    continue
                mesh = robot.rdf.link_mesh(link)
                p, face = trimesh.sample.sample_surface(mesh, samples_per_link,
                                                        seed=int(rng.integers(2**31)))
                self._links.append((r, li, np.asarray(p, float),
                                    np.asarray(mesh.face_normals[face], float)))
        known = {f"{rb.name}::{n}" for rb in self.robots for n in rb.rdf.link_names}
        unknown = sorted(wanted - known)
        if unknown:
            raise ValueError(f"ReflectionParams.links: unknown links {unknown}")

    def sample(self, qs: Sequence[np.ndarray], frame: int) -> np.ndarray:
        """Spurious points (S, 3) [m] of camera frame ``frame`` for the robots at ``qs``."""
        prm = self.params
        rng = np.random.default_rng([prm.seed, int(frame)])
        count = rng.poisson(prm.clusters) if self._links else 0
        out = []
        poses = [np.asarray(rb.X_WB) @ rb.rdf.link_poses(q)
                 for rb, q in zip(self.robots, qs, strict=True)]
        for _ in range(count):
            r, li, p, n = self._links[int(rng.integers(len(self._links)))]
            centre = p[int(rng.integers(len(p)))]
            near = np.flatnonzero(np.linalg.norm(p - centre, axis=1) <= prm.radius)
            pick = rng.choice(near, size=min(prm.points, near.size), replace=False)
            offset = rng.uniform(-prm.max_offset, prm.max_offset, pick.size)
            local = p[pick] + offset[:, None] * n[pick]
            X = poses[r][li]
            out.append(local @ X[:3, :3].T + X[:3, 3])
        return np.concatenate(out) if out else np.zeros((0, 3))
