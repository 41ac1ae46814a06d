"""Stability-aware domain randomisation of the cable (the fix Sec. 3.1.3 calls for).

Sampled per cable (:func:`sample_params`, seeded), ranges stated in :data:`RANGES`:

* Young's modulus E: log-uniform 10 MPa - 2 GPa (Table 3.1's 12.6-1002.6 MPa and beyond);
* discretisation n: uniform integer 5-20 masses;
* cross-section A through the radius: uniform 0.25-3 mm (the 0.5-6 mm cable diameters the
  thesis's gripper handles, Sec. 1.5);
* damping k_d: log-uniform 1e-4 - 1e-2 N s/m per mass.

URA's rule (:func:`choose_step`): compute the sample's explicit step bound
(:func:`~.stability.explicit_step_bound`; for a cable with a plate, every mass also resting on
it: contact spring, contact damper and the friction's mu g / v_eps damping, which alone caps
the bound at 0.41 ms), take ``dt = safety x bound`` (capped at
``dt_max``), or switch to the implicit Euler integrator where that step would be below
``dt_min`` (more than 1e6 explicit steps per simulated second). :func:`evaluate` simulates
every sample (a small random initial velocity that excites every mode) with the thesis's fixed
step and with the rule's choice and counts the unstable ones, serially or as Ray tasks (the
capability maps' engine; same results). Each run lasts ``max(horizon, min_steps x its dt)``
(default 0.1 s and 200 steps: an implicit-Euler run at 1 ms lasts 0.2 s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .model import CableParams
from .stability import explicit_step_bound, simulate_explicit
from .table import implicit_run, initial_state

__all__ = ["RANGES", "Choice", "sample_params", "choose_step", "evaluate", "run_horizon"]

RANGES: dict[str, tuple[float, float]] = {
    "youngs_modulus": (10e6, 2e9),  # [Pa], log-uniform
    "n": (5, 20),  # [-], integer uniform (inclusive)
    "radius": (0.25e-3, 3e-3),  # [m], uniform
    "damping": (1e-4, 1e-2),  # [N s/m], log-uniform
}


@dataclass(frozen=True)
class Choice:
    """The rule's decision for one cable: ``integrator`` "explicit" (semi-implicit Euler) or
    "implicit" (Drake implicit Euler), its step ``dt`` [s], and the explicit bound [s]."""

    integrator: str
    dt: float
    bound: float


def sample_params(rng: np.random.Generator, base: CableParams,
                  ranges: dict[str, tuple[float, float]] = RANGES) -> CableParams:
    """One randomised cable: ``base`` with E, n, radius (A) and k_d drawn from ``ranges``."""
    lo, hi = ranges["youngs_modulus"]
    E = math.exp(rng.uniform(math.log(lo), math.log(hi)))
    n = int(rng.integers(int(ranges["n"][0]), int(ranges["n"][1]) + 1))
    r = float(rng.uniform(*ranges["radius"]))
    lo, hi = ranges["damping"]
    kd = math.exp(rng.uniform(math.log(lo), math.log(hi)))
    return base.with_(youngs_modulus=E, n=n, radius=r, damping=kd)


def choose_step(p: CableParams, safety: float = 0.5, dt_max: float = 1e-3,
                dt_min: float = 1e-6, implicit_dt: float = 1e-3) -> Choice:
    """URA's rule (module docstring) for cable ``p`` anchored at one end (on its plate, if
    ``p.plate_z`` is set)."""
    x0, _, idx = initial_state(p)
    bound = explicit_step_bound(p, x0, idx, plate_contact=p.plate_z is not None)
    dt = min(dt_max, safety * bound)
    if dt < dt_min:
        return Choice("implicit", implicit_dt, bound)
    return Choice("explicit", dt, bound)


def run_horizon(horizon: float, dt: float, min_steps: int = 200) -> float:
    """A DR run's length [s]: ``horizon``, at least ``min_steps`` steps of ``dt`` [s]."""
    return max(horizon, min_steps * dt)


