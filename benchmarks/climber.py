"""``ura bench climber``: anchor insertion over seeded WAAM structures (thesis Sec. 2.6-2.7).

Each seed draws a structure (Tabs. 2.1-2.2 deviations) and a robot placement error and climbs
it with the pure models (:func:`ura.systems.climber.simulation.simulate_climb`: sequencer,
GP/EI search of Eq. 2.7, current-proxy insertion model, levelling of Eq. 2.5-2.6). Two
searches, same seeds, same run:

* ``reuse`` (URA): each level's search starts from the previous level's posterior, moved by
  the expected layer offset (what the last insertion taught the next one);
* ``baseline``: every search starts cold (no reuse), the thesis's first-level behaviour at
  every level.

Reported: insertion attempts per leg on the first and second level (the thesis: up to 25 and
10), success rate, attempts whose current peak passed the critical 200 mA (the 200 N axis
limit), final tilt, host time per level (simulated: attempt strokes at 2 mm/s), and the
second-level attempt ratio reuse / baseline.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from ura.systems.climber.insertion import CurrentModel
from ura.systems.climber.sequencer import ClimbConfig
from ura.systems.climber.simulation import simulate_climb


def _level_time(run, level: int, config: ClimbConfig) -> float:
    """[s] simulated insertion time of a level: every attempt's stroke at the insertion feed,
    plus its retract at the travel feed."""
    t = 0.0
    for (lv, _leg), hist in run.history.items():
        if lv != level:
            continue
        for a in hist:
            stroke = float(a.x[-1]) if a.x.size else 0.0
            t += stroke / config.insert_feed + stroke / config.move_feed
    return t


def _one(seeds: range, warm: bool) -> dict[str, Any]:
    first, second, peaks, tilts, done, t1, t2 = [], [], [], [], 0, [], []
    wall = time.perf_counter()
    for seed in seeds:
        cfg = ClimbConfig(seed=seed, warm_start=warm)
        run = simulate_climb(seed, config=cfg)
        done += int(run.done)
        for (level, _leg), n in run.attempts.items():
            (first if level == 0 else second).append(n)
        peaks += [a.peak_current for h in run.history.values() for a in h]
        if run.tilts.size:
            tilts.append(float(np.degrees(np.abs(run.tilts[-1]).max())))
        t1.append(_level_time(run, 0, cfg))
        t2.append(_level_time(run, 1, cfg))
    crit = CurrentModel().critical
    return {
        "attempts_first_median": float(np.median(first)) if first else None,
        "attempts_first_max": int(max(first)) if first else None,
        "attempts_first_mean": float(np.mean(first)) if first else None,
        "attempts_second_median": float(np.median(second)) if second else None,
        "attempts_second_max": int(max(second)) if second else None,
        "attempts_second_mean": float(np.mean(second)) if second else None,
        "success_rate": done / len(seeds),
        "force_limit_exceeded": int(sum(p > crit for p in peaks)),
        "max_current_mA": float(max(peaks)) if peaks else None,
        "final_tilt_deg": float(max(tilts)) if tilts else None,
        "time_per_level_s": [float(np.mean(t1)), float(np.mean(t2))],
        "wall_s": time.perf_counter() - wall,
    }


def run(quick: bool = False) -> dict[str, Any]:
    """Reuse vs no-reuse search over seeded structures (quick: 3 seeds, < 60 s)."""
    seeds = range(3) if quick else range(20)
    reuse = _one(seeds, True)
    base = _one(seeds, False)
    ratio = (reuse["attempts_second_mean"] / base["attempts_second_mean"]
             if base["attempts_second_mean"] else math.nan)
    out = {k: v for k, v in reuse.items() if k != "wall_s"}
    out.update({
        "structures": len(seeds),
        "thesis": {"attempts_first_max": 25, "attempts_second_max": 10,
                   "time_per_level_s": [360.0, 120.0]},
        "baseline_no_reuse": base,
        "second_level_attempts_ratio_reuse_vs_baseline": ratio,
        "wall_s": reuse["wall_s"] + base["wall_s"],
    })
    return out


if __name__ == "__main__":  # pragma: no cover
    import json

    print(json.dumps(run(quick=True), indent=2))
