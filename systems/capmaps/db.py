"""The capability maps' relational store (thesis Sec. 3.4.4, Fig. 3.26), through SQLAlchemy 2.x.

Schema: Fig. 3.26's separation of *geometry* (Robot / Voxel / Point) from *evaluation*
(IndexMap / JointValues), refined for the row count. A UR5 map of r = 30, N_p = 28, N_R = 40
holds 27 000 voxels x 1 120 poses = 3e7 poses and ~1e8 IK solutions: one row per pose or per
solution would cost ~40-60 B of row overhead each (gigabytes, hours of inserts). So:

* ``robot``: one row per manipulator (name, degrees of freedom, kinematic key).
* ``capmap``: one row per discretisation, keyed by ``MapSpec.fingerprint()``; a database holds
  the maps it was built for and refuses another robot / discretisation with a clear message.
* ``voxel`` (Voxel + Point): centre [m], D_k [%] (Eq. 3.87), B_k (Eq. 3.88) and the Points' binary
  reachability flags as one packed bit set (1 bit per pose, ``np.packbits`` of the (P,) mask in
  the order of ``voxel_poses``). The poses themselves are *not stored*: ``voxel_poses(spec, ids)``
  recomputes them exactly from the spec (Fibonacci directions x rolls at the centre, Eq. 3.83).
* ``joint_values``: per voxel, every admissible IK solution (Eq. 3.85-3.86): pose index
  (uint16), branch (uint16: the Panda's 4 x q7 grid) and q (float32, rad; 4 n bytes) as
  column-wise blobs. float32 keeps q to ~1e-7 rad (FK error ~1e-7 m on a 1 m arm), plenty
  for drill-down and re-evaluation.
* ``evaluation`` + ``index_map``: the metrics of one environment (``kinematic``: no collision;
  ``collision:<scene>``: with the RDF collision check, Eq. 3.93-3.94): per voxel M_k (Eq. 3.92),
  C_k (Eq. 3.94) and per solution m (float32, Eq. 3.91) and the collision-free flag (1 bit). A
  new metric or environment adds an ``evaluation`` and its ``index_map`` rows only; voxel and
  joint values stay untouched.
* ``batch_done``: the build's journal; a batch's rows and its journal row are one transaction,
  so a build killed at any moment leaves whole batches only, and the next build skips the
  voxels whose rows exist: no duplicate and no missing row.

Bytes per pose: 1 bit for the flag plus the voxel row's share; per solution 4 + 4 n bytes of
joint values + 4 B + 1 bit of index map, plus B-tree/page overhead (``storage_figures`` measures
both on a real SQLite file).

SQLite is the default (a path or ``sqlite:///path``: one file, WAL journal); PostgreSQL by URL
(``postgresql://`` or ``postgresql+psycopg://``: the psycopg 3 driver).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import (
    Boolean,
    Column,
    Double,
    ForeignKey,
    ForeignKeyConstraint,
    Integer,
    LargeBinary,
    MetaData,
    String,
    Table,
    Text,
    UniqueConstraint,
    create_engine,
    event,
    func,
    insert,
    select,
    text,
)
from sqlalchemy.engine import Connection, Engine
from sqlalchemy.exc import (
    ArgumentError,
    DBAPIError,
    IntegrityError,
    NoSuchModuleError,
    OperationalError,
)

from .spec import CapmapInputError, MapSpec

__all__ = ["SCHEMA_VERSION", "CapmapBusy", "MapRecord", "Store", "normalize_url",
           "open_store", "storage_figures"]

SCHEMA_VERSION = 1
KINEMATIC = "kinematic"  # the evaluation without environment (collision None)

metadata = MetaData()
robot_t = Table(
    "robot", metadata,
    Column("id", Integer, primary_key=True),
    Column("name", String(64), nullable=False, unique=True),
    Column("dof", Integer, nullable=False),
    Column("params", Text, nullable=False))
capmap_t = Table(
    "capmap", metadata,
    Column("id", Integer, primary_key=True),
    Column("fingerprint", String(128), nullable=False, unique=True),
    Column("robot_id", ForeignKey("robot.id"), nullable=False),
    Column("spec", Text, nullable=False),
    Column("n_voxels", Integer, nullable=False),
    Column("n_poses", Integer, nullable=False),
    Column("batch_voxels", Integer, nullable=False),
    Column("schema_version", Integer, nullable=False))
voxel_t = Table(
    "voxel", metadata,
    Column("map_id", ForeignKey("capmap.id"), primary_key=True),
    Column("voxel_id", Integer, primary_key=True, autoincrement=False),
    Column("x", Double, nullable=False), Column("y", Double, nullable=False),
    Column("z", Double, nullable=False),
    Column("n_reach", Integer, nullable=False),
    Column("D", Double, nullable=False),
    Column("B", Boolean, nullable=False),
    Column("reach", LargeBinary, nullable=False))
joint_values_t = Table(
    "joint_values", metadata,
    Column("map_id", Integer, primary_key=True),
    Column("voxel_id", Integer, primary_key=True, autoincrement=False),
    Column("n_solutions", Integer, nullable=False),
    Column("pose", LargeBinary, nullable=False),
    Column("branch", LargeBinary, nullable=False),
    Column("q", LargeBinary, nullable=False),
    ForeignKeyConstraint(["map_id", "voxel_id"], ["voxel.map_id", "voxel.voxel_id"]))
evaluation_t = Table(
    "evaluation", metadata,
    Column("id", Integer, primary_key=True),
    Column("map_id", ForeignKey("capmap.id"), nullable=False),
    Column("name", String(200), nullable=False),
    Column("params", Text, nullable=False),
    UniqueConstraint("map_id", "name"))
index_map_t = Table(
    "index_map", metadata,
    Column("eval_id", ForeignKey("evaluation.id"), primary_key=True),
    Column("voxel_id", Integer, primary_key=True, autoincrement=False),
    Column("map_id", Integer, nullable=False),
    Column("M", Double), Column("C", Double),
    Column("manip", LargeBinary), Column("collision_free", LargeBinary),
    ForeignKeyConstraint(["map_id", "voxel_id"], ["voxel.map_id", "voxel.voxel_id"]))
batch_done_t = Table(
    "batch_done", metadata,
    Column("eval_id", ForeignKey("evaluation.id"), primary_key=True),
    Column("batch_no", Integer, primary_key=True, autoincrement=False),
    Column("first_voxel", Integer, primary_key=True, autoincrement=False),
    Column("map_id", Integer, nullable=False),
    Column("n_voxels", Integer, nullable=False),
    Column("seconds", Double, nullable=False))


class CapmapBusy(CapmapInputError):
    """Another build of the same map holds the database's build lock."""


