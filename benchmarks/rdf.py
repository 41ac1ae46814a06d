"""Benchmark ``rdf``: accuracy and speed of the Panda's Robotic Distance Function (Sec. 3.3).

Per Bernstein order N in {8, 12, 16} (those whose weights exist in models/rdf/):

* accuracy [mm]: |f_RDF - f_exact| against the exact signed distance of the repaired mesh
  each link was trained on (:class:`~ura.systems.rdf.meshes.MeshSdf`, closest triangle +
  winding-number sign), on fresh points (a seed the training never used) uniform in the band
  |f| <= 5 cm around each link (``*_near_mm``) and uniform in each link's bounding box grown
  by 10 cm (``*_uniform_mm``, includes the projected extension outside the training ball);
* error by band and sign (issue 20): on held-out points this benchmark samples itself
  (:func:`ura.systems.rdf.accuracy.sample_heldout`: uniform in each link's box grown by
  40 cm plus normal offsets of surface points per band of true distance, inside points
  included; not the training sampler's distribution), per band of TRUE distance (inside;
  0-1, 1-3, 3-10, 10-40 cm) the mean, p95, p99 and max of |f - f_exact| and the max
  overestimate max(f - f_exact, 0) (``bands``, per link in ``bands_by_link``; ``near_0_3cm``
  the goals' near-surface band), where the tails sit (``tails``: per link, sharp vs smooth
  closest feature, normalised radius |x| of the point), the stored one-sided margins
  (``margin_mm``, :mod:`ura.systems.rdf.margins`) and, on fresh near-surface points (a seed
  the calibration never used), their coverage and the largest overestimate left
  (``conservative_max_overestimate_mm``; ``conservative_bands``: the held-out bands of
  f - delta_l), and the issue's goals met or missed (``goals``); the same with the exact
  far field (``far_field``: ``RobotRdf.with_far_field``, its own calibrated margins, its
  query and link_minima times paired with the plain field's).
  The held-out points and their exact distances are shared by the orders;
* time of ``RobotRdf.query`` for one configuration and 1000 workspace points, value and
  gradient (``query_ms``), of the culled ``link_minima`` on 5000 points (~200 near the
  robot), of the multi-configuration batch (40 configurations x (40 points per link + 100
  environment points)) and of ten times as many configurations;
* the baseline in the same run: Drake's ``QueryObject.ComputeSignedDistanceToPoint`` on the
  same points, for a plant whose only proximity geometries are the same repaired meshes,
  registered as ``Mesh`` (Drake's exact triangle-mesh distance) where Drake accepts them and
  as ``Convex`` (their convex hulls) where its mesh query refuses them ("very sharp edge"
  after simplification; ``drake_shapes`` lists which). The single-configuration query is
  timed on the same 1000 points for both, interleaved in the same run (best of the Drake
  passes vs best of the RDF passes); the batch time is measured on a subset of the
  configurations and scaled per configuration (``drake_batch_note``);
* CP compression (Sec. 3.3.11, Table 3.8): per rank, the relative field error (RMS of
  f_CP - f over RMS of f on the near-surface points) and the speed-up over the full basis of
  the link-field evaluation (value + gradient on the points in each link's frame, what
  Table 3.8 times: ``field_speedup_vs_full``) and of the whole ``query`` (FK, transforms and
  reductions included: ``speedup_vs_full``). Target: rank 16 >= 2x faster with relative
  error < 1e-2 (``cp16_meets_target`` on the field evaluation, ``cp16_query_meets_target``
  on the query; ``cp_target_met_at_some_rank``: whether any rank below the error target is
  >= 2x). The
  reported CP is fitted for the field (``RobotRdf.compress(rank=R)``: Gram-metric ALS and a
  refit on the training distribution, see :mod:`ura.systems.rdf.cp`); the thesis's weight
  fit (Eq. 3.82) on the same points is in the ``*_eq382`` columns.

Times are wall-clock best-of-several on one thread (set OMP_NUM_THREADS=1 for one-core
numbers); speed-ups are ratios measured in the same run. ``quick=True``: N = 8 only, fewer
points and passes, no 10x batch (< 60 s), and one tiny row of each thesis table.

``tables=True`` (``ura bench rdf --tables``): thesis Tables 3.6 (spherical vs ellipsoidal
extension, orders 8 and 16, 1e2-1e6 random points) and 3.7 (RDF vs Chamfer points, fitted
inscribed sphere sets, exact-SDF voxel grids and fitted capsules at low / medium / high
resolution against the exact mesh distance), our values beside the thesis's, instead of the
timing run (:mod:`ura.systems.rdf.tables`; with ``quick``: the tiny rows only).
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ura.benchmarks.rdf_drake import DrakeBaseline  # also imported from here by bench ca
from ura.systems.rdf.tables import best_ms as _best_ms

ORDERS = (8, 12, 16)
TARGET_MAE_MM = {8: 8.0, 12: 6.0, 16: 4.0}
Q_LO = np.array([-2.8, -1.7, -2.8, -3.0, -2.8, 0.0, -2.8])
Q_HI = np.array([2.8, 1.7, 2.8, -0.1, 2.8, 3.7, 2.8])
WORKSPACE = (np.array([-0.8, -0.8, -0.1]), np.array([0.8, 0.8, 1.2]))  # [m]


def _paired_best_ms(fa: Callable[[], Any], fb: Callable[[], Any], passes: int
                    ) -> tuple[float, float]:
    """Best-of wall-clock [ms] of fa and of fb, run alternately ``passes`` times each."""
    fa()
    fb()
    ba = bb = np.inf
    for _ in range(passes):
        t = time.perf_counter()
        fa()
        ba = min(ba, time.perf_counter() - t)
        t = time.perf_counter()
        fb()
        bb = min(bb, time.perf_counter() - t)
    return ba * 1e3, bb * 1e3


def _accuracy(rdf, n_near: int, n_uniform: int, seed: int) -> dict[str, float]:
    from ura.systems.rdf.meshes import MeshSdf
    from ura.systems.rdf.training import band_samples

    rng = np.random.default_rng(seed)
    near, uni = [], []
    for name in rdf.link_names:
        mesh = rdf.link_mesh(name)
        sdf = MeshSdf(mesh)
        p, f = band_samples(mesh, sdf, 0.05, n_near, rng)
        near.append(np.abs(rdf.link_sdf(name, p)[0] - f))
        lo, hi = mesh.bounds[0] - 0.1, mesh.bounds[1] + 0.1
        pu = rng.uniform(lo, hi, (n_uniform, 3))
        uni.append(np.abs(rdf.link_sdf(name, pu)[0] - sdf(pu)))
    a, b = np.concatenate(near), np.concatenate(uni)
    return {"mae_near_mm": float(a.mean() * 1e3), "max_near_mm": float(a.max() * 1e3),
            "mae_uniform_mm": float(b.mean() * 1e3), "max_uniform_mm": float(b.max() * 1e3),
            "near_points": int(len(a)), "uniform_points": int(len(b))}


HELDOUT_SEED = 31_000  # + link index: held-out points (never the training's or margins' seed)
FRESH_SEED = 52_000  # + link index: fresh near-surface points of the margin check
GOALS = {"near_mean_mm": 1.0, "near_p99_mm": 5.0, "near_max_mm": 8.0,
         "far_max_relative_error": 0.05, "conservative_max_overestimate_mm": 0.5,
         "max_margin_mm": 3.0}


def _heldout(rdf, name: str, li: int, cache: dict, quick: bool) -> dict:
    """Held-out and fresh near-surface points of link ``name`` with their exact distances,
    cached by the repaired mesh (the same for every order trained on it)."""
    from ura.systems.rdf import accuracy as acc
    from ura.systems.rdf.meshes import MeshSdf

    i = rdf.weights.links[name][0]
    key = (name, rdf.weights.meshes[i].repaired_hash)
    if key not in cache:
        n_band, n_box, n_fresh = (600, 600, 3000) if quick else (20000, 20000, 100000)
        mesh = rdf.link_mesh(name)
        sdf = MeshSdf(mesh)
        h = acc.sample_heldout(mesh, sdf, n_band, n_box, np.random.default_rng(HELDOUT_SEED + li))
        fresh = acc.near_surface_points(mesh, sdf, n_fresh,
                                        np.random.default_rng(FRESH_SEED + li))
        cache[key] = {"held": h, "fresh": fresh, "sharp": acc.sharp_faces(mesh)[h.tri]}
    return cache[key]


def _radius(rdf, name: str, p_L: np.ndarray) -> np.ndarray:
    """|x| (P,): the normalised radius (Eq. 3.35) of link-frame points p_L (P, 3) [m]."""
    i, x_lm = rdf.weights.links[name]
    norm = rdf.weights.meshes[i].model.normalisation
    return np.linalg.norm(norm.normalise((p_L - x_lm[:3, 3]) @ x_lm[:3, :3]), axis=1)


def _conservative(rdf, fresh: dict) -> dict[str, Any]:
    """The stored margins and, on the fresh near-surface points, their coverage and the
    largest overestimate left after subtracting them."""
    margins = rdf.margins
    if margins is None:
        return {"margin_mm": None, "conservative_max_overestimate_mm": None,
                "margin_note": "no margins stored for these weights"}
    cov, left = {}, {}
    for name, (p, f) in fresh.items():
        ec = rdf.link_sdf(name, p)[0] - margins[name] - f
        cov[name] = float(np.mean(ec <= 0))
        left[name] = float(max(ec.max(), 0.0) * 1e3)
    rec = rdf.link_metrics(rdf.link_names[0]).get("safety_margin", {})
    return {"margin_mm": {n: m * 1e3 for n, m in margins.items()},
            "margin_coverage": cov, "conservative_max_overestimate_by_link_mm": left,
            "conservative_max_overestimate_mm": max(left.values()),
            "fresh_points_per_link": int(len(next(iter(fresh.values()))[1])),
            "margin_rule": {k: rec.get(k) for k in ("coverage", "confidence", "excess_m",
                                                     "n", "band_m")}}


def _banded(rdf, cache: dict, quick: bool) -> dict[str, Any]:
    """The banded, signed error table, tails, margins and goals (see the module docstring)."""
    from ura.systems.rdf.accuracy import band_table, tails_report

    keys = ("e", "f", "r", "sharp", "link")
    rows: dict[str, list] = {k: [] for k in keys}
    by_link, fresh = {}, {}
    for li, name in enumerate(rdf.link_names):
        d = _heldout(rdf, name, li, cache, quick)
        h = d["held"]
        e = rdf.link_sdf(name, h.p)[0] - h.f
        by_link[name] = band_table(e, h.f)
        for k, v in zip(keys, (e, h.f, _radius(rdf, name, h.p), d["sharp"],
                               np.full(len(e), li)), strict=True):
            rows[k].append(v)
        fresh[name] = (d["fresh"].p, d["fresh"].f)
    cat = {k: np.concatenate(v) for k, v in rows.items()}
    e, f = cat["e"], cat["f"]
    res: dict[str, Any] = {"bands": band_table(e, f), "bands_by_link": by_link,
                           "heldout_points": int(len(e))}
    near = (f > 0) & (f <= 0.03)
    a = np.abs(e[near]) * 1e3
    res["near_0_3cm"] = {"points": int(near.sum()), "mean_mm": float(a.mean()),
                         "p95_mm": float(np.percentile(a, 95)),
                         "p99_mm": float(np.percentile(a, 99)), "max_mm": float(a.max()),
                         "max_overestimate_mm": float(max(e[near].max(), 0.0) * 1e3)}
    far = (f > 0.03) & (f <= 0.40)
    res["far_3_40cm_max_relative_error"] = float(np.max(np.abs(e[far]) / f[far]))
    res["tails"] = tails_report(cat, rdf.link_names)
    res.update(_conservative(rdf, fresh))
    if rdf.margins is not None:  # the held-out bands of f - delta_l (the dangerous side left)
        delta = np.array([rdf.margins[n] for n in rdf.link_names])
        res["conservative_bands"] = band_table(e - delta[cat["link"]], f)
    vals = {"near_mean_mm": res["near_0_3cm"]["mean_mm"],
            "near_p99_mm": res["near_0_3cm"]["p99_mm"],
            "near_max_mm": res["near_0_3cm"]["max_mm"],
            "far_max_relative_error": res["far_3_40cm_max_relative_error"],
            "conservative_max_overestimate_mm": res["conservative_max_overestimate_mm"],
            "max_margin_mm": (max(res["margin_mm"].values()) if res["margin_mm"] else None)}
    res["goals"] = {k: {"value": v, "goal": GOALS[k], "met": v is not None and v <= GOALS[k]}
                    for k, v in vals.items()}
    return res


def _conservative_far(rf: Any, heldout: dict, quick: bool) -> dict[str, Any]:
    """The one-sided far field (issue 20, B1: ``RobotRdf.far_margins``,
    :func:`ura.systems.rdf.farfield.conservative_shift`) on the held-out points 3-40 cm from
    each link: the largest overestimate [mm] and the overestimated fraction before and after
    the correction, and the mean underestimate [mm] it costs (vs the near margin alone)."""
    from ura.systems.rdf.farfield import conservative_shift

    e, ec, ek = [], [], []
    for li, name in enumerate(rf.link_names):
        h = _heldout(rf, name, li, heldout, quick)["held"]
        sel = (h.f > 0.03) & (h.f <= 0.40)
        f, fe = rf.link_sdf(name, h.p[sel])[0], h.f[sel]
        dn = rf.margins[name]
        e.append(f - fe)
        ec.append(conservative_shift(f, dn, rf.far_margins[name])[0] - fe)
        ek.append(f - dn - fe)
    e, ec, ek = (np.concatenate(v) for v in (e, ec, ek))
    return {"far_margin_mm": {n: m * 1e3 for n, m in rf.far_margins.items()},
            "far_3_40cm_overestimated_fraction": float(np.mean(e > 0)),
            "far_3_40cm_max_overestimate_mm": float(max(e.max(), 0.0) * 1e3),
            "conservative_far_3_40cm_overestimated_fraction": float(np.mean(ec > 0)),
            "conservative_far_3_40cm_max_overestimate_mm": float(max(ec.max(), 0.0) * 1e3),
            "conservative_far_3_40cm_mean_underestimate_mm": float(-ec.mean() * 1e3),
            "near_margin_only_3_40cm_mean_underestimate_mm": float(-ek.mean() * 1e3)}


def _far_field(rdf: Any, heldout: dict, quick: bool, q: np.ndarray, p: np.ndarray,
               passes: int) -> dict[str, Any]:
    """The exact far field (:mod:`ura.systems.rdf.farfield`, ``RobotRdf.with_far_field``):
    its banded errors, goals and margins (calibrated for it like the stored ones: 1e5
    near-surface points per mesh, plus the one-sided far margins on 5e4 points 3-40 cm per
    mesh, :func:`_conservative_far`; quick: a coarse 7 x 7 x 10 table, not cached, and no
    margins)
    on the same held-out points, and its query / link_minima times paired with the plain
    field's in the same run."""
    from ura.systems.rdf.margins import CALIBRATION_POINTS

    t0 = time.perf_counter()
    grid, radii = (7, 10) if quick else (33, 80)
    rf = rdf.with_far_field(grid, radii, cache=not quick)
    res: dict[str, Any] = {"grid": grid, "radii": radii,
                           "build_or_load_s": time.perf_counter() - t0}
    if not quick:
        t0 = time.perf_counter()
        rf.calibrate_margins(n=CALIBRATION_POINTS)
        res["calibration_s"] = time.perf_counter() - t0
    b = _banded(rf, heldout, quick)
    for k in ("bands", "near_0_3cm", "far_3_40cm_max_relative_error", "margin_mm",
              "conservative_max_overestimate_mm", "goals"):
        res[k] = b[k]
    res["far_by_radius"] = b["tails"]["far_by_radius"]
    if rf.far_margins is not None:
        res.update(_conservative_far(rf, heldout, quick))

    def timed(r: Any, fn: Callable[[Any], Any]) -> Callable[[], None]:
        def run() -> None:
            r.clear_cache()
            fn(r)
        return run

    def qry(r: Any) -> Any:
        return r.query(q, p)

    res["query_ms"], res["plain_query_ms"] = _paired_best_ms(timed(rf, qry), timed(rdf, qry),
                                                             passes)
    res["query_time_ratio_vs_plain"] = res["query_ms"] / res["plain_query_ms"]
    cloud = _minima_cloud(rdf, q, np.random.default_rng(77), 5000, 200)

    def mins(r: Any) -> Any:
        return r.link_minima(q, cloud, 0.1)

    res["link_minima_5000_ms"], res["plain_link_minima_5000_ms"] = _paired_best_ms(
        timed(rf, mins), timed(rdf, mins), passes * 3)
    res["link_minima_time_ratio_vs_plain"] = (res["link_minima_5000_ms"]
                                              / res["plain_link_minima_5000_ms"])
    return res


