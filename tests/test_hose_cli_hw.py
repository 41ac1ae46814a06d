"""``ura hw hose_go_nogo --emulate-devices``: the real CLI runs the Go test on the tactile
station's hardware ports (emulated board + Hand-E on ptys, LCM wrist); the hose applications
without hardware wiring are refused with exit status 2 and the reason."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

URA = [sys.executable, "-m", "ura.diagrams.cli"]
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}


def _ura(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([*URA, *args], capture_output=True, text=True, timeout=300, env=ENV,
                          cwd=cwd)


def test_hw_go_nogo_on_emulated_devices(tmp_path: Path) -> None:
    run = _ura("hw", "hose_go_nogo", "--emulate-devices", "--json", cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-2000:]
    out = json.loads(run.stdout)
    # a nominal 1.6 mm hose on the Go pin passes the whole s_t = 40 mm (Eq. 1.8)
    assert out["backend"] == "hardware" and out["fault"] is None
    assert out["decision"] == "go" and out["s_stop_mm"] >= 40.0
    assert out["C_I_max_mm"] < 0.04  # never reached the C_It threshold


def test_hw_refuses_hose_apps_without_hardware_wiring(tmp_path: Path) -> None:
    run = _ura("hw", "hose_spiral_search", "--emulate-devices", "--json", cwd=tmp_path)
    assert run.returncode == 2
    assert "hose_spiral_search" in run.stderr and "Traceback" not in run.stderr