def normalize_url(db: str | Path) -> str:
    """A SQLAlchemy URL: a plain path -> ``sqlite:///abs/path``; ``postgresql://`` -> psycopg 3."""
    s = str(db)
    if "://" not in s:
        return "sqlite:///" + str(Path(s).expanduser().resolve())
    if s.startswith("postgresql://") or s.startswith("postgres://"):
        return "postgresql+psycopg://" + s.split("://", 1)[1]
    return s


def _sqlite_path(url: str) -> Path | None:
    if not url.startswith("sqlite"):
        return None
    path = url.split(":///", 1)[1] if ":///" in url else ""
    return None if path in ("", ":memory:") else Path(path)


def _pack(mask: np.ndarray) -> bytes:
    return np.packbits(np.asarray(mask, dtype=bool)).tobytes()


def _unpack(blob: bytes, n: int) -> np.ndarray:
    return np.unpackbits(np.frombuffer(blob, dtype=np.uint8), count=n).astype(bool)


@dataclass(frozen=True)
class MapRecord:
    """One ``capmap`` row: ``id``, the spec it was built for, ``batch_voxels`` of its build."""

    id: int
    fingerprint: str
    robot: str
    spec: MapSpec
    n_voxels: int
    n_poses: int
    batch_voxels: int


def _spec_from_json(text_: str) -> MapSpec:
    key = json.loads(text_)
    key.pop("version", None)
    return MapSpec(**key)


