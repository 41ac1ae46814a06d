"""``ura bench dlo``: stability-aware domain randomisation and the deposition env's speed.

* Domain randomisation (:func:`ura.systems.dlo.randomization.evaluate`): ``dr_samples``
  cables (E, n, A, k_d from the stated ranges), each simulated over a short horizon with the
  thesis's fixed explicit step (5 us) and with URA's rule (0.5 x the computed bound, or
  implicit Euler). The cable is the one on which Table 3.1's pattern appears (the length
  inside :func:`~ura.systems.dlo.table.pattern_length_range`, ~2 cm): on the physical 0.9 m
  cable every sample's bound is >= 10x the thesis's step (``dr_physical_cable`` reports it).
* ``env_steps_per_s``: random-policy steps of :class:`ura.diagrams.dlo.env.DloDepositionEnv`
  (each step 50 ms of simulated time: the Panda station at 1 ms, the TP controller at 1 kHz,
  the cable), wall clock after the build and the first reset.

Ratios: ``dt_ratio_rule_to_thesis_median`` (the rule's median explicit step / 5 us) and
``env_real_time_ratio`` (simulated / wall seconds of the env).

Quick mode: 200 samples over 5 ms, 10 env steps; full: 400 samples over 20 ms, 60 env steps.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ura.systems.dlo.model import CableParams
from ura.systems.dlo.randomization import RANGES, evaluate
from ura.systems.dlo.table import pattern_length_range


def _env_rate(steps: int, seed: int = 0) -> dict[str, Any]:
    from ura.diagrams.dlo.env import DloDepositionEnv

    t0 = time.perf_counter()
    env = DloDepositionEnv()
    build = time.perf_counter() - t0
    env.reset(seed=seed)
    env.action_space.seed(seed)
    rewards = []
    t0 = time.perf_counter()
    for _ in range(steps):
        _, r, term, trunc, _ = env.step(env.action_space.sample())
        rewards.append(r)
        if term or trunc:
            env.reset()
    wall = time.perf_counter() - t0
    return {"env_steps_per_s": steps / wall, "env_sim_s_per_step": env.cfg.env_dt,
            # simulated seconds per wall second of the env
            "env_real_time_ratio": steps * env.cfg.env_dt / wall,
            "env_build_s": build, "env_mean_reward": float(np.mean(rewards)),
            "env_integrator": env.choice.integrator}


def run(quick: bool = False) -> dict[str, Any]:
    base = CableParams()
    lo, hi = pattern_length_range(base)
    samples, horizon = (200, 0.005) if quick else (400, 0.02)
    t0 = time.perf_counter()
    out: dict[str, Any] = evaluate(base.with_(length=float(np.sqrt(lo * hi))), samples,
                                   horizon=horizon)
    out["dr_wall_s"] = time.perf_counter() - t0
    if out["dr_rule_dt_s_median"]:  # the rule's explicit step over the thesis's fixed one
        out["dt_ratio_rule_to_thesis_median"] = out["dr_rule_dt_s_median"] / out[
            "dr_thesis_step_s"]
    out["dr_ranges"] = {k: list(v) for k, v in RANGES.items()}
    if not quick:
        phys = evaluate(base, samples, horizon=horizon)
        out["dr_physical_cable"] = {k: phys[k] for k in (
            "dr_unstable_fraction_thesis_step", "dr_unstable_fraction_rule",
            "dr_bound_s_min_median_max")}
    out.update(_env_rate(10 if quick else 60))
    return out
