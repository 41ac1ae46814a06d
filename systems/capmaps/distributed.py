"""Scale-out of a map build over voxel batches: serial, local Ray (``--workers N``) or a Ray
cluster (``--ray ADDRESS``: ``ray://host:10001`` or ``auto``).

Every mode evaluates the same batches with the same deterministic ``evaluate_voxels``, and
the driver writes each batch's rows keyed by voxel id, so the stored map is bit-identical
whatever the mode and the order batches finish in (tests/test_capmaps_ray.py). Ray is
imported only when asked for; without it a clear message names the ``distributed`` extra.
The serial path needs nothing beyond the core dependencies.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from .spec import CapmapInputError, MapSpec

__all__ = ["check_address", "evaluate_batches", "import_ray", "mode_name"]


def mode_name(workers: int | None, ray_address: str | None) -> str:
    """``serial``, ``ray-local-N`` or ``ray:ADDRESS``."""
    if ray_address is not None:
        return f"ray:{ray_address}"
    return f"ray-local-{workers}" if workers is not None else "serial"


def import_ray() -> Any:
    """``import ray``, or CapmapInputError naming the extra that installs it."""
    try:
        import ray
    except ImportError:
        raise CapmapInputError("--ray / --workers need Ray: pip install 'ura[distributed]' "
                               "(or run the build serially without them)") from None
    return ray


def check_address(address: str, timeout_s: float = 5.0) -> None:
    """Fail fast (CapmapInputError) when a ``host:port`` / ``ray://host:port`` address does
    not accept a TCP connection within ``timeout_s`` (Ray itself retries for minutes);
    ``auto`` and other forms are left to Ray."""
    import socket

    hostport = address.split("://", 1)[1] if "://" in address else address
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        return
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise CapmapInputError(f"cannot reach the Ray cluster at {address}: {exc}") from None


def _evaluate(spec: MapSpec, ids: np.ndarray, collision: Any) -> tuple[Any, float]:
    from .evaluate import evaluate_voxels

    t0 = time.perf_counter()
    vb = evaluate_voxels(spec, ids, manipulability=True, collision=collision)
    return vb, time.perf_counter() - t0


def _remote_evaluate(spec_key: dict, ids: np.ndarray, scene: str | None) -> tuple[Any, float]:
    """The Ray task (one CPU): rebuild the spec and the collision scene in the worker (cheap,
    and nothing unpicklable crosses the wire), then evaluate one batch."""
    import numba

    from .build import make_collision
    from .spec import MapSpec as _MapSpec

    numba.set_num_threads(1)  # the task holds one CPU: no thread team inside it

    key = dict(spec_key)
    key.pop("version", None)
    spec = _MapSpec(**key)
    return _evaluate(spec, ids, make_collision(spec, scene))


def evaluate_batches(spec: MapSpec, batches: Sequence[tuple[int, np.ndarray]],
                     scene: str | None, env: Any, *, workers: int | None = None,
                     ray_address: str | None = None) -> Iterator[tuple[int, Any, float]]:
    """Yield ``(batch_no, VoxelBatch, seconds)`` for every batch, in completion order.

    ``env``: the collision environment built from ``scene`` in this process (serial mode);
    Ray workers build their own from ``scene``. With Ray at most ~2 tasks per CPU are in
    flight, so the driver's memory stays bounded by a few batches. A Ray session already
    open in this process (a notebook, a test) is used as is and left open.
    """
    if workers is None and ray_address is None:
        for b, ids in batches:
            vb, sec = _evaluate(spec, ids, env)
            yield b, vb, sec
        return
    ray = import_ray()
    started = False
    if not ray.is_initialized():
        if ray_address is not None:
            check_address(ray_address)
        try:
            if ray_address is not None:
                ray.init(address=ray_address, log_to_driver=False)
            else:
                ray.init(num_cpus=int(workers), include_dashboard=False, log_to_driver=False)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            raise CapmapInputError(f"cannot start / reach Ray ({mode_name(workers, ray_address)}"
                                   f"): {str(exc).splitlines()[0] if str(exc) else exc}") from None
        started = True
    try:
        remote = ray.remote(num_cpus=1)(_remote_evaluate)
        cpus = int(ray.cluster_resources().get("CPU", workers or 1))
        limit = max(2, 2 * cpus)
        key = spec.key()
        pending: dict[Any, int] = {}
        queue = list(batches)
        while queue or pending:
            while queue and len(pending) < limit:
                b, ids = queue.pop(0)
                pending[remote.remote(key, ids, scene)] = b
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                b = pending.pop(ref)
                vb, sec = ray.get(ref)
                yield b, vb, sec
    finally:
        if started:
            ray.shutdown()
