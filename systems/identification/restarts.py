"""Restarts of the stochastic identification (Eq. 3.17), serially or on Ray.

Differential evolution is a stochastic search: restarting it with other seeds and keeping the
lowest Eq. 3.17 is the usual guard against a poor run. :func:`de_restarts` runs one
:func:`~.identify.identify_de` per seed, serially by default or as Ray tasks (one CPU each:
``workers`` local CPUs, or an existing cluster at ``ray_address``); every run is seeded and
deterministic, so both modes give the same parameters (tests/test_identification_ray.py).
Ray is imported only when asked for; without it a clear message names the ``distributed``
extra. A Ray session already open in this process is used as is and left open.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from .identify import IdentificationData, IdentificationResult, eq_3_17, identify_de


def import_ray() -> Any:
    """``import ray``, or ImportError naming the extra that installs it."""
    try:
        import ray
    except ImportError:
        raise ImportError("DE restarts on Ray need Ray: pip install 'ura[distributed]' (or "
                          "run them serially: workers=None, ray_address=None)") from None
    return ray


def _one(data: IdentificationData, seed: int, options: dict) -> IdentificationResult:
    return identify_de(data, seed=seed, **options)


def _remote_one(data: IdentificationData, seed: int, options: dict) -> IdentificationResult:
    import numba

    numba.set_num_threads(1)  # the task holds one CPU
    return _one(data, seed, options)


def de_restarts(data: IdentificationData, seeds: Sequence[int], *, workers: int | None = None,
                ray_address: str | None = None,
                **options: Any) -> tuple[IdentificationResult, list[IdentificationResult]]:
    """One DE per seed (``options`` go to identify_de); returns (best by Eq. 3.17, all in
    seed order)."""
    if workers is not None and ray_address is not None:
        raise ValueError("give workers (local Ray) or ray_address (a cluster), not both")
    if workers is None and ray_address is None:
        results = [_one(data, s, options) for s in seeds]
    else:
        ray = import_ray()
        started = False
        if not ray.is_initialized():
            if ray_address is not None:
                ray.init(address=ray_address, log_to_driver=False)
            else:
                ray.init(num_cpus=int(workers), include_dashboard=False, log_to_driver=False)
            started = True
        try:
            remote = ray.remote(num_cpus=1)(_remote_one)
            ref = ray.put(data)
            results = ray.get([remote.remote(ref, s, options) for s in seeds])
        finally:
            if started:
                ray.shutdown()
    best = min(results, key=lambda r: eq_3_17(r.tau_pred, data.tau))
    return best, results
