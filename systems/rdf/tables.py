"""Thesis Tables 3.6 and 3.7 (Sec. 3.3.10) for a :class:`~.robot.RobotRdf`, our values beside
the thesis's (``ura bench rdf --tables --json``).

Table 3.6: spherical vs ellipsoidal domain extension (Eq. 3.37-3.40 vs 3.41-3.51): max and
mean |f - f_exact| over (link, point) pairs and the wall time of ``RobotRdf.query`` (one
configuration, value + gradient, every link) for N random points uniform in the workspace
box, at orders 8 and 16. The errors are measured on the first ``ERROR_POINTS`` points of each
draw (the exact reference, libigl's mesh distance, costs ~25 us per pair); the time of
N = 1e6 is measured on a fraction (``time_fraction``) and scaled linearly (the query is
linear in N beyond ~1e3 points: it chunks the points).

Table 3.7: the RDF against discrete models fitted from the same repaired meshes
(:mod:`.baselines`): robot surface points (Chamfer, nearest robot sample by k-d tree),
inscribed sphere sets (greedy fit), voxel grids of the exact SDF (trilinear) and one fitted
capsule per link, at low / medium / high resolution. Each model gives the robot distance
min over links of environment points whose exact distance to the robot is in (0, 40 cm]
(normal offsets of surface points at random configurations); MAE and std [mm] of the error
against the EXACT mesh distance (the thesis references its densest Chamfer model instead,
whose own error we report in the point-to-point rows), and the wall time [ms] of one query
of all the points at one configuration (forward kinematics included, best of several).
Resolution of the spheres: the thesis counts 9 links, the RDF's Panda has 11 mesh links, so
the low sphere set has 11 (one per link); spheres and Chamfer points are allotted to the
links by surface area.

What is compared (each row's ``label`` and ``thesis_label``, :data:`METHOD_LABELS`): our
``voxel`` row is a voxel grid of each LINK's exact SDF (trilinear) queried at points; the
thesis's row beside it is its Sphere-to-Voxel method (robot spheres against a voxelised
table), a different pairing with the same primitive. The thesis's Sphere-to-Sphere rows
(robot spheres against table spheres) have no counterpart here (our environment is
points): they are listed in ``table_3_7_thesis_only``. Timing: ours is the best of several
passes on one CPU thread, the thesis's the average of its runs on a GPU (Table 3.6: "averaged
over 1000 runs"), so time ratios between the two columns are not like for like.

Thesis Table 3.6 as printed: at order 8 the spherical rows N = 1e3, 1e4 and 1e6 give a
maximum error below the mean (3.74e-3 < 2.36e-2, 3.70e-3 < 2.32e-2, 5.69e-3 < 2.29e-2),
impossible for one set of errors: apparently an exponent typo (e-3 for e-2); the ellipsoidal
row N = 1e4 too (2.03e-2 < 2.23e-2); and the speed-up
column's 1.0x at order 16, N = 1e3 disagrees with its own times (1.64 / 0.47 = 3.5x). The
values are kept as printed (:data:`THESIS_TABLE_3_6_NOTES`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from . import baselines as bl
from .meshes import MeshSdf

__all__ = ["METHOD_LABELS", "THESIS_TABLE_3_6", "THESIS_TABLE_3_6_NOTES", "THESIS_TABLE_3_7",
           "best_ms", "table_3_6", "table_3_7", "thesis_tables"]

# Table 3.6: order -> N -> (sphere max, mean [m], time [ms], ellipsoid max, mean, time)
THESIS_TABLE_3_6 = {
    8: {100: (3.45e-2, 1.35e-2, 0.47, 2.50e-2, 1.13e-2, 1.59),
        1000: (3.74e-3, 2.36e-2, 0.47, 2.10e-2, 1.78e-2, 1.54),
        10000: (3.70e-3, 2.32e-2, 0.48, 2.03e-2, 2.23e-2, 1.63),
        1000000: (5.69e-3, 2.29e-2, 0.49, 4.01e-2, 2.71e-2, 33.64)},
    16: {100: (2.45e-2, 1.55e-2, 0.46, 2.80e-2, 1.28e-2, 1.52),
         1000: (3.67e-2, 2.18e-2, 0.47, 3.07e-2, 1.73e-2, 1.64),
         10000: (5.02e-2, 2.02e-2, 1.66, 4.60e-2, 3.79e-2, 2.08),
         1000000: None},  # OOM in the thesis
}
# (order, N) -> what is inconsistent in the printed row (values kept as printed)
THESIS_TABLE_3_6_NOTES = {
    (8, 1000): "spherical max 3.74e-3 < mean 2.36e-2: apparent exponent typo",
    (8, 10000): ("spherical max 3.70e-3 < mean 2.32e-2: apparent exponent typo; ellipsoidal "
                 "max 2.03e-2 < mean 2.23e-2"),
    (8, 1000000): "spherical max 5.69e-3 < mean 2.29e-2: apparent exponent typo",
    (16, 1000): "printed speed-up 1.0x, its times give 1.64 / 0.47 = 3.5x",
}
# Table 3.7: (method, resolution) -> (robot / table primitives, MAE [mm], std [mm], time [ms])
THESIS_TABLE_3_7 = {
    ("point_to_point", "L"): ("2700/500 pts/pts", 23, 15, 0.9),
    ("point_to_point", "M"): ("9000/1000 pts/pts", 11, 12, 1.8),
    ("point_to_point", "H"): ("22500/1500 pts/pts", None, None, 10.9),  # the reference
    ("sphere_to_point", "L"): ("9/500 sph/pts", 47, 30, 0.4),
    ("sphere_to_point", "M"): ("45/1000 sph/pts", 10, 7, 1.8),
    ("sphere_to_point", "H"): ("90/1500 sph/pts", 6, 5, 5.2),
    ("sphere_to_sphere", "L"): ("9/18 sph/sph", 105, 32, 0.1),  # thesis only (no points)
    ("sphere_to_sphere", "M"): ("45/36 sph/sph", 34, 11, 1.1),
    ("sphere_to_sphere", "H"): ("90/72 sph/sph", 21, 1, 2.9),
    # the thesis's Sphere-to-Voxel (beside our link voxel-SDF rows: see METHOD_LABELS)
    ("voxel", "L"): ("9/61 sph/vox", 131, 39, 0.3),
    ("voxel", "M"): ("45/2284 sph/vox", 22, 10, 2.8),
    ("voxel", "H"): ("90/19355 sph/vox", 19, 17, 32.6),
    ("segment_to_point", "L"): ("9/500 seg/pts", 57, 50, 31.1),
    ("segment_to_point", "M"): ("9/1000 seg/pts", 52, 43, 32.0),
    ("segment_to_point", "H"): ("9/1500 seg/pts", 50, 51, 32.6),
    ("rdf_to_point", "L"): ("N=8/500", 8, 2, 0.5),
    ("rdf_to_point", "M"): ("N=12/1000", 6, 1, 1.1),
    ("rdf_to_point", "H"): ("N=16/1500", 4, 1, 1.9),
}
# method -> (what our row measures, the thesis's row beside it)
METHOD_LABELS = {
    "point_to_point": ("Chamfer: robot surface points to points", "Point-to-Point (Chamfer)"),
    "sphere_to_point": ("inscribed robot spheres to points", "Sphere-to-Point [3]"),
    "voxel": ("voxel grid of each link's exact SDF (trilinear) to points",
              "Sphere-to-Voxel [6]: robot spheres to a voxelised table (not the same pairing)"),
    "segment_to_point": ("one fitted capsule per link to points", "Segment-to-Point [96]"),
    "rdf_to_point": ("RDF (Bernstein link SDFs) to points", "RDF-to-Point [55]"),
    "rdf_far_field_to_point": ("RDF blended into the exact far field to points",
                               "(not in the thesis)"),
}
THESIS_ONLY = ("sphere_to_sphere",)  # thesis rows without a counterpart (our env is points)
RESOLUTIONS = {  # resolution -> env points, Chamfer robot points, spheres, voxel h [m], order
    "L": (500, 2700, 11, 0.02, 8),
    "M": (1000, 9000, 45, 0.01, 12),
    "H": (1500, 22500, 90, 0.006, 16),
}
ERROR_POINTS = 10_000
TIME_POINTS_MAX = 100_000  # larger N are timed on this many points and scaled
VOXEL_PAD = 0.05  # [m] the voxel grids cover each link's box grown by this
VOXEL_OUTER = (0.03, 0.45)  # [m] spacing and pad of the coarse outer grid (both levels)


def best_ms(fn: Callable[[], Any], passes: int) -> float:
    """Best-of-``passes`` wall-clock time of ``fn()`` [ms], after one warm-up call."""
    fn()
    best = np.inf
    for _ in range(passes):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best * 1e3


class RobotExact:
    """Exact signed distances of the robot's repaired link meshes (the tables' reference)."""

    def __init__(self, rdf) -> None:
        self.rdf = rdf
        self.meshes = {n: rdf.link_mesh(n) for n in rdf.link_names}
        self.sdfs = {n: MeshSdf(m) for n, m in self.meshes.items()}

    def link_points(self, q: np.ndarray, p_W: np.ndarray) -> list[np.ndarray]:
        """p_W (P, 3) in every link frame at q (nq,): L arrays (P, 3) [m]."""
        return [(p_W - x[:3, 3]) @ x[:3, :3] for x in self.rdf.link_poses(q)]

    def per_link(self, q: np.ndarray, p_W: np.ndarray) -> np.ndarray:
        """(L, P) [m] exact signed distance of every link."""
        return np.stack([self.sdfs[n](p) for n, p in
                         zip(self.rdf.link_names, self.link_points(q, p_W), strict=True)])


def _uniform_points(n: int, rng: np.random.Generator) -> np.ndarray:
    lo, hi = np.array([-0.8, -0.8, -0.1]), np.array([0.8, 0.8, 1.2])  # [m] the bench's box
    return rng.uniform(lo, hi, (n, 3))


def table_3_6(load: Callable[[int, str], Any], q: np.ndarray, orders: tuple[int, ...],
              sizes: tuple[int, ...], passes: int, seed: int = 36_000) -> list[dict]:
    """Rows of Table 3.6 (see the module docstring); ``load(order, projection)`` returns a
    :class:`~.robot.RobotRdf` (or None where the order has no weights)."""
    rows = []
    for order in orders:
        rdfs = {pr: load(order, pr) for pr in ("sphere", "ellipsoid")}
        if rdfs["sphere"] is None:
            rows.append({"order": order, "missing": True})
            continue
        exact = RobotExact(rdfs["sphere"])
        for n in sizes:
            rng = np.random.default_rng(seed + order * 10 + int(np.log10(n)))
            n_t = min(n, TIME_POINTS_MAX)
            p = _uniform_points(n_t, rng)
            pe = p[:min(n, ERROR_POINTS)]
            f_ex = exact.per_link(q, pe)
            row: dict[str, Any] = {"order": order, "points": n, "time_points": n_t,
                                   "error_points": len(pe)}
            if n_t < n:
                row["time_note"] = f"timed on {n_t} points, scaled x{n / n_t:g}"
            for pr, rdf in rdfs.items():
                e = np.abs(rdf.query(q, pe).distance[0] - f_ex)

                def one(rdf=rdf, p=p) -> None:
                    rdf.clear_cache()
                    rdf.query(q, p)

                ms = best_ms(one, passes if n_t <= 10_000 else 1) * n / n_t
                row[pr] = {"max_m": float(e.max()), "mean_m": float(e.mean()), "time_ms": ms}
            row["ellipsoid_over_sphere_time_ratio"] = (row["ellipsoid"]["time_ms"]
                                                        / row["sphere"]["time_ms"])
            th = THESIS_TABLE_3_6.get(order, {}).get(n)
            row["thesis"] = None if th is None else {
                "sphere": {"max_m": th[0], "mean_m": th[1], "time_ms": th[2]},
                "ellipsoid": {"max_m": th[3], "mean_m": th[4], "time_ms": th[5]},
                "speedup": th[5] / th[2],
                "note": THESIS_TABLE_3_6_NOTES.get((order, n))}
            rows.append(row)
    return rows


def env_points(exact: RobotExact, q: np.ndarray, n: int, rng: np.random.Generator
               ) -> tuple[np.ndarray, np.ndarray]:
    """n world points (n, 3) with exact robot distance in (0, 40 cm] at q, and those
    distances (n,) [m]: surface points of the links moved along their normals by 0-20 cm
    plus a jitter of a quarter of the offset."""
    rdf = exact.rdf
    keep_p, keep_f, total = [], [], 0
    areas = np.array([exact.meshes[nm].area for nm in rdf.link_names])
    while total < n:
        m = int(1.5 * (n - total)) + 32
        counts = rng.multinomial(m, areas / areas.sum())
        pts = []
        for x, nm, k in zip(rdf.link_poses(q), rdf.link_names, counts, strict=True):
            if k == 0:
                continue
            mesh = exact.meshes[nm]
            s, face = mesh.sample(int(k), return_index=True, seed=int(rng.integers(2**31)))
            t = rng.uniform(0.0, 0.2, int(k))
            pl = s + mesh.face_normals[face] * t[:, None] + rng.normal(
                size=(int(k), 3)) * (0.25 * t)[:, None]
            pts.append(pl @ x[:3, :3].T + x[:3, 3])
        p = np.concatenate(pts)
        f = exact.per_link(q, p).min(axis=0)
        sel = (f > 0) & (f <= 0.4)
        keep_p.append(p[sel])
        keep_f.append(f[sel])
        total += int(sel.sum())
    return np.concatenate(keep_p)[:n], np.concatenate(keep_f)[:n]


def _allot(total: int, weights: np.ndarray) -> np.ndarray:
    """Integer shares of ``total`` (>= 1 each) proportional to ``weights``."""
    k = np.maximum(1, np.floor(total * weights / weights.sum())).astype(int)
    while k.sum() < total:
        k[np.argmax(total * weights / weights.sum() - k)] += 1
    return k


def _models(exact: RobotExact, res: str, rng: np.random.Generator, spheres: dict,
            outer: dict, h_voxel: float | None = None) -> dict[str, tuple[str, Any]]:
    """The discrete models of resolution ``res``: method -> (primitives label, per-link
    distance callables or the Chamfer link points)."""
    rdf = exact.rdf
    _, n_pts, n_sph, h, _ = RESOLUTIONS[res]
    h = h_voxel or h
    areas = np.array([exact.meshes[n].area for n in rdf.link_names])
    k_pts, k_sph = _allot(n_pts, areas), _allot(n_sph, areas)
    pts = [bl.surface_points(exact.meshes[n], k, rng) for n, k in
           zip(rdf.link_names, k_pts, strict=True)]
    sph = [spheres[n].prefix(k) for n, k in zip(rdf.link_names, k_sph, strict=True)]
    vox = [bl.VoxelSdf(exact.meshes[n], h, VOXEL_PAD, exact.sdfs[n], outer.get(n))
           for n in rdf.link_names]
    return {"point_to_point": (f"{int(k_pts.sum())} pts", pts),
            "sphere_to_point": (f"{int(k_sph.sum())} sph", [s.distance for s in sph]),
            "voxel": (f"{sum(v.n_voxels for v in vox)} vox (h = {h * 1e3:g} mm)",
                      [v.distance for v in vox])}


def _chamfer(rdf, q: np.ndarray, pts: list[np.ndarray], p_W: np.ndarray) -> np.ndarray:
    """Distance (P,) [m] of p_W to the nearest robot surface sample at q (k-d tree)."""
    cloud = np.concatenate([s @ x[:3, :3].T + x[:3, 3]
                            for s, x in zip(pts, rdf.link_poses(q), strict=True)])
    return cKDTree(cloud).query(p_W)[0]


def _per_link_min(rdf, q: np.ndarray, fns: list, p_W: np.ndarray) -> np.ndarray:
    """min over links of the link-frame models ``fns`` at p_W (P, 3) at q."""
    return np.min([fn((p_W - x[:3, 3]) @ x[:3, :3])
                   for fn, x in zip(fns, rdf.link_poses(q), strict=True)], axis=0)


def _row(method: str, res: str, label: str, n_env: int, err: np.ndarray, ms: float) -> dict:
    th = THESIS_TABLE_3_7.get((method, res), (None, None, None, None))
    ours, theirs = METHOD_LABELS.get(method, (method, None))
    return {"method": method, "resolution": res, "label": ours, "thesis_label": theirs,
            "primitives": label, "env_points": n_env,
            "mae_mm": float(np.abs(err).mean() * 1e3), "std_mm": float(err.std() * 1e3),
            "std_abs_mm": float(np.abs(err).std() * 1e3),
            "max_abs_mm": float(np.abs(err).max() * 1e3),
            "mean_signed_mm": float(err.mean() * 1e3), "time_ms": ms,
            "thesis": {"primitives": th[0], "mae_mm": th[1], "std_mm": th[2],
                       "time_ms": th[3]}}


def table_3_7(load: Callable[[int], Any], q_list: np.ndarray, resolutions: tuple[str, ...],
              passes: int, seed: int = 37_000, n_env: int | None = None,
              quick: bool = False) -> list[dict]:
    """Rows of Table 3.7 (see the module docstring); ``load(order)`` returns the
    :class:`~.robot.RobotRdf` of that order (None: no weights); ``q_list`` (C, nq) the
    configurations (errors pooled over them, times at the first); ``n_env`` overrides the
    resolution's number of environment points and ``quick`` fits the sphere sets on 300
    candidates and surface samples and the voxel grids at 4 cm (the quick smoke rows)."""
    rng = np.random.default_rng(seed)
    base = load(8)
    exact = RobotExact(base)
    n_max = max(RESOLUTIONS[r][2] for r in resolutions)
    kw = {"n_candidates": 300, "n_surface": 300} if quick else {}
    spheres = {n: bl.fit_sphere_set(exact.meshes[n], n_max, rng, exact.sdfs[n], **kw)
               for n in base.link_names}
    caps = [bl.fit_capsule(exact.meshes[n], rng).distance for n in base.link_names]
    # the voxel grids' coarse outer level (shared by the resolutions; quick: none)
    outer = {} if quick else {n: bl.VoxelSdf(exact.meshes[n], VOXEL_OUTER[0], VOXEL_OUTER[1],
                                             exact.sdfs[n]) for n in base.link_names}
    rows = []
    for res in resolutions:
        n_res, *_, order = RESOLUTIONS[res]
        n_env_res = n_env or n_res
        envs = [env_points(exact, q, n_env_res, rng) for q in q_list]
        models = _models(exact, res, rng, spheres, outer, 0.04 if quick else None)
        rdf = load(order)
        evals: dict[str, tuple[str, Callable]] = {
            m: (lab, (lambda q, p, v=v: _chamfer(base, q, v, p)) if m == "point_to_point"
                else (lambda q, p, v=v: _per_link_min(base, q, v, p)))
            for m, (lab, v) in models.items()}
        evals["segment_to_point"] = (f"{len(caps)} seg",
                                     lambda q, p: _per_link_min(base, q, caps, p))
        owner: dict[str, Any] = {}  # method -> the RobotRdf whose FK cache its timing clears
        if rdf is not None:
            evals["rdf_to_point"] = (f"N={order}", lambda q, p, r=rdf: r.distance(q, p)[0])
            owner["rdf_to_point"] = rdf
            if not quick:  # the exact far field beyond 1.5-3 cm (not in the thesis)
                rf = rdf.with_far_field()
                evals["rdf_far_field_to_point"] = (f"N={order} + far field",
                                                   lambda q, p, r=rf: r.distance(q, p)[0])
                owner["rdf_far_field_to_point"] = rf
        for method, (label, fn) in evals.items():
            err = np.concatenate([fn(q, p) - f for q, (p, f) in zip(q_list, envs,
                                                                     strict=True)])
            p0, r_own = envs[0][0], owner.get(method)

            def one(fn=fn, p0=p0, r=r_own) -> None:
                if r is not None:
                    r.clear_cache()
                fn(q_list[0], p0)

            rows.append(_row(method, res, label, n_env_res, err, best_ms(one, passes)))
    return rows


def thesis_tables(quick: bool, q_lo: np.ndarray, q_hi: np.ndarray, base: Any = None
                  ) -> dict[str, Any]:
    """Thesis Tables 3.6 and 3.7 of the Panda (see the module docstring); quick: one tiny row of
    Table 3.6 (order 8, 100 points) and of each Table 3.7 method (low resolution, 100
    environment points, one configuration). Configurations: the Panda's home and two
    uniform in [q_lo, q_hi] (7,) [rad]. ``base``: the order-8 spherical RobotRdf if already
    loaded (its ellipsoidal twin shares its weights)."""
    from ura import models

    from .errors import MissingWeightsError
    from .robot import RobotRdf

    loaded: dict = {}
    if base is not None:
        loaded[8, "sphere"] = base
        loaded[8, "ellipsoid"] = RobotRdf(base.robot_name, base.weights, base.tree,
                                          base.joint_names, "ellipsoid", base.tau,
                                          source=base.source)

    def load(order: int, projection: str = "sphere"):
        if (order, projection) not in loaded:
            try:
                loaded[order, projection] = RobotRdf.load("panda", order, train=False,
                                                          projection=projection)
            except MissingWeightsError:
                loaded[order, projection] = None
        return loaded[order, projection]

    q = np.array(models.robot_info("panda").q_home)
    qs = np.concatenate([q[None], np.random.default_rng(3700).uniform(q_lo, q_hi, (2, 7))])
    t0 = time.perf_counter()
    t36 = table_3_6(load, q, (8,) if quick else (8, 16),
                    (100,) if quick else (100, 1000, 10_000, 1_000_000), 1 if quick else 5)
    t1 = time.perf_counter()
    t37 = table_3_7(load, qs[:1] if quick else qs, ("L",) if quick else ("L", "M", "H"),
                    1 if quick else 5, n_env=100 if quick else None, quick=quick)
    thesis_only = [{"method": m, "resolution": r, "thesis_label": "Sphere-to-Sphere [11]",
                    "thesis": dict(zip(("primitives", "mae_mm", "std_mm", "time_ms"),
                                       THESIS_TABLE_3_7[m, r], strict=True)),
                    "note": "robot spheres against table spheres: not reproduced (our "
                            "environment is points)"}
                   for m in THESIS_ONLY for r in ("L", "M", "H")]
    return {"table_3_6": t36, "table_3_7": t37, "table_3_7_thesis_only": thesis_only,
            "table_3_6_s": t1 - t0,
            "table_3_7_s": time.perf_counter() - t1, "quick": quick,
            "table_3_7_configurations": len(qs[:1] if quick else qs),
            "note": ("errors against the exact signed distance of the repaired meshes "
                     "(libigl); the thesis's Table 3.7 references its densest Chamfer "
                     "model, ours the exact mesh distance (so our H point-to-point row has "
                     "an error of its own); our voxel row is a voxel SDF grid of the links, "
                     "the thesis's beside it its Sphere-to-Voxel method; times: ours best "
                     "of several passes on one thread of this CPU, the thesis's averages "
                     "on an RTX 4060 Ti GPU")}
