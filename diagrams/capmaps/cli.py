"""``ura capmap``: build, query, show and base placement of capability maps (thesis Sec. 3.4).

Registered with the ``ura`` CLI through the ``ura.commands`` entry point (pyproject.toml).
Bad input (unknown robot, resolution <= 0, an unreachable database, a database built for
another robot or discretisation, a busy map) is one ``ura: error: ...`` line and exit status
2, raised before anything stored is touched.

  ura capmap build --robot ur5 --resolution 30 --directions 28 --rolls 8 [--collision SCENE]
                   [--db URL] [--ray ADDRESS | --workers N]
  ura capmap query --db URL --robot ur5 --position 0.4 0.1 0.3 --json
  ura capmap show --db URL --robot ur5 --index D --cut-axis y --cut 0 --out DIR [--voxel ...]
  ura capmap base-placement --db URL --robot ur5 --task X Y Z R P Y ... --grid LO.. HI.. STEP
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ura.diagrams.cli import print_json
from ura.diagrams.cli_validate import nonempty, positive_int
from ura.diagrams.errors import InputError

DEFAULT_DB = "capmaps.sqlite"


def _spec_args(p: argparse.ArgumentParser, required: bool) -> None:
    p.add_argument("--robot", required=True, type=nonempty, help="ur5, ur5e, ur10 or panda")
    p.add_argument("--resolution", type=int, required=required,
                   help="voxels per axis r (N = r^3)")
    p.add_argument("--directions", type=int, required=required,
                   help="Fibonacci z-axis directions N_p per voxel (Eq. 3.83)")
    p.add_argument("--rolls", type=int, required=required, help="rolls N_R per direction")
    p.add_argument("--half-extent", type=float, help="half side of the map's cube [m] "
                   "(default: the robot's reach)")
    p.add_argument("--q7-samples", type=int, default=8, help="Panda: q7 grid size (default 8)")


def register(sub: argparse._SubParsersAction) -> Callable[[argparse.Namespace], int]:
    """Add ``ura capmap {build,query,show,base-placement}``; returns the handler."""
    cap = sub.add_parser("capmap", help="capability maps: build, query, show, base placement")
    csub = cap.add_subparsers(dest="capmap_command", required=True)

    b = csub.add_parser("build", help="build (or resume) a map into a database")
    _spec_args(b, required=True)
    b.add_argument("--collision", type=nonempty, help="collision scene (adds C_k): 'self' "
                   "or a scene file (see ura.systems.capmaps.indices)")
    b.add_argument("--db", default=DEFAULT_DB, type=nonempty,
                   help=f"SQLite path or database URL (default {DEFAULT_DB})")
    g = b.add_mutually_exclusive_group()
    g.add_argument("--ray", dest="ray_address", type=nonempty,
                   help="Ray cluster address (ray://host:10001 or auto)")
    g.add_argument("--workers", type=positive_int, help="local Ray with N CPUs")
    b.add_argument("--batch-voxels", type=positive_int, help="voxels per batch / transaction "
                   "(fixed when the map is created)")
    b.add_argument("--wait", action="store_true",
                   help="wait for another build of the same map instead of refusing")
    b.add_argument("--no-progress", action="store_true", help="no progress bar")
    b.add_argument("--json", action="store_true")

    q = csub.add_parser("query", help="D_k, B_k, M_k, C_k at a position, or over a box")
    _spec_args(q, required=False)
    q.add_argument("--db", required=True, type=nonempty)
    w = q.add_mutually_exclusive_group(required=True)
    w.add_argument("--position", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="position in the robot's base frame [m]")
    w.add_argument("--box", type=float, nargs=6, metavar=("X0", "Y0", "Z0", "X1", "Y1", "Z1"),
                   help="region aggregates over a box [m]")
    q.add_argument("--evaluation", help="kinematic or collision:SCENE (default: the richest)")
    q.add_argument("--json", action="store_true")

    s = csub.add_parser("show", help="Meshcat heat map (HTML replay) + PNG of a map")
    _spec_args(s, required=False)
    s.add_argument("--db", required=True, type=nonempty)
    s.add_argument("--index", choices=("D", "M", "C"), default="D")
    s.add_argument("--cut-axis", choices=("x", "y", "z"), default="y")
    s.add_argument("--cut", type=float, help="keep coordinate <= CUT [m] (default: no cut)")
    s.add_argument("--voxel", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="draw the solutions of the voxel at this position on the robot")
    s.add_argument("--out", type=Path, default=Path("."), help="output folder")
    s.add_argument("--json", action="store_true")

    bp = csub.add_parser("base-placement", help="best base positions for task poses")
    _spec_args(bp, required=False)
    bp.add_argument("--db", required=True, type=nonempty)
    bp.add_argument("--task", type=float, nargs=6, action="append", metavar=("X", "Y", "Z",
                    "ROLL", "PITCH", "YAW"), help="a task pose in the world [m, rad] "
                    "(repeat); or --tasks FILE")
    bp.add_argument("--tasks", type=Path, help="JSON file: a list of 4x4 world poses")
    bp.add_argument("--grid", type=float, nargs=7, required=True,
                    metavar=("X0", "Y0", "Z0", "X1", "Y1", "Z1", "STEP"),
                    help="candidate base positions [m]: box corners and step")
    bp.add_argument("--yaws", type=positive_int, default=1,
                    help="candidate base yaws per position (uniform over 2 pi; default 1)")
    bp.add_argument("--top", type=positive_int, default=5)
    bp.add_argument("--json", action="store_true")
    return run


def run(args: argparse.Namespace) -> int:
    """Dispatch ``ura capmap``; the capmaps' input errors become InputError (exit 2)."""
    from ura.systems.capmaps.spec import CapmapInputError

    try:
        return _COMMANDS[args.capmap_command](args)
    except CapmapInputError as exc:
        raise InputError(str(exc)) from None