def _batch_points(rdf, qs: np.ndarray, rng: np.random.Generator, per_link: int = 40,
                  n_env: int = 100) -> np.ndarray:
    """40 surface points per link at the first configuration plus environment points."""
    pts = []
    for x, name in zip(rdf.link_poses(qs[0]), rdf.link_names, strict=True):
        s = rdf.link_mesh(name).sample(per_link, seed=int(rng.integers(1 << 30)))
        pts.append(s @ x[:3, :3].T + x[:3, 3])
    pts.append(rng.uniform(*WORKSPACE, (n_env, 3)))
    return np.concatenate(pts)


def _minima_cloud(rdf, q: np.ndarray, rng: np.random.Generator, n: int, near: int
                  ) -> np.ndarray:
    env = rng.uniform([-1.5, -1.5, -0.1], [1.5, 1.5, 1.5], (n - near, 3))
    per = near // len(rdf.link_names) + 1
    pts = []
    for x, name in zip(rdf.link_poses(q), rdf.link_names, strict=True):
        s = rdf.link_mesh(name).sample(per, seed=int(rng.integers(1 << 30)))
        s = s + rng.normal(scale=0.03, size=s.shape)
        pts.append(s @ x[:3, :3].T + x[:3, 3])
    return np.concatenate([env, np.concatenate(pts)[:near]])


