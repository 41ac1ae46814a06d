"""Building a capability map into its database (thesis Sec. 3.4.2-3.4.4), resumable.

The voxels 0..N-1 are cut into batches of ``batch_voxels`` consecutive ids (fixed per map
when it is first created, so a resumed build cuts the same batches). Each batch is evaluated
(``evaluate.evaluate_voxels``: IK of all P poses, D_k, B_k, M_k, C_k) serially or on Ray
(``distributed``), then written in ONE transaction together with its ``batch_done`` journal
row. A build killed at any moment (SIGKILL included) therefore leaves whole batches only; the
next build skips the voxels whose rows exist and writes the rest: no duplicate, no missing
row (and a build of a subset of the voxels can be completed later).
Two builds of the same map at once: the second refuses (``CapmapBusy``) or, with
``wait=True``, waits for the first (``Store.build_lock``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import text
from sqlalchemy.engine import Connection
from sqlalchemy.exc import DBAPIError, OperationalError

from .db import KINEMATIC, MapRecord, Store, metadata, open_store
from .spec import CapmapInputError, MapSpec

__all__ = ["SCENES", "BuildReport", "build_map", "collision_evaluation_name",
           "default_batch_voxels", "make_collision", "plan_batches", "storage_figures"]

POSES_PER_BATCH = 65536  # default batch: ~6.5e4 poses (~1e5 solutions, ~3 MB of rows)


def default_batch_voxels(spec: MapSpec) -> int:
    """Voxels per batch so that a batch holds ~POSES_PER_BATCH poses (8..4096 voxels): the
    IK kernels' per-call overhead (~0.07 s per call on this loaded 2-core machine, measured)
    amortises, one transaction stays a few MB, and a killed build loses < 1 batch."""
    return int(np.clip(POSES_PER_BATCH // spec.poses_per_voxel, 8, 4096))


@dataclass
class BuildReport:
    """What one ``build_map`` call did."""

    map_id: int
    fingerprint: str
    evaluation: str
    batches_total: int
    batches_written: int
    batches_skipped: int
    voxels: int = 0  # voxels written by this call
    solutions: int = 0  # IK solutions written by this call
    seconds: float = 0.0
    mode: str = "serial"
    extra: dict[str, Any] = field(default_factory=dict)


def plan_batches(n_voxels: int, batch_voxels: int,
                 voxel_ids: np.ndarray | None = None) -> list[np.ndarray]:
    """Batch b = the voxel ids in [b * batch_voxels, (b+1) * batch_voxels) (restricted to
    ``voxel_ids`` if given; empty batches dropped but numbered as in the full plan)."""
    if batch_voxels <= 0:
        raise CapmapInputError(f"batch_voxels must be a positive integer, got {batch_voxels}")
    n_batches = -(-n_voxels // batch_voxels)
    allowed = None if voxel_ids is None else np.unique(np.asarray(voxel_ids, dtype=np.int64))
    out = []
    for b in range(n_batches):
        ids = np.arange(b * batch_voxels, min((b + 1) * batch_voxels, n_voxels), dtype=np.int64)
        if allowed is not None:
            ids = ids[np.isin(ids, allowed)]
        out.append(ids)
    return out


def collision_evaluation_name(scene: str | None) -> str:
    """The ``evaluation`` row of a build: ``kinematic`` or ``collision:<scene>``."""
    return KINEMATIC if scene is None else f"collision:{scene}"


SCENES = ("self", "wall")  # built-in collision scenes (besides point / mesh files)


def make_collision(spec: MapSpec, scene: str | None) -> Any:
    """The ``indices.CollisionEnv`` of ``scene`` (None: no collision check, kinematic map).

    ``self``: self-collision only. ``wall``: self-collision plus a wall of points in the
    plane x = 0.45 m (y in [-0.6, 0.6], z in [0, 1] m, 2.5 cm spacing). A path: ``.npy`` /
    ``.csv`` / ``.txt`` (M,3) points [m] in the robot base frame, or a mesh (``.obj``,
    ``.stl``, ``.ply``) sampled to 4000 surface points (seeded: the same points every time).
    Epsilon: ``indices.DEFAULT_EPSILON``.
    """
    if scene is None:
        return None
    from .indices import CollisionEnv

    if scene == "self":
        return CollisionEnv()
    if scene == "wall":
        y, z = np.meshgrid(np.arange(-0.6, 0.6001, 0.025), np.arange(0.0, 1.0001, 0.025))
        return CollisionEnv(points=np.stack([np.full(y.size, 0.45), y.ravel(), z.ravel()], 1))
    path = Path(scene)
    if not path.is_file():
        raise CapmapInputError(f"unknown collision scene {scene!r}: give one of "
                               f"{', '.join(SCENES)} or a points (.npy/.csv/.txt) or mesh "
                               "(.obj/.stl/.ply) file")
    try:
        if path.suffix in (".npy",):
            pts = np.load(path)
        elif path.suffix in (".csv", ".txt"):
            pts = np.loadtxt(path, delimiter="," if path.suffix == ".csv" else None)
        else:
            import trimesh

            mesh = trimesh.load(path, force="mesh")
            pts, _ = trimesh.sample.sample_surface(mesh, 4000, seed=0)
        pts = np.asarray(pts, dtype=float).reshape(-1, 3)
    except (OSError, ValueError) as exc:
        raise CapmapInputError(f"collision scene {scene}: cannot read points ({exc})") from None
    return CollisionEnv(points=pts)


def _check_voxel_ids(spec: MapSpec, voxel_ids: np.ndarray | None) -> None:
    if voxel_ids is None:
        return
    v = np.asarray(voxel_ids)
    if v.size and (v.min() < 0 or v.max() >= spec.n_voxels):
        raise CapmapInputError(f"voxel ids must lie in [0, {spec.n_voxels}), got "
                               f"[{v.min()}, {v.max()}]")


def build_map(db: str | Path | Store, spec: MapSpec, *, collision: str | None = None,
              batch_voxels: int | None = None, workers: int | None = None,
              ray_address: str | None = None, wait: bool = False, progress: bool = True,
              voxel_ids: np.ndarray | None = None, allow_other_maps: bool = False,
              on_batch: Callable[[int], None] | None = None) -> BuildReport:
    """Build (or resume) the map of ``spec`` in database ``db`` (path / URL / Store).

    Args:
      collision: None (kinematic map: D, B, M) or a collision scene (adds C, Eq. 3.93-3.94).
      batch_voxels: voxels per batch / transaction (fixed at the map's creation; a resumed
        build uses the stored value).
      workers, ray_address: scale-out (``distributed.evaluate_batches``); serial if neither.
      wait: wait for another build of the same map instead of refusing (CapmapBusy).
      voxel_ids: build only these voxels (tests, quick figures); default all N = r^3.
      on_batch: called with the batch number after each committed batch.
    Returns:
      A BuildReport. Raises CapmapInputError (nothing written) for an unreachable database,
      one built for another robot / discretisation, or a busy map.
    """
    from .distributed import evaluate_batches, mode_name

    t0 = time.perf_counter()
    _check_voxel_ids(spec, voxel_ids)
    if workers is not None and ray_address is not None:
        raise CapmapInputError("give either --ray ADDRESS or --workers N, not both")
    if workers is not None and workers <= 0:
        raise CapmapInputError(f"--workers must be a positive integer, got {workers}")
    if workers is not None or ray_address is not None:
        from .distributed import check_address, import_ray

        import_ray()  # Ray missing / a dead cluster fail before anything is written
        if ray_address is not None:
            check_address(ray_address)
    env = make_collision(spec, collision)  # a bad scene fails before anything is written
    store = db if isinstance(db, Store) else open_store(db, create=True)
    m = store.ensure_map(spec, batch_voxels or default_batch_voxels(spec), dof=spec.kinematics.n,
                         allow_other_maps=allow_other_maps)
    name = collision_evaluation_name(collision)
    with store.build_lock(m, wait=wait):
        eid = store.ensure_evaluation(m, name, {"collision": collision,
                                                "env": None if env is None else env.key()})
        batches = plan_batches(m.n_voxels, m.batch_voxels, voxel_ids)
        done, geometry = store.built_voxels(m, eid)
        todo = []
        for b, ids in enumerate(batches):
            rest = np.array([v for v in ids if int(v) not in done], dtype=np.int64)
            if rest.size:
                todo.append((b, rest))
        n_batches = sum(1 for x in batches if x.size)
        report = BuildReport(m.id, m.fingerprint, name, n_batches, 0, n_batches - len(todo),
                             mode=mode_name(workers, ray_address))
        bar = _progress(len(todo), progress, f"capmap {spec.robot} r={spec.resolution}")
        # Ray workers rebuild the scene: hand them a file scene by its absolute path
        scene = str(Path(collision).resolve()) if collision not in (None, *SCENES) else collision
        for b, vb, seconds in evaluate_batches(spec, todo, scene, env, workers=workers,
                                               ray_address=ray_address):
            store.write_batch(m, eid, b, vb, have_geometry=geometry, seconds=seconds)
            report.batches_written += 1
            report.voxels += len(vb.voxel_ids)
            report.solutions += len(vb.sol_voxel)
            if bar is not None:
                bar.update(1)
            if on_batch is not None:
                on_batch(b)
        if bar is not None:
            bar.close()
    report.seconds = time.perf_counter() - t0
    return report


def _progress(total: int, enabled: bool, desc: str) -> Any:
    if not enabled or total <= 1:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="batch", mininterval=0.5)


def iter_map(store: Store, m: MapRecord) -> Iterator[dict[str, Any]]:
    """Every built voxel's detail (``Store.voxel_detail``), by voxel id."""
    for vid in store.voxel_indices(m)["voxel_ids"]:
        detail = store.voxel_detail(m, int(vid))
        if detail is not None:
            yield detail


