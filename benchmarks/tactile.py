"""``ura bench tactile``: calibration (BO vs the identifiable-parameter closed form) and
feature extraction per frame (thesis Sec. 1.4.2; the boards stream at 500 Hz).

BO: ``calibrate_bo`` with 200 calls (the thesis' budget; quick: 40) on a seeded synthetic
probing run (R = 2 mm); identifiable: ``calibrate(method="identified")`` (closed-form beta =
sqrt(E*)/k) on the same data, timed over repeats. Feature extraction: ``tactile_features`` on
a batch of 5x5 frames and frame by frame (the online case); the 500 Hz budget is 2000 us.
"""

from __future__ import annotations

import time

from ura.systems.tactile import (
    ProbingScenario,
    TaxelReadout,
    calibrate,
    calibrate_bo,
    synthesize_probing_run,
    tactile_features,
)


def run(quick: bool = False) -> dict:
    """Run the benchmark; returns the JSON-ready dict (keys in the module docstring)."""
    run_ = synthesize_probing_run(ProbingScenario(radius=2.0e-3, seed=0))
    data = run_.data()
    n_calls = 40 if quick else 200
    t0 = time.perf_counter()
    bo = calibrate_bo(data, n_calls=n_calls, random_state=0)
    bo_s = time.perf_counter() - t0
    reps = 200
    t0 = time.perf_counter()
    for _ in range(reps):
        ident = calibrate(data, method="identified")
    id_s = (time.perf_counter() - t0) / reps
    ro = TaxelReadout()
    frames = run_.counts[run_.features.in_contact][:500]
    t0 = time.perf_counter()
    tactile_features(frames, ro, on_no_contact="nan")
    batch_us = (time.perf_counter() - t0) / len(frames) * 1e6
    n_single = 100 if quick else 500
    t0 = time.perf_counter()
    for k in range(n_single):
        tactile_features(frames[k % len(frames)][None], ro, on_no_contact="nan")
    single_us = (time.perf_counter() - t0) / n_single * 1e6
    return {
        "bo_calls": n_calls,
        "bo_seconds": bo_s,
        "bo_residual": float(bo.cost),
        "bo_beta": float(bo.beta),
        "identifiable_seconds": id_s,
        "identifiable_residual": float(ident.cost),
        "identifiable_beta": float(ident.beta),
        "speedup": bo_s / id_s,
        "feature_us_per_frame": single_us,
        "feature_us_per_frame_batched": batch_us,
        "frame_budget_us_500hz": 2000.0,
        "realtime_margin_500hz": 2000.0 / single_us,
        "samples": int(data.n),
        "quick": quick,
    }


if __name__ == "__main__":
    import json
    import sys

    print(json.dumps(run("--quick" in sys.argv), indent=2))