def _cp_table(rdf, q: np.ndarray, p: np.ndarray, ranks: list[int], passes: int
              ) -> list[dict[str, float]]:
    """Per rank: the field-fitted CP (``RobotRdf.compress(rank=R)``, the reported error) and
    the thesis's weight fit (Eq. 3.82, ``*_eq382``) on the same points; one timing per rank
    (the evaluation cost depends on the rank only)."""
    from ura.systems.rdf.cp import cp_als
    from ura.systems.rdf.robot import RobotRdf

    d_full = rdf.query(q, p).distance
    # Table 3.8's measurement: the link fields alone (value + gradient) on the points in each
    # link's mesh frame, flat (link, point) pairs (no kinematics, transforms or reductions)
    x_wm = rdf.link_poses(q) @ rdf.X_LM  # (L, 4, 4)
    link = np.repeat(np.arange(len(x_wm)), len(p))
    p_m = np.concatenate([(p - x[:3, 3]) @ x[:3, :3] for x in x_wm])

    def field_fn(r) -> Callable[[], Any]:
        return lambda: r.link_fields(link, p_m)

    def query_fn(r) -> Callable[[], Any]:
        def run() -> None:
            r.clear_cache()
            r.query(q, p)
        return run

    np.testing.assert_allclose(rdf.link_fields(link, p_m)[0], d_full.ravel(), atol=1e-9)

    def rel_err(d: np.ndarray) -> float:
        return float(np.sqrt(np.mean((d - d_full) ** 2) / np.mean(d_full**2)))

    rows = []
    for r in ranks:
        t0 = time.process_time()
        cp = rdf.compress(rank=r)
        fit_s = time.process_time() - t0
        d_cp = cp.query(q, p).distance
        fields = {i: cp_als(m.model.weights, r) for i, m in enumerate(rdf.weights.meshes)}
        thesis = RobotRdf(rdf.robot_name, rdf.weights, rdf.tree, rdf.joint_names,
                          rdf.projection, rdf.tau, fields, rdf.source)
        d_th = thesis.query(q, p).distance
        w_rel = float(np.mean([np.linalg.norm(f.full() - m.model.weights)
                               / np.linalg.norm(m.model.weights)
                               for f, m in zip(fields.values(), rdf.weights.meshes,
                                               strict=True)]))

        # full and CP timed alternately (best of each over the same window), so a load
        # change on the machine hits both sides of the ratio
        full_q, ms = _paired_best_ms(query_fn(rdf), query_fn(cp), passes)
        field_full_ms, f_ms = _paired_best_ms(field_fn(rdf), field_fn(cp), 2 * passes)
        rows.append({"rank": r, "relative_error": rel_err(d_cp),
                     "max_abs_error_mm": float(np.abs(d_cp - d_full).max() * 1e3),
                     "relative_error_eq382": rel_err(d_th),
                     "max_abs_error_eq382_mm": float(np.abs(d_th - d_full).max() * 1e3),
                     "relative_weight_error_eq382": w_rel, "fit_s": fit_s,
                     "query_ms": ms, "full_query_ms": full_q, "speedup_vs_full": full_q / ms,
                     "field_ms": f_ms, "field_full_ms": field_full_ms,
                     "field_speedup_vs_full": field_full_ms / f_ms})
    return rows


