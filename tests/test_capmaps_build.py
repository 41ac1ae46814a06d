"""Map builds that survive SIGKILL and concurrent builds (Sec. 3.4.4's database, issue 16):
a subprocess build killed mid-build then resumed equals an uninterrupted build row for row;
a second build of the same map refuses with a clear message (or waits with ``wait=True``).
On SQLite and on a real PostgreSQL server (tests/pg_helpers.py)."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from pg_helpers import db_url, one_numba_thread, pg_server  # noqa: F401  (fixtures)
from sqlalchemy import func, select

from ura.systems.capmaps.build import build_map, plan_batches
from ura.systems.capmaps.db import CapmapBusy, batch_done_t, open_store
from ura.systems.capmaps.spec import MapSpec

pytestmark = pytest.mark.usefixtures("one_numba_thread")
SPEC = MapSpec("ur5", 8, 8, 2)  # 512 voxels x 16 poses
BATCH = 8  # 64 batches


def _child(url: str, sleep_s: float) -> subprocess.Popen:
    """A build in a fresh interpreter that sleeps ``sleep_s`` after each committed batch
    (through the public on_batch hook), so the parent can kill it mid-build."""
    code = textwrap.dedent(f"""
        import time
        from ura.systems.capmaps.build import build_map
        from ura.systems.capmaps.spec import MapSpec
        build_map({url!r}, MapSpec("ur5", 8, 8, 2), batch_voxels={BATCH}, progress=False,
                  on_batch=lambda b: time.sleep({sleep_s}))
        print("done", flush=True)
    """)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
    return subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _done(url: str) -> int:
    try:
        store = open_store(url)
    except ValueError:  # not created yet
        return 0
    try:
        with store.engine.connect() as conn:
            return int(conn.execute(select(func.count()).select_from(batch_done_t)).scalar())
    except Exception:  # tables not there yet
        return 0
    finally:
        store.engine.dispose()


def _wait_for(url: str, n: int, proc: subprocess.Popen, timeout: float = 60.0,
              poll_s: float = 0.05) -> int:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        k = _done(url)
        if k >= n:
            return k
        assert proc.poll() is None, proc.communicate()
        time.sleep(poll_s)
    raise AssertionError(f"the child build did not reach {n} batches in {timeout} s")


@pytest.fixture(params=["sqlite", "postgresql"])
def kind(request: pytest.FixtureRequest) -> str:
    return request.param


def test_sigkill_mid_build_then_resume_equals_an_uninterrupted_build(kind, tmp_path,
                                                                    request) -> None:
    ref_url, url = db_url(kind, tmp_path, request), db_url(kind, tmp_path, request)
    build_map(ref_url, SPEC, batch_voxels=BATCH, progress=False)
    proc = _child(url, sleep_s=0.02)
    _wait_for(url, 5, proc)
    time.sleep(random.Random(16).uniform(0.0, 0.05))  # anywhere in a batch's cycle
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    store = open_store(url)
    counts = store.table_counts()
    k = counts["batch_done"]
    assert 5 <= k < 64
    # only whole batches: the journal's voxels are exactly the voxel / index-map rows
    assert counts["voxel"] == counts["index_map"] == BATCH * k
    report = build_map(url, SPEC, batch_voxels=BATCH, progress=False)
    assert report.batches_skipped == k and report.batches_written == 64 - k
    assert store.dump() == open_store(ref_url).dump()


def test_a_second_build_of_the_same_map_refuses_then_resumes(kind, tmp_path, request) -> None:
    url = db_url(kind, tmp_path, request)
    proc = _child(url, sleep_s=0.2)
    try:
        k = _wait_for(url, 1, proc)
        _wait_for(url, k + 1, proc, poll_s=0.002)
        # just after a commit the child sleeps 0.2 s in on_batch, outside any transaction:
        # freeze it there (it keeps its build lock) so every row count is the refusal's alone
        os.kill(proc.pid, signal.SIGSTOP)
        store = open_store(url)
        before, rows = store.table_counts(), store.dump()
        with pytest.raises(CapmapBusy, match="another build of this map"):
            build_map(url, SPEC, batch_voxels=BATCH, progress=False)
        assert store.table_counts() == before  # the refusal wrote nothing, in any table
        assert store.dump() == rows
        os.kill(proc.pid, signal.SIGCONT)
    finally:
        proc.kill()
        proc.wait(timeout=30)
    report = build_map(url, SPEC, batch_voxels=BATCH, progress=False)
    assert report.batches_skipped + report.batches_written == 64
    assert open_store(url).table_counts()["voxel"] == SPEC.n_voxels


def test_wait_waits_for_the_other_build(tmp_path) -> None:
    url = str(tmp_path / "wait.sqlite")
    proc = _child(url, sleep_s=0.0)
    _wait_for(url, 1, proc)
    report = build_map(url, SPEC, batch_voxels=BATCH, progress=False, wait=True)
    proc.wait(timeout=60)
    out = proc.stdout.read()
    # either the child finished first (we wrote nothing) or we got the lock after it ended
    assert "done" in out and report.batches_written == 0
    assert open_store(url).table_counts()["voxel"] == SPEC.n_voxels


def test_plan_batches() -> None:
    b = plan_batches(10, 4)
    assert [list(x) for x in b] == [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9]]
    sub = plan_batches(10, 4, np.array([9, 1, 5]))
    assert [list(x) for x in sub] == [[1], [5], [9]]
