"""``ura sim warehouse_fill --csv FILE``: the EPLAN export given on the command line replaces the
scenario's ``app.csv``; a malformed row is reported by line and column, the others imported;
applications without production data and missing files get exit status 2 and the reason."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from ura.systems.cells.eplan import sample_csv_path

URA = [sys.executable, "-m", "ura.diagrams.cli"]
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}


def _ura(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([*URA, *args], capture_output=True, text=True, timeout=300, env=ENV,
                          cwd=cwd)


def test_csv_flag_feeds_the_warehouse(tmp_path: Path) -> None:
    text = sample_csv_path().read_bytes().decode("utf-8-sig").splitlines()
    bad = text[:4] + [text[4].replace("\t1\t", "\tuno\t", 1)] + text[5:8]
    export = tmp_path / "export.csv"
    export.write_text("\r\n".join(bad) + "\r\n", encoding="utf-8")
    run = _ura("sim", "warehouse_fill", "--csv", str(export), "--duration", "0.5", "--json",
               "--no-progress", cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-2000:]
    m = json.loads(run.stdout)["metrics"]
    assert m["cables_imported"] == 5
    assert [(r["line"], r["column_name"]) for r in m["rows_rejected"]] == [(5, "Sezione")]


def test_csv_flag_refusals(tmp_path: Path) -> None:
    other = _ura("sim", "panda_joint_trajectory", "--csv", str(sample_csv_path()), cwd=tmp_path)
    assert other.returncode == 2 and "reads no production data" in other.stderr
    missing = _ura("sim", "warehouse_fill", "--csv", "nope.csv", cwd=tmp_path)
    assert missing.returncode == 2 and "nope.csv" in missing.stderr
    assert "Traceback" not in other.stderr + missing.stderr
