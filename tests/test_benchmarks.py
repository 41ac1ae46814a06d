"""Every benchmark runs, as a user runs it, in quick mode (`ura bench NAME --quick --json`).

A smoke test so that benchmarks cannot rot: the command exits 0, prints one strict JSON object
(no NaN or Infinity: a ratio that cannot be computed is a bug, not a number), names itself,
carries the keys its consumers read, and every ratio / speed-up it reports is finite and
positive. Never a timing threshold: timings depend on the machine and its load.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from typing import Any

import pytest

from ura.benchmarks import BENCHMARKS

URA = [sys.executable, "-m", "ura.diagrams.cli"]
# a key that names a ratio: "ratio", "ratios", "speedup" as a word of a snake_case key
RATIO = re.compile(r"(^|_)(ratio|ratios|speedup)(_|$)", re.IGNORECASE)

# keys that other tools, the README or the issue notes quote (dotted paths)
REQUIRED: dict[str, list[str]] = {
    "station": ["station_real_time_factor", "baseline_real_time_factor",
                "ratio_station_to_baseline"],
    "tp": ["panda"],
    "rdf": ["orders.8.mae_near_mm", "orders.8.query_ms", "orders.8.drake_query_ms",
            "orders.8.speedup_vs_drake", "orders.8.drake_batch_configurations_timed",
            "targets", "orders.8.bands.inside.max_overestimate_mm",
            "orders.8.bands.0-1cm.mean_mm", "orders.8.bands.1-3cm.p95_mm",
            "orders.8.bands.3-10cm.p99_mm", "orders.8.bands.10-40cm.max_mm",
            "orders.8.margin_mm.panda_hand", "orders.8.conservative_max_overestimate_mm",
            "orders.8.tails", "orders.8.goals"],
    "ca": ["timing.baseline", "timing.compare_repeats", "panda.1000.step_ms",
           "panda.1000.baseline_step_ms", "panda.1000.drake_points_measured",
           "panda.5000.speedup_vs_drake", "dual.step_ms", "dual.speedup_vs_drake"],
    "tactile": ["timing.clock", "timing.bo", "timing.closed_form",
                "time_ratio_bo_over_closed_form", "residual_ratio_bo_over_closed_form",
                "calibration.probing_run.thesis_bo.summary.residual.median",
                "calibration.probing_run.closed_form.residual"],
    "climber": ["default_arm", "default_meets_thesis", "arms.no_reuse", "arms.posterior_shift",
                "arms.hole_locator", "mismatch", "counting", "timing", "ratios"],
    "clips": ["angles.48.mean_force_N", "angles.65.success_rate", "angles.77_7.misalignment_rate"],
    "dlo": ["dr_unstable_fraction_thesis_step", "dr_unstable_fraction_rule", "dr_samples",
            "env_steps_per_s"],
    "real2sim": ["de_seconds", "de_torque_rmse", "regressor_seconds", "regressor_torque_rmse",
                 "noise_torque_std", "twin_seconds_to_rho", "twin_velocity_mae"],
    "capmap": ["reach_poses_per_s", "reach_seconds_3e7", "manip_seconds_3e7",
               "collision_seconds_3e7", "numpy_baseline_poses_per_s", "speedup_vs_numpy",
               "thesis_seconds.reach", "thesis_seconds.manip", "thesis_seconds.collision",
               "peak_rss_mb", "sqlite_bytes_per_pose"],
}


def _strict(text: str) -> Any:
    def refuse(name: str) -> None:
        raise ValueError(f"benchmark JSON holds {name}")

    return json.loads(text, parse_constant=refuse)


def _get(data: Any, path: str) -> Any:
    for key in path.split("."):
        assert isinstance(data, dict) and key in data, f"missing key {path!r} (at {key!r})"
        data = data[key]
    return data


def _numbers(data: Any, path: str = "") -> Iterator[tuple[str, Any]]:
    """(dotted path, value) of every leaf of a JSON tree."""
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _numbers(v, f"{path}.{k}" if path else str(k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from _numbers(v, f"{path}[{i}]")
    else:
        yield path, data


def test_every_benchmark_has_a_smoke_test() -> None:
    assert set(REQUIRED) == set(BENCHMARKS)


@pytest.mark.parametrize("name", sorted(BENCHMARKS))
def test_benchmark_quick_json(name: str) -> None:
    proc = subprocess.run([*URA, "bench", name, "--quick", "--json"], capture_output=True,
                          text=True, timeout=900, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert proc.returncode == 0, proc.stderr[-4000:]
    result = _strict(proc.stdout)
    assert isinstance(result, dict) and result.get("benchmark") == name
    for path in REQUIRED[name]:
        _get(result, path)
    # a ratio: any value under a key that names one (``*_ratio*``, ``speedup*``, ``ratios.*``)
    ratios = [(p, v) for p, v in _numbers(result)
              if any(RATIO.search(k.split("[")[0]) for k in p.split("."))
              and not isinstance(v, (bool, str))]
    assert ratios, f"{name} reports no ratio"
    for path, value in ratios:
        assert value is not None and math.isfinite(value) and value > 0, (path, value)
    if name == "real2sim":
        # the identification must reach the noise floor: the regressor fit's residual within
        # 2x of the recording's torque noise (not only finite; the forward simulation's model
        # mismatch keeps it ~13 % above the noise, a failed fit is many times above)
        rmse, noise = result["regressor_torque_rmse"], result["noise_torque_std"]
        assert 0.5 * noise < rmse < 2.0 * noise, (rmse, noise)