class Store:
    """A capability-map database (``open_store``); methods read and write its tables."""

    def __init__(self, engine: Engine, url: str) -> None:
        self.engine = engine
        self.url = url
        self.sqlite_path = _sqlite_path(url)

    # ---- maps ---------------------------------------------------------------------------
    def maps(self) -> list[MapRecord]:
        """Every map stored, oldest first."""
        with self.engine.connect() as conn:
            rows = conn.execute(
                select(capmap_t, robot_t.c.name).join(robot_t).order_by(capmap_t.c.id)).all()
        return [MapRecord(r.id, r.fingerprint, r.name, _spec_from_json(r.spec), r.n_voxels,
                          r.n_poses, r.batch_voxels) for r in rows]

    def _describe(self, maps: list[MapRecord]) -> str:
        return "; ".join(f"{m.robot} {json.dumps(m.spec.key(), sort_keys=True)}" for m in maps)

    def find_map(self, spec: MapSpec) -> MapRecord:
        """The map built for ``spec``; CapmapInputError naming what the database holds if none."""
        maps = self.maps()
        for m in maps:
            if m.fingerprint == spec.fingerprint():
                return m
        held = self._describe(maps) if maps else "no map"
        raise CapmapInputError(
            f"database {self.url} holds no map for {spec.robot} "
            f"{json.dumps(spec.key(), sort_keys=True)}; it holds: {held}")

    def map_for_robot(self, robot: str, spec: MapSpec | None = None) -> MapRecord:
        """The map of ``robot`` (the one matching ``spec`` if given; the first one otherwise)."""
        if spec is not None:
            return self.find_map(spec)
        maps = self.maps()
        mine = [m for m in maps if m.robot == robot]
        if not mine:
            held = self._describe(maps) if maps else "no map"
            raise CapmapInputError(f"database {self.url} holds no map for robot '{robot}'; "
                                   f"it holds: {held}")
        return mine[0]

    def ensure_map(self, spec: MapSpec, batch_voxels: int, dof: int,
                   allow_other_maps: bool = False) -> MapRecord:
        """The map row of ``spec``, created if absent. Refuses (CapmapInputError, nothing
        written) a database already built for another robot or discretisation unless
        ``allow_other_maps``."""
        maps = self.maps()
        for m in maps:
            if m.fingerprint == spec.fingerprint():
                return m
        if maps and not allow_other_maps:
            raise CapmapInputError(
                f"database {self.url} was built for another map ({self._describe(maps)}), not "
                f"{spec.robot} {json.dumps(spec.key(), sort_keys=True)}; use another --db "
                "(or allow several maps in one database)")
        try:
            self._insert_map(spec, batch_voxels, dof)
        except IntegrityError:  # a concurrent build created it first
            pass
        return self.find_map(spec)

    def _insert_map(self, spec: MapSpec, batch_voxels: int, dof: int) -> None:
        key = json.dumps(spec.key(), sort_keys=True)
        with self.engine.begin() as conn:
            rid = conn.execute(select(robot_t.c.id).where(robot_t.c.name == spec.robot)).scalar()
            if rid is None:
                rid = conn.execute(insert(robot_t).values(
                    name=spec.robot, dof=int(dof),
                    params=json.dumps({"robot": spec.robot}))).inserted_primary_key[0]
            n_vox = int(spec.resolution) ** 3
            conn.execute(insert(capmap_t).values(
                fingerprint=spec.fingerprint(), robot_id=rid, spec=key, n_voxels=n_vox,
                n_poses=int(spec.directions) * int(spec.rolls), batch_voxels=int(batch_voxels),
                schema_version=SCHEMA_VERSION))

    def ensure_evaluation(self, m: MapRecord, name: str, params: dict[str, Any]) -> int:
        """The id of evaluation ``name`` of map ``m`` (created if absent)."""
        with self.engine.begin() as conn:
            eid = self._eval_id(conn, m.id, name)
            if eid is not None:
                stored = conn.execute(select(evaluation_t.c.params).where(
                    evaluation_t.c.id == eid)).scalar()
                if json.loads(stored) != json.loads(json.dumps(params, sort_keys=True)):
                    raise CapmapInputError(
                        f"evaluation {name!r} of this map was built with other settings "
                        f"({stored}); name the scene differently or use another --db")
            else:
                eid = conn.execute(insert(evaluation_t).values(
                    map_id=m.id, name=name,
                    params=json.dumps(params, sort_keys=True))).inserted_primary_key[0]
        return int(eid)

    @staticmethod
    def _eval_id(conn: Connection, map_id: int, name: str) -> int | None:
        return conn.execute(select(evaluation_t.c.id).where(
            evaluation_t.c.map_id == map_id, evaluation_t.c.name == name)).scalar()

    def evaluations(self, m: MapRecord) -> dict[str, int]:
        """name -> id of the evaluations stored for map ``m``."""
        with self.engine.connect() as conn:
            rows = conn.execute(select(evaluation_t.c.name, evaluation_t.c.id).where(
                evaluation_t.c.map_id == m.id)).all()
        return {r.name: int(r.id) for r in rows}

    # ---- the build journal ----------------------------------------------------------------
    def built_voxels(self, m: MapRecord, eval_id: int) -> tuple[set[int], set[int]]:
        """(voxels with an index-map row of evaluation ``eval_id``, voxels with geometry rows).
        A voxel's rows are written in one transaction with its batch's journal row, so a
        voxel listed here is complete."""
        with self.engine.connect() as conn:
            ev = conn.execute(select(index_map_t.c.voxel_id).where(
                index_map_t.c.eval_id == eval_id)).scalars().all()
            geo = conn.execute(select(voxel_t.c.voxel_id).where(
                voxel_t.c.map_id == m.id)).scalars().all()
        return set(ev), set(geo)

    def write_batch(self, m: MapRecord, eval_id: int, batch_no: int, vb: Any,
                    have_geometry: set[int] | frozenset[int] = frozenset(),
                    seconds: float = 0.0) -> None:
        """One transaction: the batch's voxel + joint rows (for the voxels not in
        ``have_geometry``), its index-map rows and its ``batch_done`` journal row. ``vb`` is an
        ``evaluate.VoxelBatch``."""
        vox, jv, im = batch_rows(m, eval_id, vb)
        vox = [r for r in vox if r["voxel_id"] not in have_geometry]
        jv = [r for r in jv if r["voxel_id"] not in have_geometry]
        with self.engine.begin() as conn:
            if vox:
                conn.execute(insert(voxel_t), vox)
            if jv:
                conn.execute(insert(joint_values_t), jv)
            conn.execute(insert(index_map_t), im)
            conn.execute(insert(batch_done_t).values(
                eval_id=eval_id, batch_no=int(batch_no), first_voxel=int(min(vb.voxel_ids)),
                map_id=m.id, n_voxels=len(im), seconds=float(seconds)))

    # ---- reads ------------------------------------------------------------------------------
    def voxel_indices(self, m: MapRecord, eval_name: str | None = None,
                      voxel_ids: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Per built voxel (sorted by id): ``voxel_ids``, ``center`` (K,3) [m], ``D`` [%], ``B``,
        ``M`` and ``C`` of evaluation ``eval_name`` (default: the collision one if any, else
        kinematic). M does not depend on the environment: where the evaluation has no value
        for a voxel, the kinematic evaluation's M is used. NaN where none has a value."""
        name = eval_name or self.default_evaluation(m)
        with self.engine.connect() as conn:
            eid = self._eval_id(conn, m.id, name) if name else None
            kid = self._eval_id(conn, m.id, KINEMATIC)
            ev, kin = index_map_t.alias("ev"), index_map_t.alias("kin")
            q = (select(voxel_t.c.voxel_id, voxel_t.c.x, voxel_t.c.y, voxel_t.c.z, voxel_t.c.D,
                        voxel_t.c.B, func.coalesce(ev.c.M, kin.c.M).label("M"), ev.c.C)
                 .select_from(
                     voxel_t.outerjoin(ev, (ev.c.voxel_id == voxel_t.c.voxel_id)
                                       & (ev.c.eval_id == (eid if eid else -1)))
                     .outerjoin(kin, (kin.c.voxel_id == voxel_t.c.voxel_id)
                                & (kin.c.eval_id == (kid if kid else -1))))
                 .where(voxel_t.c.map_id == m.id).order_by(voxel_t.c.voxel_id))
            if voxel_ids is not None:
                q = q.where(voxel_t.c.voxel_id.in_([int(v) for v in voxel_ids]))
            rows = conn.execute(q).all()
        nan = float("nan")
        return {
            "voxel_ids": np.array([r.voxel_id for r in rows], dtype=np.int64),
            "center": np.array([[r.x, r.y, r.z] for r in rows], dtype=float).reshape(-1, 3),
            "D": np.array([r.D for r in rows], dtype=float),
            "B": np.array([bool(r.B) for r in rows], dtype=bool),
            "M": np.array([nan if r.M is None else r.M for r in rows], dtype=float),
            "C": np.array([nan if r.C is None else r.C for r in rows], dtype=float),
        }

    def default_evaluation(self, m: MapRecord) -> str | None:
        """The collision evaluation if one is stored (the richest), else ``kinematic``."""
        evals = self.evaluations(m)
        coll = sorted(n for n in evals if n != KINEMATIC)
        return coll[0] if coll else (KINEMATIC if KINEMATIC in evals else None)

    def voxel_detail(self, m: MapRecord, voxel_id: int,
                     eval_name: str | None = None) -> dict[str, Any] | None:
        """One voxel's Points and solutions: ``reachable`` (P,), ``pose`` (S,), ``branch`` (S,),
        ``q`` (S,n) [rad], ``manip`` (S,) or None, ``collision_free`` (S,) or None; None if the
        voxel is not built."""
        name = eval_name or self.default_evaluation(m)
        with self.engine.connect() as conn:
            v = conn.execute(select(voxel_t).where(voxel_t.c.map_id == m.id,
                                                   voxel_t.c.voxel_id == int(voxel_id))).first()
            if v is None:
                return None
            j = conn.execute(select(joint_values_t).where(
                joint_values_t.c.map_id == m.id,
                joint_values_t.c.voxel_id == int(voxel_id))).first()
            eid = self._eval_id(conn, m.id, name) if name else None
            i = None if eid is None else conn.execute(select(index_map_t).where(
                index_map_t.c.eval_id == eid, index_map_t.c.voxel_id == int(voxel_id))).first()
            kid = self._eval_id(conn, m.id, KINEMATIC)
            k = None if kid is None or kid == eid else conn.execute(select(index_map_t).where(
                index_map_t.c.eval_id == kid, index_map_t.c.voxel_id == int(voxel_id))).first()
        s = 0 if j is None else int(j.n_solutions)
        pose_dt = _pose_dtype(m.n_poses)
        out: dict[str, Any] = {
            "voxel_id": int(voxel_id), "center": np.array([v.x, v.y, v.z]), "D": v.D,
            "B": bool(v.B), "reachable": _unpack(v.reach, m.n_poses),
            "pose": np.frombuffer(j.pose, pose_dt).astype(np.int64) if s else np.zeros(0, int),
            "branch": np.frombuffer(j.branch, "<u2").astype(np.int64) if s else
            np.zeros(0, int),
            "q": (np.frombuffer(j.q, "<f4").astype(float).reshape(s, -1) if s else
                  np.zeros((0, 0))),
            "manip": None, "collision_free": None,
            "M": None if i is None else i.M, "C": None if i is None else i.C}
        src = i if i is not None and i.manip is not None else k  # m: environment-free
        if src is not None and src.manip is not None:
            out["manip"] = np.frombuffer(src.manip, "<f4").astype(float)
            out["M"] = src.M if out["M"] is None else out["M"]
        if i is not None and i.collision_free is not None:
            out["collision_free"] = _unpack(i.collision_free, s)
        return out

    def table_counts(self) -> dict[str, int]:
        """Rows per table (for reports and tests)."""
        with self.engine.connect() as conn:
            return {t.name: int(conn.execute(select(func.count()).select_from(t)).scalar())
                    for t in metadata.sorted_tables}

    def dump(self) -> dict[str, list[tuple]]:
        """Every row of every table except the journal's timings, in key order (for tests:
        two builds equal row for row)."""
        out: dict[str, list[tuple]] = {}
        with self.engine.connect() as conn:
            for t in metadata.sorted_tables:
                cols = [c for c in t.columns if c.name != "seconds"]
                keys = [c for c in t.primary_key.columns]
                out[t.name] = [tuple(r) for r in conn.execute(select(*cols).order_by(*keys))]
        return out

    # ---- the build lock ---------------------------------------------------------------------
    @contextlib.contextmanager
    def build_lock(self, m: MapRecord, wait: bool = False) -> Iterator[None]:
        """Hold the map's build lock for the block: a kernel file lock beside a SQLite file,
        a session advisory lock on PostgreSQL. Both die with their process (SIGKILL included),
        so a stale lock never blocks a resume. Raises CapmapBusy unless ``wait``."""
        busy = (f"another build of this map ({m.robot}, {m.fingerprint[:12]}) is running on "
                f"{self.url}; wait for it to finish (or stop it) and run the build again to "
                "resume")
        if self.sqlite_path is not None:
            lock_path = Path(str(self.sqlite_path) + ".build-lock")
            fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
                except BlockingIOError:
                    raise CapmapBusy(busy) from None
                yield
            finally:
                os.close(fd)  # releases the flock
            return
        if self.engine.dialect.name == "postgresql":
            key = int(m.fingerprint[:15], 16)  # fits a bigint
            with self.engine.connect() as conn:
                if wait:
                    conn.execute(text("SELECT pg_advisory_lock(:k)"), {"k": key})
                elif not conn.execute(text("SELECT pg_try_advisory_lock(:k)"), {"k": key}).scalar():
                    raise CapmapBusy(busy)
                conn.commit()
                try:
                    yield
                finally:
                    conn.execute(text("SELECT pg_advisory_unlock(:k)"), {"k": key})
                    conn.commit()
            return
        yield  # in-memory SQLite or another dialect: one process only


def _pose_dtype(n_poses: int) -> str:
    return "<u2" if n_poses < 2 ** 16 else "<u4"


def batch_rows(m: MapRecord, eval_id: int, vb: Any) -> tuple[list[dict], list[dict], list[dict]]:
    """The voxel, joint-values and index-map rows of one ``VoxelBatch`` (Eq. 3.87-3.94)."""
    ids = np.asarray(vb.voxel_ids, dtype=np.int64)
    centers = np.asarray(vb_centers(m, ids), dtype=float)
    reach = np.asarray(vb.reachable, dtype=bool)
    # sol_voxel holds voxel ids; b = the solution's row in the batch (ids need not be sorted)
    by_id = np.argsort(ids, kind="stable")
    sol_id = np.asarray(vb.sol_voxel, dtype=np.int64)
    pos = np.searchsorted(ids[by_id], sol_id)
    if sol_id.size and (pos.max() >= len(ids) or (ids[by_id][pos] != sol_id).any()):
        raise ValueError("VoxelBatch.sol_voxel holds a voxel id that is not in voxel_ids")
    sol_vox = by_id[pos] if sol_id.size else np.zeros(0, np.int64)
    order = np.argsort(sol_vox, kind="stable")
    starts = np.searchsorted(sol_vox[order], np.arange(len(ids) + 1))
    pose_dt = _pose_dtype(m.n_poses)
    q = np.asarray(vb.q)
    vox, jv, im = [], [], []
    for b, vid in enumerate(ids):
        sl = order[starts[b]:starts[b + 1]]
        vox.append({"map_id": m.id, "voxel_id": int(vid), "x": float(centers[b, 0]),
                    "y": float(centers[b, 1]), "z": float(centers[b, 2]),
                    "n_reach": int(reach[b].sum()), "D": float(vb.D[b]), "B": bool(vb.B[b]),
                    "reach": _pack(reach[b])})
        if sl.size:
            jv.append({"map_id": m.id, "voxel_id": int(vid), "n_solutions": int(sl.size),
                       "pose": np.asarray(vb.sol_pose)[sl].astype(pose_dt).tobytes(),
                       "branch": np.asarray(vb.sol_branch)[sl].astype("<u2").tobytes(),
                       "q": q[sl].astype("<f4").tobytes()})
        row = {"eval_id": eval_id, "voxel_id": int(vid), "map_id": m.id, "M": None, "C": None,
               "manip": None, "collision_free": None}
        if vb.M is not None:
            row["M"] = None if not np.isfinite(vb.M[b]) else float(vb.M[b])
            row["manip"] = np.asarray(vb.manip)[sl].astype("<f4").tobytes()
        if vb.C is not None:
            row["C"] = None if not np.isfinite(vb.C[b]) else float(vb.C[b])
            row["collision_free"] = _pack(np.asarray(vb.collision_free)[sl])
        im.append(row)
    return vox, jv, im


def vb_centers(m: MapRecord, ids: np.ndarray) -> np.ndarray:
    """Voxel centres (len(ids),3) [m] of map ``m`` (``spec.voxel_centers``)."""
    from .poses import voxel_center_of

    return voxel_center_of(m.spec, ids)


def _sqlite_pragmas(dbapi_conn: Any, _record: Any) -> None:
    cur = dbapi_conn.cursor()
    cur.execute("PRAGMA foreign_keys=ON")
    cur.execute("PRAGMA journal_mode=WAL")  # readers go on while a build writes
    cur.execute("PRAGMA synchronous=NORMAL")  # WAL + NORMAL: a killed process loses nothing
    cur.close()


def open_store(db: str | Path, create: bool = False) -> Store:
    """Open the capability-map database at ``db`` (path or URL).

    ``create``: create the file / tables if absent (a build); otherwise (queries, views) a
    missing SQLite file or a database without the tables is refused. Raises CapmapInputError
    with one line for an unreachable database (bad URL, no such directory, server down,
    missing driver), before anything is written.
    """
    url = normalize_url(db)
    path = _sqlite_path(url)
    if path is not None:
        if not create and not path.exists():
            raise CapmapInputError(f"no capability-map database at {path} (build one with "
                                   "`ura capmap build --db ...`)")
        if create and not path.parent.is_dir():
            raise CapmapInputError(f"cannot create the database {path}: no directory "
                                   f"{path.parent}")
    try:
        kwargs: dict[str, Any] = {}
        if url.startswith("sqlite"):
            kwargs["connect_args"] = {"timeout": 60.0}
        else:
            kwargs["pool_pre_ping"] = True
        engine = create_engine(url, **kwargs)
        if url.startswith("sqlite"):
            event.listen(engine, "connect", _sqlite_pragmas)
        with engine.connect() as conn:
            conn.execute(select(1))
    except (ArgumentError, NoSuchModuleError, ImportError) as exc:
        raise CapmapInputError(f"bad database URL {db!r}: {exc}") from None
    except (OperationalError, DBAPIError) as exc:
        first = str(exc.orig if getattr(exc, "orig", None) else exc).strip().splitlines()[0]
        raise CapmapInputError(f"cannot reach the database {db!r}: {first}") from None
    store = Store(engine, url)
    try:
        if create:
            metadata.create_all(engine)
        elif not _has_tables(engine):
            raise CapmapInputError(f"{db!r} is not a capability-map database (no capmap table)")
    except (OperationalError, DBAPIError) as exc:
        raise CapmapInputError(f"cannot use the database {db!r}: {exc.orig}") from None
    return store


def _has_tables(engine: Engine) -> bool:
    from sqlalchemy import inspect

    return "capmap" in inspect(engine).get_table_names()


def storage_figures(spec: MapSpec, voxels: int = 256) -> dict[str, float]:
    """Bytes per pose / per solution in SQLite and the build time with writes, from a quick
    build of ``voxels`` voxels of ``spec`` (``build.storage_figures``, which this forwards
    to: the benchmark imports it from here)."""
    from .build import storage_figures as figures

    return figures(spec, voxels)
