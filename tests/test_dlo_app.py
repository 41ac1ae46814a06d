"""`ura sim dlo_stability --json`: Table 3.1 through the real command line (short horizon)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ura.diagrams.scenario import load_scenario

KEYS = {"E_MPa", "n", "dt_s", "explicit_stable", "explicit_seconds_to_instability",
        "implicit_stable", "thesis_stable", "thesis_seconds_to_instability"}


def test_cli_prints_table_3_1_and_writes_the_figure(tmp_path: Path) -> None:
    """20 ms per row (the default scenario runs 1 s; a violated bound diverges within 1 ms
    on the fitted-length cable, so those rows already show it); the forward-Euler reading for
    0.7 s (its row 4 saturates at ~0.5 s; row 5 is 7e6 steps)."""
    from ura.diagrams.scenario import SCENARIO_DIR

    scenario = tmp_path / "dlo_stability.yaml"
    text = (SCENARIO_DIR / "dlo_stability.yaml").read_text()
    scenario.write_text(text.replace("forward_euler_horizon: 1.0", "forward_euler_horizon: 0.7"))
    proc = subprocess.run(
        [sys.executable, "-m", "ura.diagrams.cli", "sim", str(scenario), "--json",
         "--no-progress", "--duration", "0.02", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=600, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    m = json.loads(proc.stdout)["metrics"]
    rows = m["table_3_1"]
    assert [(r["E_MPa"], r["n"], r["dt_s"]) for r in rows] == [
        (12.6, 10, 5e-6), (526.0, 10, 5e-6), (1002.0, 6, 5e-6), (1002.6, 10, 5e-6),
        (1002.6, 10, 1e-7)]
    for r in rows:
        assert KEYS <= set(r)
        assert isinstance(r["explicit_stable"], bool) and isinstance(r["implicit_stable"], bool)
        assert r["implicit_stable"]  # implicit Euler: every row
        assert r["explicit_stable"] == r["predicted_stable"]  # the bound predicts the outcome
        assert (r["explicit_seconds_to_instability"] is None) == r["explicit_stable"]
    assert [r["thesis_stable"] for r in rows] == [True, True, True, False, True]
    assert rows[3]["thesis_seconds_to_instability"] == pytest.approx(0.4)
    # the headline: the physical cable, every explicit row stable (row 4 differs)
    assert all(r["explicit_stable"] for r in rows)
    fitted = m["table_3_1_fitted_length"]
    assert "not a prediction" in fitted["note"]
    assert fitted["range_m"][0] < fitted["value"] < fitted["range_m"][1] < 0.03
    short = fitted["rows"]
    assert [r["explicit_stable"] for r in short] == [r["thesis_stable"] for r in rows]
    assert all(r["implicit_stable"] is None for r in short)  # explicit rows only there
    fe = m["table_3_1_forward_euler"]
    assert fe["damping_N_s_m"] == 2.0 and "chosen" in fe["damping_note"]  # a stated input
    assert [r["explicit_stable"] for r in fe["rows"]] == [True, True, True, False, True]
    assert 0.3 < fe["rows"][3]["explicit_seconds_to_instability"] < 0.7  # thesis: 0.4 s
    assert fe["rows"][3]["growth_rate_per_s"] > 20  # reviewer: +48 1/s
    assert all(r["predicted_stable"] == r["explicit_stable"] for r in fe["rows"])
    assert "True" in m["pattern_readings"]["forward_euler_physical"]
    assert Path(tmp_path / "dlo_stability.png").stat().st_size > 10_000


def test_scenario_checks_its_settings(tmp_path: Path) -> None:
    from ura.diagrams.scenario import SCENARIO_DIR, ScenarioError

    text = (SCENARIO_DIR / "dlo_stability.yaml").read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("radius: 0.002", "radius: -0.002"))
    with pytest.raises(ScenarioError, match=r"app\.radius: must be > 0"):
        load_scenario(str(bad))
