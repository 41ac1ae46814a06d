"""Report of ``harness_assembly`` from its logs: per-operation outcomes (JSON) and the PNG of
the board (thesis Sec. 1.2.5, Fig. 1.9-1.10)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ura.systems.cells.harness_plan import INDICATOR_STOP, PUSH_DEPTH
from ura.systems.cells.harness_world import (
    MISSED,
    ON_TAB,
    PUSH_FINGER_HALF,
    PUSH_TOL,
    SEATED,
    SLIP_FORCE,
)

from ..app import AppDiagram, Logs

TAPE_TOL = 0.002  # [m] the gun within 2 mm of its frame
TAPE_ANGLE_TOL = math.radians(3.0)  # [rad] its working axis within 3 deg of the planned one
_STATUS = {SEATED: "seated", ON_TAB: "on_tab", MISSED: "missed"}


def _last(data: Logs, key: str) -> np.ndarray:
    rows = data.get(key)
    return rows[-1] if rows is not None and rows.shape[0] else np.zeros(0)


def _tracking(data: Logs, arm: str, window: tuple[float, float]) -> float:
    t = data["time"]
    sel = (t >= window[0]) & (t < window[1])
    if not sel.any():
        return float("nan")
    e = np.linalg.norm(data[f"{arm}.tcp"][sel] - data[f"{arm}.tcp_reference"][sel], axis=1)
    return float(e.max())


def _insert(L, x, stops, k: int, k_tactile: float) -> dict[str, Any]:
    s, _, peak, locked, slipped = L.insert(x, L.inserts.index(k))
    out = {"pull_depth_mm": round(1e3 * s, 3), "peak_force_N": round(float(peak), 2),
           "peak_indicator_mm": round(1e3 * peak / k_tactile, 4),
           "stopped_on_indicator": bool(np.isfinite(stops[k]))}
    if slipped > 0.5:
        out["outcome"] = f"failed: the grasp slipped (force over {SLIP_FORCE:.0f} N)"
    elif not np.isfinite(stops[k]):
        out["outcome"] = (f"failed: the tactile indicator never passed "
                          f"{INDICATOR_STOP * 1e3:.1f} mm during the pull")
    elif locked < 0.5:
        out["outcome"] = f"failed: not locked (pulled {1e3 * s:.1f} mm)"
    else:
        out["outcome"] = "ok"
    return out


def _push(L, x, clip: str, c) -> dict[str, Any]:
    """The lowest point of the pushes at ``clip`` (world = actual clip frame) and the verdict:
    past the tab, or stopped on a side wall (the finger at the wall's y), or not deep enough."""
    z, _, y = L.clip(x, L.clips.index(clip))
    out: dict[str, Any] = {"lowest_z_mm": round(1e3 * z, 2) if math.isfinite(z) else None,
                           "side_y_mm": round(1e3 * y, 2) if math.isfinite(z) else None}
    if z <= -PUSH_DEPTH + PUSH_TOL:
        out["outcome"] = "ok"
    elif math.isfinite(z) and c.width / 2 - PUSH_FINGER_HALF < abs(y) < (
            c.width / 2 + c.wall + PUSH_FINGER_HALF):
        out["outcome"] = (f"failed: the finger came down on the clip's side wall (y "
                          f"{1e3 * y:.1f} mm in the clip frame; the wall spans "
                          f"{1e3 * c.width / 2:.0f}-{1e3 * (c.width / 2 + c.wall):.0f} mm)")
    else:
        out["outcome"] = (f"failed: the push did not pass the tab (lowest z "
                          f"{1e3 * z:.1f} mm in the clip frame)")
    return out


def _route(L, x, k: int) -> dict[str, Any]:
    clips, reasons = {}, []
    for j, ps in enumerate(L.passes):
        if ps.op != k:
            continue
        _, status, y, z, crossed = L.pass_(x, j)
        if crossed < 0.5:
            clips[ps.clip] = {"status": "not_reached"}
            reasons.append(f"clip {ps.clip} never reached")
            continue
        clips[ps.clip] = {"status": _STATUS.get(status, "?"), "y_mm": round(1e3 * y, 2),
                          "z_mm": round(1e3 * z, 2)}
        if status == MISSED:
            reasons.append(f"missed clip {ps.clip} (TCP at y {1e3 * y:.1f} mm, z "
                           f"{1e3 * z:.1f} mm in the clip frame: outside the entry)")
    out = {"clips": clips}
    out["outcome"] = "ok" if not reasons else "failed: " + "; ".join(reasons)
    return out


def harness_metrics(app: AppDiagram, data: Logs) -> dict[str, Any]:
    """Per operation ``outcome``, the inspections, ``completed`` (module docstring)."""
    ex = app.extras
    world, plans, sched = ex["world"], ex["plans"], ex["schedule"]
    L = world.layout
    x, stops = _last(data, "world"), _last(data, "pull_stops")
    out: dict[str, Any] = {"config": ex["config"].source, "operations_run": len(plans),
                           "schedule_s": round(sched.t_final, 2),
                           "aux_arm_role": "tapes (the spot-taping gun at each tape operation) "
                                           "and parks; it does not hold the harness (asked "
                                           "for by the issue: not done)",
                           "tactile_indicator": {
                               "k_N_per_mm": round(world.k_tactile * 1e-3, 2),
                               "stop_force_N": round(world.k_tactile * INDICATOR_STOP, 2),
                               "source": "2 k_shear of PadShearModel with the connector_pull "
                                         "bench's pad inputs (a prediction, not fitted); the "
                                         "indicator is the modelled force / k, not a sensor"}}
    if x.size == 0:
        return out
    ops = []
    t_end = float(data["time"][-1])
    for p in plans:
        window = sched.op_window(p.index)
        err = _tracking(data, p.arm, window)
        rec: dict[str, Any] = {"index": p.index, "op": p.op.op, "arm": p.arm,
                               "max_tracking_error_mm": round(1e3 * err, 3)
                               if math.isfinite(err) else None}
        if window[1] > t_end + 1e-9:
            rec["outcome"] = (f"failed: not run to its end (it ends at {window[1]:.1f} s, the "
                              f"run at {t_end:.1f} s)")
        elif p.op.op == "insert":
            rec.update({"branch": p.op.branch, "holder": p.info["holder"]})
            rec.update(_insert(L, x, stops, p.index, world.k_tactile))
        elif p.op.op == "route":
            rec["branch"] = p.op.branch
            # the wires as the route left them (a later push may seat them)
            k = min(int(np.searchsorted(data["time"], window[1])), len(data["time"]) - 1)
            rec.update(_route(L, data["world"][k], p.index))
        elif p.op.op == "push":
            rec.update({"clip": p.op.clip, **_push(L, x, p.op.clip, world.c)})
        else:
            d, ang = L.tape(x, L.tapes.index(p.index))
            deg = math.degrees(ang) if math.isfinite(ang) else None
            rec.update({"clip": p.op.clip, "gun_frame_error_mm": round(1e3 * d, 3)
                        if math.isfinite(d) else None,
                        "gun_axis_error_deg": round(deg, 3) if deg is not None else None})
            if not d <= TAPE_TOL:
                rec["outcome"] = f"failed: the gun stayed {1e3 * d:.1f} mm from its frame"
            elif not ang <= TAPE_ANGLE_TOL:
                rec["outcome"] = (f"failed: the gun reached its frame turned {deg:.1f} deg off "
                                  "its working axis")
            else:
                rec["outcome"] = "ok"
        ops.append(rec)
    probs = _last(data, "inspection")
    nc = len(L.clips)
    first, final = probs[:nc], probs[nc:]
    failed_first = [c for c, p in zip(L.clips, first, strict=True) if np.isfinite(p) and p < 0.5]
    corrected = failed_first[: len(sched.slot_t0)]
    out["corrective_push_results"] = {c: _push(L, x, c, world.c) for c in corrected}
    out.update({
        "operations": ops,
        "inspection": {c: {"first": round(float(a), 3) if np.isfinite(a) else None,
                           "final": round(float(b), 3) if np.isfinite(b) else None}
                       for c, a, b in zip(L.clips, first, final, strict=True)
                       if np.isfinite(a) or np.isfinite(b)},
        "corrective_pushes": corrected,
        "clips_failed_final": [c for c, p in zip(L.clips, final, strict=True)
                               if np.isfinite(p) and p < 0.5],
    })
    out["completed"] = bool(all(o["outcome"] == "ok" for o in ops)
                            and t_end + 1e-9 >= sched.t_final - 0.25
                            and not out["clips_failed_final"])
    return out


def plot_harness(app: AppDiagram, path: Path, data: Logs, title: str) -> Path:
    """Top view of the board: holders, clips (coloured by the final inspection), the planned
    and the measured TCP paths; below, the wire force on the connector pull."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    ex = app.extras
    cfg, frames, L = ex["config"], ex["frames"], ex["world"].layout
    probs = _last(data, "inspection")
    nc = len(L.clips)
    first = probs[:nc] if probs.size else np.full(nc, np.nan)
    final = probs[nc:] if probs.size else np.full(nc, np.nan)
    fig, (ax, axf) = plt.subplots(2, 1, figsize=(8, 10), height_ratios=[3, 1])
    B = cfg.bench.matrix()
    x_end = _last(data, "world")
    locked = {}  # holder -> its connector locked (None: not inserted in this run)
    for p in ex["plans"]:
        if p.op.op == "insert" and x_end.size:
            locked[p.info["holder"]] = bool(L.insert(x_end, L.inserts.index(p.index))[3] > 0.5)
    for name, h in cfg.holders.items():
        X = B @ h.frame.matrix()
        corners = np.array([[-0.02, -0.015], [0.02, -0.015], [0.02, 0.015], [-0.02, 0.015]])
        pts = corners @ X[:2, :2].T + X[:2, 3]
        state = locked.get(name)
        color = "tab:blue" if state is None else ("tab:green" if state else "tab:red")
        ax.add_patch(Polygon(pts, closed=True, color=color, alpha=0.5))
        label = name if state is None else f"{name} {'locked' if state else 'NOT locked'}"
        ax.text(X[0, 3], X[1, 3] + 0.02, label, ha="center", fontsize=8)
    for k, (name, X) in enumerate(frames.items()):
        p = final[k] if k < len(final) else np.nan
        color = "grey" if not np.isfinite(p) else ("tab:green" if p >= 0.5 else "tab:red")
        corners = np.array([[-0.008, -0.009], [0.008, -0.009], [0.008, 0.009], [-0.008, 0.009]])
        ax.add_patch(Polygon(corners @ X[:2, :2].T + X[:2, 3], closed=True, color=color,
                             alpha=0.7))
        label = name if not np.isfinite(p) else f"{name} p={p:.2f}"
        if np.isfinite(first[k]) and abs(first[k] - p) > 1e-3:  # re-pushed: first -> final
            label = f"{name} p={first[k]:.2f} -> re-push -> {p:.2f}"
        ax.text(X[0, 3] + 0.012, X[1, 3] + 0.012, label, fontsize=8)
    t = data["time"]
    act = data["active"]
    for p in ex["plans"]:
        if p.op.op != "route":
            continue
        s = p.trajectory.evaluate(np.linspace(p.t0, p.tf, 400))
        ax.plot(s.p[:, 0], s.p[:, 1], "--", color="0.5", lw=1)
        sel = act[:, 0] == p.index
        m = data["manipulation.tcp"][sel]
        ax.plot(m[:, 0], m[:, 1], lw=1.5, label=f"{p.op.branch} wires "
                f"{list(p.op.wires) if p.op.wires else 'all'} (measured TCP)")
    for p in ex["plans"]:
        if p.op.op == "tape":
            sel = act[:, 0] == p.index
            a = data["auxiliary.tcp"][sel]
            ax.plot(a[:, 0], a[:, 1], "k.", ms=2)
    sel = act[:, 1] >= 0  # corrective pushes
    if sel.any():
        m = data["manipulation.tcp"][sel]
        ax.plot(m[:, 0], m[:, 1], "rx", ms=4, label="corrective push (TCP)")
    ax.plot([], [], "--", color="0.5", label="planned route (reference)")
    ax.plot([], [], "k.", label="auxiliary arm: taping")
    ax.set_aspect("equal")
    ax.set_xlabel("world x [m]")
    ax.set_ylabel("world y [m]")
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title(title)
    axf.plot(t, data["force"][:, 0], label="force on the grasped wires")
    axf.axhline(INDICATOR_STOP * ex["world"].k_tactile, color="r", ls="--",
                label=f"indicator {INDICATOR_STOP * 1e3:.1f} mm")
    axf.set_xlabel("time [s]")
    axf.set_ylabel("force [N]")
    axf.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