def _spec(args: argparse.Namespace) -> Any:
    from ura.systems.capmaps.spec import MapSpec

    return MapSpec(args.robot, args.resolution, args.directions, args.rolls,
                   half_extent_m=args.half_extent, q7_samples=args.q7_samples)


def _open_map(args: argparse.Namespace) -> tuple[Any, Any]:
    """The store and the map of ``--robot`` (matching the spec options if all are given)."""
    from ura.systems.capmaps.db import open_store
    from ura.systems.capmaps.spec import CapmapInputError, robot_kinematics

    robot_kinematics(args.robot)  # an unknown robot fails before the database is opened
    given = [args.resolution, args.directions, args.rolls]
    if any(v is not None for v in given) and not all(v is not None for v in given):
        raise CapmapInputError("give all of --resolution, --directions, --rolls, or none")
    spec = _spec(args) if all(v is not None for v in given) else None
    store = open_store(args.db)
    return store, store.map_for_robot(args.robot, spec)


def _build(args: argparse.Namespace) -> int:
    from ura.systems.capmaps.build import build_map

    spec = _spec(args)
    report = build_map(args.db, spec, collision=args.collision, batch_voxels=args.batch_voxels,
                       workers=args.workers, ray_address=args.ray_address, wait=args.wait,
                       progress=not args.no_progress)
    out = {"fingerprint": report.fingerprint, "evaluation": report.evaluation,
           "batches_total": report.batches_total, "batches_written": report.batches_written,
           "batches_skipped": report.batches_skipped, "voxels_written": report.voxels,
           "solutions_written": report.solutions, "seconds": round(report.seconds, 3),
           "mode": report.mode, "db": str(args.db)}
    _emit(args, out)
    return 0


def _query(args: argparse.Namespace) -> int:
    from ura.systems.capmaps.query import query_position, query_region

    store, m = _open_map(args)
    if args.position is not None:
        out = query_position(store, m, np.array(args.position), args.evaluation)
    else:
        box = np.array(args.box)
        out = query_region(store, m, box[:3], box[3:], args.evaluation)
    _emit(args, out)
    return 0


def _show(args: argparse.Namespace) -> int:
    from ura.systems.capmaps.query import voxel_of

    from .view import heat_map_html, summary_png

    store, m = _open_map(args)
    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--out {args.out} is not a folder")
    voxel = None
    if args.voxel is not None:
        voxel = int(voxel_of(m.spec, np.array(args.voxel))[0])
        if voxel < 0:
            raise InputError(f"--voxel {args.voxel} lies outside the map's cube")
    args.out.mkdir(parents=True, exist_ok=True)
    stem = args.out / f"capmap_{m.robot}_{args.index}"
    html = heat_map_html(store, m, stem.with_suffix(".html"), args.index, args.cut_axis,
                         args.cut, voxel)
    png = summary_png(store, m, stem.with_suffix(".png"), args.cut_axis, args.cut)
    _emit(args, {"html": html["html"], "png": png["png"], "voxels_shown": html["voxels"],
                 "range": list(html["range"]), "solutions_drawn": html["solutions"],
                 "panels": png["panels"]})
    return 0


def _task_poses(args: argparse.Namespace) -> np.ndarray:
    from pydrake.math import RigidTransform, RollPitchYaw

    poses = []
    for t in args.task or []:
        poses.append(RigidTransform(RollPitchYaw(t[3:]), np.array(t[:3])).GetAsMatrix4())
    if args.tasks is not None:
        try:
            data = json.loads(args.tasks.read_text())
            arr = np.asarray(data, dtype=float).reshape(-1, 4, 4)
        except (OSError, ValueError) as exc:
            raise InputError(f"--tasks {args.tasks}: expected a JSON list of 4x4 poses ({exc})"
                             ) from None
        poses.extend(arr)
    if not poses:
        raise InputError("give at least one --task X Y Z ROLL PITCH YAW or --tasks FILE")
    return np.asarray(poses)


def _base_placement(args: argparse.Namespace) -> int:
    from ura.systems.capmaps.placement import base_grid, base_placement

    tasks = _task_poses(args)
    store, m = _open_map(args)
    g = np.array(args.grid)
    positions = base_grid(g[:3], g[3:6], g[6])
    yaws = 2 * np.pi * np.arange(args.yaws) / args.yaws
    best = base_placement(store, m, tasks, positions, yaws, top=args.top)
    _emit(args, {"candidates": len(positions) * len(yaws), "tasks": len(tasks),
                 "best": [c.to_dict() for c in best]})
    return 0


def _emit(args: argparse.Namespace, out: dict[str, Any]) -> None:
    if args.json:
        print_json(out)
        return
    for key, value in out.items():
        print(f"{key}: {value}")


_COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "build": _build, "query": _query, "show": _show, "base-placement": _base_placement}
