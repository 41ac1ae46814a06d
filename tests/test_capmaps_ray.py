"""Scale-out of a map build (issue 16): a local 2-worker Ray cluster builds the same map,
bit-identical row for row, as the serial build; Ray missing is one clear message naming the
``distributed`` extra. One module-scoped cluster (Ray's start is the slow part)."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from pg_helpers import one_numba_thread  # noqa: F401  (fixture)

from ura.systems.capmaps.build import build_map
from ura.systems.capmaps.db import open_store
from ura.systems.capmaps.distributed import import_ray
from ura.systems.capmaps.spec import CapmapInputError, MapSpec

pytestmark = pytest.mark.usefixtures("one_numba_thread")
SPEC = MapSpec("ur5", 8, 8, 2)


@pytest.fixture(scope="module")
def ray_cluster():
    ray = pytest.importorskip("ray", reason="Ray (the `distributed` extra) is not installed")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}})
    yield ray
    ray.shutdown()


def test_two_ray_workers_build_the_serial_map_bit_identically(ray_cluster, tmp_path) -> None:
    serial, para = str(tmp_path / "serial.sqlite"), str(tmp_path / "ray.sqlite")
    r0 = build_map(serial, SPEC, batch_voxels=32, progress=False)
    r1 = build_map(para, SPEC, batch_voxels=32, progress=False, workers=2)
    assert r0.mode == "serial" and r1.mode == "ray-local-2"
    assert r1.batches_written == r0.batches_written == 16
    assert r1.solutions == r0.solutions > 0
    a, b = open_store(serial).dump(), open_store(para).dump()
    assert a == b  # every row, blobs byte for byte and floats bit for bit
    assert len(b["batch_done"]) == 16 and ray_cluster.is_initialized()


def test_a_ray_session_already_open_is_reused(ray_cluster, tmp_path) -> None:
    """(A notebook or this module's cluster: ``--ray auto`` then submits to it and leaves it
    running.)"""
    url = str(tmp_path / "auto.sqlite")
    ids = np.arange(64, 96)
    r = build_map(url, SPEC, batch_voxels=16, progress=False, ray_address="auto",
                  voxel_ids=ids)
    assert r.mode == "ray:auto" and r.voxels == len(ids)
    ref = str(tmp_path / "ref.sqlite")
    build_map(ref, SPEC, batch_voxels=16, progress=False, voxel_ids=ids)
    assert open_store(url).dump() == open_store(ref).dump()


def test_missing_ray_names_the_extra(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    with pytest.raises(CapmapInputError, match=r"ura\[distributed\]"):
        import_ray()


def test_workers_and_address_together_are_refused(tmp_path) -> None:
    with pytest.raises(CapmapInputError, match="not both"):
        build_map(tmp_path / "x.sqlite", SPEC, workers=2, ray_address="auto")
    assert not (tmp_path / "x.sqlite").exists()


def test_a_dead_cluster_address_is_one_error_before_the_database_exists(tmp_path) -> None:
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    db = tmp_path / "dead.sqlite"
    with pytest.raises(CapmapInputError, match="cannot reach the Ray cluster"):
        build_map(db, SPEC, ray_address=f"127.0.0.1:{port}", progress=False)
    assert not db.exists()
