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
    export = tmp_path / "export.csv"
    export.write_text("\r\n".join(text[:8]) + "\r\n", encoding="utf-8")
    run = _ura("sim", "warehouse_fill", "--csv", str(export), "--duration", "0.5", "--json",
               "--no-progress", cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-2000:]
    m = json.loads(run.stdout)["metrics"]
    assert m["cables_imported"] == 6 and m["rows_rejected"] == []
    # a list with a rejected row is refused (the plan follows the CSV rows; the scenario's
    # app.allow_rejected_rows: true fills it with that slot left empty)
    bad = text[:4] + [text[4].replace("\t1\t", "\tuno\t", 1)] + text[5:8]
    export.write_text("\r\n".join(bad) + "\r\n", encoding="utf-8")
    run = _ura("sim", "warehouse_fill", "--csv", str(export), "--duration", "0.5", "--json",
               "--no-progress", cwd=tmp_path)
    assert run.returncode == 2, run.stderr[-2000:]
    assert "line 5, column 8 (Sezione)" in run.stderr and "allow_rejected_rows" in run.stderr
    assert "Traceback" not in run.stderr


def test_csv_flag_refusals(tmp_path: Path) -> None:
    other = _ura("sim", "panda_joint_trajectory", "--csv", str(sample_csv_path()), cwd=tmp_path)
    assert other.returncode == 2 and "reads no production data" in other.stderr
    missing = _ura("sim", "warehouse_fill", "--csv", "nope.csv", cwd=tmp_path)
    assert missing.returncode == 2 and "nope.csv" in missing.stderr
    assert "Traceback" not in other.stderr + missing.stderr