def _run(p: CableParams, integrator: str, dt: float, horizon: float, seed: int) -> bool:
    """Stable over :func:`run_horizon` from the table's set-up plus a 1 mm/s random velocity."""
    horizon = run_horizon(horizon, dt)
    x0, _, idx = initial_state(p)
    if integrator == "implicit":
        return bool(implicit_run(p, horizon, dt)["stable"])
    v0 = 1e-3 * np.random.default_rng(seed).standard_normal(x0.shape)
    v0[idx] = 0.0
    return simulate_explicit(p, x0, v0, dt, horizon, idx, record_dt=horizon / 10).stable


def _outcome(p: CableParams, k: int, seed: int, thesis_dt: float, horizon: float,
             safety: float) -> tuple[float, bool, bool, str, float]:
    """(bound [s], stable with thesis_dt, stable with the rule, the rule's integrator, its dt)
    of sample ``k``: one task (serial or on Ray; deterministic)."""
    choice = choose_step(p, safety=safety)
    thesis_ok = _run(p, "explicit", thesis_dt, horizon, seed + k)
    rule_ok = _run(p, choice.integrator, choice.dt, horizon, seed + k)
    return choice.bound, thesis_ok, rule_ok, choice.integrator, choice.dt


def _remote_outcome(*args: Any) -> tuple[float, bool, bool, str, float]:
    import numba

    numba.set_num_threads(1)  # the task holds one CPU
    return _outcome(*args)


def _map(params: list[CableParams], args: tuple, workers: int | None,
         ray_address: str | None) -> list[tuple]:
    if workers is None and ray_address is None:
        return [_outcome(p, k, *args) for k, p in enumerate(params)]
    if workers is not None and ray_address is not None:
        raise ValueError("give workers (local Ray) or ray_address (a cluster), not both")
    try:
        import ray
    except ImportError:
        raise ImportError("DR on Ray needs Ray: pip install 'ura[distributed]' (or run it "
                          "serially: workers=None, ray_address=None)") from None
    started = not ray.is_initialized()
    if started:
        if ray_address is not None:
            ray.init(address=ray_address, log_to_driver=False)
        else:
            ray.init(num_cpus=int(workers), include_dashboard=False, log_to_driver=False)
    try:
        remote = ray.remote(num_cpus=1)(_remote_outcome)
        return ray.get([remote.remote(p, k, *args) for k, p in enumerate(params)])
    finally:
        if started:
            ray.shutdown()


def evaluate(base: CableParams, samples: int = 200, seed: int = 0, thesis_dt: float = 5e-6,
             horizon: float = 0.1, safety: float = 0.5, workers: int | None = None,
             ray_address: str | None = None) -> dict[str, Any]:
    """Draw ``samples`` cables, simulate each with ``thesis_dt`` and with the rule; returns
    the fractions unstable (simulated), predicted unstable (bound), and the rule's choices;
    each run lasts :func:`run_horizon` (``horizon`` [s], at least 200 of its steps).
    The samples are drawn serially from ``seed``; their simulations run serially, or as Ray
    tasks (``workers`` local CPUs or a cluster at ``ray_address``): the same results."""
    rng = np.random.default_rng(seed)
    params = [sample_params(rng, base) for _ in range(samples)]
    res = _map(params, (seed, thesis_dt, horizon, safety), workers, ray_address)
    bounds = [r[0] for r in res]
    rule_dts = [r[4] for r in res if r[3] == "explicit"]
    return {
        "dr_samples": samples,
        "dr_unstable_fraction_thesis_step": sum(not r[1] for r in res) / samples,
        "dr_predicted_unstable_fraction_thesis_step": sum(thesis_dt >= b for b in bounds)
        / samples,
        "dr_unstable_fraction_rule": sum(not r[2] for r in res) / samples,
        "dr_rule_implicit_fraction": sum(r[3] == "implicit" for r in res) / samples,
        "dr_thesis_step_s": thesis_dt,
        "dr_horizon_s": horizon,
        "dr_min_steps_per_run": 200,
        "dr_implicit_horizon_s": run_horizon(horizon, 1e-3),
        "dr_cable_length_m": base.length,
        "dr_bound_s_min_median_max": [float(np.min(bounds)), float(np.median(bounds)),
                                      float(np.max(bounds))],
        "dr_rule_dt_s_median": float(np.median(rule_dts)) if rule_dts else None,
    }
