"""``ura bench clips``: Tables 1.4-1.5 predicted by the compliant-tab clip model (thesis
Sec. 1.5.3-1.5.4), beside the thesis's measured values.

Per clip angle (48, 65, 77.7 deg) and cable diameter (2, 4 mm): the mean / min / max insertion
force over seeded Monte Carlo insertions, the success rate and the misalignment rate
(:func:`ura.systems.cells.clips.simulate_insertions`: the placement error and the ABS scatter
of :class:`~ura.systems.cells.clips.PlacementError` / :class:`~ura.systems.cells.clips.AbsMaterial`,
one parameter set for every angle, nothing fitted per angle). Keys: the angle, ``77_7`` for
77.7 deg. Top-level per angle: the 2 mm row (Table 1.4's first column; Table 1.5 does not
state the diameter). ``difference``: ours
minus the thesis's; ``thesis_stderr``: the binomial standard error of the thesis's 40-trial
rates, to judge a difference. ``ratios``: our mean force / the thesis's, per angle.
``force_vs_depth``: one clip's nominal force-depth curve (2 mm cable, centred).
``assumptions.cable_diameter``: the diameter does not enter below the fingertips' 5 mm
envelope (stated, not hidden).

Quick mode: 400 trials per row instead of 4000 (same seed), stated in the JSON.
"""

from __future__ import annotations

import dataclasses as dc
import math
from typing import Any

import numpy as np

from ura.systems.cells.clips import (
    THESIS_TESTS,
    AbsMaterial,
    ClipGeometry,
    PlacementError,
    clip_table,
    insertion_force,
    snap_depth,
)

FULL_TRIALS = 4000
QUICK_TRIALS = 400


def _key(value: float) -> str:
    """JSON key of an angle or diameter: 48 -> "48", 77.7 -> "77_7" (dotted key paths)."""
    return f"{value:g}".replace(".", "_")


def _curve(angle: float, d: float = 2e-3) -> dict[str, Any]:
    """The nominal force [N] vs insertion depth [mm] of one clip (centred, nominal ABS):
    the rise to the snap, the free travel, the limit tab."""
    geom = ClipGeometry(angle_deg=angle)
    s_snap = snap_depth(geom, d)
    depth = np.round(np.linspace(0.0, s_snap + geom.seat_depth + 0.2e-3, 13), 6)
    force = insertion_force(depth, geom, d)
    return {"depth_mm": (depth * 1e3).tolist(), "force_N": force.tolist(),
            "snap_depth_mm": s_snap * 1e3}


def run(quick: bool = False, seed: int = 0) -> dict[str, Any]:
    """Predicted Tables 1.4-1.5 (JSON-ready)."""
    n = QUICK_TRIALS if quick else FULL_TRIALS
    rows = clip_table(n=n, seed=seed)
    angles: dict[str, Any] = {}
    for row in rows:
        entry = angles.setdefault(_key(row["angle_deg"]), {"by_diameter_mm": {}})
        mine = {k: row[k] for k in ("mean_force_N", "min_force_N", "max_force_N",
                                    "success_rate", "misalignment_rate", "missed_rate",
                                    "overload_rate", "nominal_strain", "force_limit_N")}
        thesis = {k: row[f"thesis_{k}"] for k in ("mean_force_N", "min_force_N", "max_force_N",
                                                   "success_rate", "misalignment_rate")}
        entry["by_diameter_mm"][_key(row["cable_diameter_mm"])] = {**mine, "thesis": thesis}
        if row["cable_diameter_mm"] == 2.0:  # noqa: PLR2004 - the table's 2 mm column (a key)
            entry.update(mine)
            entry["thesis"] = thesis
            entry["difference"] = {k: mine[k] - thesis[k] for k in thesis}
            entry["thesis_stderr"] = {
                k: math.sqrt(thesis[k] * (1.0 - thesis[k]) / THESIS_TESTS)
                for k in ("success_rate", "misalignment_rate")}
    for row in rows:
        if row["cable_diameter_mm"] == 2.0:  # noqa: PLR2004 - the table's 2 mm column
            angles[_key(row["angle_deg"])]["force_vs_depth"] = _curve(row["angle_deg"])
    ratios = {a: e["mean_force_N"] / e["thesis"]["mean_force_N"] for a, e in angles.items()}
    return {
        "benchmark": "clips",
        "quick": quick,
        "trials_per_row": n,
        "seed": seed,
        "reduced": {"trials_per_row": f"{QUICK_TRIALS} instead of {FULL_TRIALS}"} if quick
        else {},
        "angles": angles,
        "ratios": {"mean_force_model_over_thesis": ratios},
        "assumptions": {"material": dc.asdict(AbsMaterial()), "geometry": dc.asdict(
            ClipGeometry()), "placement_error": dc.asdict(PlacementError()),
            "note": "one parameter set for all angles (only angle_deg changes); the tab "
                    "dimensions are assumptions (the thesis states none); nothing is fitted "
                    "to Tables 1.4-1.5",
            "force_model": "virtual work: F = dU/ds per tab = k s cos^2(theta) "
                           "(1 + mu tan(theta)), tips opening s sin(theta) cos(theta), peak "
                           "2 k Delta (cot(theta) + mu) per clip (clips module docstring)",
            "cable_diameter": "does not enter for 2-4 mm cables: the envelope the tabs must "
                              "pass is max(d, finger_envelope) = the 5 mm closed fingertips "
                              "(the 2 and 4 mm rows are identical by construction; Table "
                              "1.4's 2 vs 4 mm forces differ by <= 6 %)"},
    }


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys

    print(json.dumps(run("--quick" in sys.argv), indent=2))