def _batch_rows(rdf: Any, drake: DrakeBaseline, rng: np.random.Generator, passes: int,
                quick: bool) -> dict[str, Any]:
    """Multi-configuration batch query vs Drake on random configurations of the batch."""
    res: dict[str, Any] = {}
    # multi-configuration batch
    qs = rng.uniform(Q_LO, Q_HI, (40, 7))
    pb = _batch_points(rdf, qs, rng)
    res["batch_configurations"], res["batch_points"] = len(qs), len(pb)
    res["batch_ms"] = _best_ms(lambda: rdf.query(qs, pb), max(2, passes // 2))
    # Drake on a random subset of the configurations (the points were sampled on the
    # surfaces at configuration 0, so the first ones are not representative), scaled
    n_dc = 2 if quick else 4
    timed = np.sort(rng.choice(len(qs), n_dc, replace=False))
    t = time.perf_counter()
    for c in timed:
        drake.query(qs[c], pb)
    res["drake_batch_ms"] = (time.perf_counter() - t) * 1e3 * len(qs) / n_dc
    res["drake_batch_configurations_timed"] = [int(c) for c in timed]
    res["drake_batch_note"] = (f"wall time on {n_dc} random configurations of {len(qs)} "
                               "(one pass each), scaled per configuration")
    res["batch_speedup_vs_drake"] = res["drake_batch_ms"] / res["batch_ms"]
    if not quick:
        qs10 = rng.uniform(Q_LO, Q_HI, (400, 7))
        res["batch10_configurations"] = len(qs10)
        res["batch10_ms"] = _best_ms(lambda: rdf.query(qs10, pb), 1)
        res["batch10_speedup_vs_drake"] = 10 * res["drake_batch_ms"] / res["batch10_ms"]
    return res


def _cp_rows(rdf: Any, q: np.ndarray, rng: np.random.Generator, passes: int,
             quick: bool) -> dict[str, Any]:
    """CP rank vs error vs speed (Table 3.8) on near-surface points, and the targets."""
    res: dict[str, Any] = {}
    pn = _batch_points(rdf, q[None], rng, per_link=90, n_env=10)
    pn = pn + rng.normal(scale=0.02, size=pn.shape)

    def full_q() -> None:
        rdf.clear_cache()
        rdf.query(q, pn)

    full_ms = _best_ms(full_q, passes)
    res["cp_full_query_ms"] = full_ms
    res["cp"] = _cp_table(rdf, q, pn, [8, 16] if quick else [4, 8, 16, 24, 32], passes)
    r16 = next(r for r in res["cp"] if r["rank"] == 16)
    # Table 3.8 compares the field evaluation (its speed-up column); the whole query (FK,
    # transforms, extension, reductions: the same cost for both) is in speedup_vs_full
    res["cp16_meets_target"] = bool(r16["field_speedup_vs_full"] >= 2
                                    and r16["relative_error"] < 1e-2)
    res["cp16_query_meets_target"] = bool(r16["speedup_vs_full"] >= 2
                                          and r16["relative_error"] < 1e-2)
    # the smallest rank below the error target and whether it is >= 2x faster
    ok = [r for r in res["cp"] if r["relative_error"] < 1e-2]
    res["cp_smallest_rank_below_1e-2"] = ok[0]["rank"] if ok else None
    res["cp_target_met_at_some_rank"] = any(r["field_speedup_vs_full"] >= 2 for r in ok)
    return res


def _order(order: int, quick: bool, drake_cache: dict, heldout: dict) -> dict[str, Any]:
    from ura import models
    from ura.systems.rdf import MissingWeightsError, RobotRdf

    try:
        rdf = RobotRdf.load("panda", order, train=False)
    except MissingWeightsError as e:
        return {"missing": str(e)}
    drake_cache[f"rdf{order}"] = rdf
    rng = np.random.default_rng(1000 + order)
    res: dict[str, Any] = {"order": order, "links": len(rdf.link_names)}
    res.update(_accuracy(rdf, 300 if quick else 2000, 200 if quick else 1000, 7000 + order))
    res["target_mae_near_mm"] = TARGET_MAE_MM[order]
    res["meets_accuracy_target"] = res["mae_near_mm"] < TARGET_MAE_MM[order]
    res.update(_banded(rdf, heldout, quick))
    passes = 3 if quick else 7
    q = np.array(models.robot_info("panda").q_home)
    p = rng.uniform(*WORKSPACE, (1000, 3))

    def one() -> None:
        rdf.clear_cache()
        rdf.query(q, p)

    res["query_points"] = len(p)
    key = "drake"
    if key not in drake_cache:
        drake_cache[key] = DrakeBaseline(rdf)
    drake = drake_cache[key]
    # RDF and Drake on the same points in the same run, interleaved (RDF best-of-`passes`
    # around each Drake pass), so a load change on the machine hits both
    rdf_ms, drake_runs = [], []
    dd = None
    for _ in range(1 if quick else 2):
        rdf_ms.append(_best_ms(one, passes))
        t = time.perf_counter()
        dd = drake.query(q, p)
        drake_runs.append((time.perf_counter() - t) * 1e3)
    rdf_ms.append(_best_ms(one, passes))
    res["query_ms"] = float(min(rdf_ms))
    if rdf.margins is not None:
        def one_c() -> None:
            rdf.clear_cache()
            rdf.query(q, p, conservative=True)

        res["query_conservative_ms"] = _best_ms(one_c, passes)
    res["query_ms_median_of_bests"] = float(np.median(rdf_ms))
    drake_ms = float(min(drake_runs))
    n_d = len(p)
    res["drake_query_ms"] = drake_ms
    res["drake_query_runs_ms"] = drake_runs
    res["drake_points_timed"] = n_d
    res["drake_geometries"] = drake.n_geometries
    res["drake_shapes"] = drake.shapes
    res["speedup_vs_drake"] = drake_ms / res["query_ms"]
    # Drake measures the convex hulls: where the point is outside the hull, both agree roughly
    d_rdf = rdf.query(q, p[:n_d]).min_distance[0]
    res["median_abs_diff_to_drake_mm"] = float(np.median(np.abs(d_rdf - dd.min(axis=0))) * 1e3)
    # culled per-link minima (CA task): 5000 and 20000 points, ~200 near the robot
    for n in (5000, 20000):
        cloud = _minima_cloud(rdf, q, rng, n, 200)

        def mins(cloud=cloud) -> None:
            rdf.clear_cache()
            rdf.link_minima(q, cloud, 0.1)

        res[f"link_minima_{n}_ms"] = _best_ms(mins, passes * 3)
        if rdf.margins is not None:
            def mins_c(cloud=cloud) -> None:
                rdf.clear_cache()
                rdf.link_minima(q, cloud, 0.1, conservative=True)

            res[f"link_minima_{n}_conservative_ms"] = _best_ms(mins_c, passes * 3)
    res["far_field"] = _far_field(rdf, heldout, quick, q, p, passes)
    res.update(_batch_rows(rdf, drake, rng, passes, quick))
    res.update(_cp_rows(rdf, q, rng, passes, quick))
    res["meets_speed_target"] = res["speedup_vs_drake"] >= 100
    return res


def _tables(quick: bool, base: Any = None) -> dict[str, Any]:
    from ura.systems.rdf.tables import thesis_tables

    return thesis_tables(quick, Q_LO, Q_HI, base)


def run(quick: bool = False, tables: bool = False) -> dict[str, Any]:
    """Run the benchmark (see the module docstring); returns a JSON-able dict."""
    t0 = time.perf_counter()
    if tables:
        return {"benchmark": "rdf", "quick": quick, "robot": "panda",
                "tables": _tables(quick), "seconds": time.perf_counter() - t0}
    orders = (8,) if quick else ORDERS
    cache: dict = {}
    heldout: dict = {}
    out: dict[str, Any] = {
        "benchmark": "rdf", "quick": quick, "robot": "panda",
        "machine": {"python": platform.python_version(), "processor": platform.processor(),
                    "omp_num_threads": os.environ.get("OMP_NUM_THREADS")},
        "orders": {},
    }
    for n in orders:
        out["orders"][str(n)] = _order(n, quick, cache, heldout)
    # which orders meet each of the targets (the per-order flags, gathered)
    done = {k: v for k, v in out["orders"].items() if "missing" not in v}
    out["targets"] = {
        "accuracy_orders": [int(k) for k, v in done.items() if v["meets_accuracy_target"]],
        "speedup_100x_orders": [int(k) for k, v in done.items() if v["meets_speed_target"]],
        "cp16_orders": [int(k) for k, v in done.items() if v["cp16_meets_target"]],
        "cp16_query_orders": [int(k) for k, v in done.items() if v["cp16_query_meets_target"]],
    }
    if quick:  # the thesis tables' smoke rows
        out["tables"] = _tables(True, cache.get("rdf8"))
    out["seconds"] = time.perf_counter() - t0
    return out


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys

    print(json.dumps(run(quick="--quick" in sys.argv, tables="--tables" in sys.argv), indent=1))