def storage_figures(spec: MapSpec, voxels: int = 256) -> dict[str, float]:
    """Bytes per pose and per solution of a quick SQLite build of ``voxels`` voxels of
    ``spec`` drawn uniformly over the grid (seeded), and that build's time with the writes.

    Returns ``sqlite_bytes_per_pose`` (file size / poses stored: all tables, indices and page
    slack included), ``sqlite_bytes_per_solution`` (bytes of the joint_values + index_map
    tables and their indices / solutions; SQLite's dbstat), ``build_seconds_with_writes``,
    ``voxels``, ``poses``, ``solutions``, ``poses_per_second`` (the quick build's, writes
    included).
    """
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "figures.sqlite"
        t0 = time.perf_counter()
        ids = _sample_voxels(spec, voxels)
        # batches of the grid's consecutive ids holding ~64 of the sampled voxels each
        per_batch = int(np.ceil(spec.n_voxels * min(64, len(ids)) / max(len(ids), 1)))
        report = build_map(path, spec, batch_voxels=per_batch, progress=False, voxel_ids=ids)
        seconds = time.perf_counter() - t0
        store = open_store(path)
        with store.engine.connect() as conn:
            conn.execute(text("PRAGMA wal_checkpoint(TRUNCATE)"))
            size = path.stat().st_size
            per_table = _sqlite_table_bytes(conn)
        store.engine.dispose()
    poses = report.voxels * spec.directions * spec.rolls
    sol_bytes = per_table.get("joint_values", 0) + per_table.get("index_map", 0)
    return {"sqlite_bytes_per_pose": size / max(poses, 1),
            "sqlite_bytes_per_solution": sol_bytes / max(report.solutions, 1),
            "build_seconds_with_writes": seconds, "voxels": report.voxels, "poses": poses,
            "solutions": report.solutions, "poses_per_second": poses / max(seconds, 1e-9)}


def _sample_voxels(spec: MapSpec, n: int) -> np.ndarray:
    """``n`` voxel ids drawn uniformly without replacement (seeded: the same every time), so
    the figures carry the map's own mix of reachable and unreachable voxels."""
    n = min(int(n), spec.n_voxels)
    return np.sort(np.random.default_rng(0).choice(spec.n_voxels, size=n, replace=False))


def _sqlite_table_bytes(conn: Connection) -> dict[str, int]:
    """Bytes per table and index (SQLite's dbstat virtual table when compiled in; else {})."""
    try:
        rows = conn.execute(text("SELECT name, SUM(pgsize) FROM dbstat GROUP BY name")).all()
    except (OperationalError, DBAPIError):
        return {}
    out: dict[str, int] = {}
    for name, size in rows:
        base = name
        for t in metadata.sorted_tables:
            if name == t.name or name.startswith(f"sqlite_autoindex_{t.name}_"):
                base = t.name
        out[base] = out.get(base, 0) + int(size)
    return out
