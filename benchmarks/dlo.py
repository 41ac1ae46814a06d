"""``ura bench dlo``: stability-aware domain randomisation and the deposition env's speed.

* Domain randomisation (:func:`ura.systems.dlo.randomization.evaluate`): ``dr_samples``
  cables (E, n, A, k_d from the stated ranges), each simulated with the thesis's fixed explicit
  step (5 us) and with URA's rule (0.5 x the computed bound, or implicit Euler), each run at
  least max(0.1 s, 200 of its steps) (implicit Euler at 1 ms: 0.2 s). The top-level ``dr_*``
  keys are the PHYSICAL 0.9 m cable (Table 1.3 ``cable_r2``): there every sample's bound is
  >= 10x the thesis's step, so ``dr_unstable_fraction_thesis_step`` is expected 0. The ~2 cm
  cable whose length is FITTED to Table 3.1's five outcomes
  (:func:`~ura.systems.dlo.table.fitted_length`), where the thesis's step fails for part of
  the samples, is under ``dr_fitted_length_cable`` (the same keys, and the note).
* ``env_steps_per_s``: random-policy steps of :class:`ura.diagrams.dlo.env.DloDepositionEnv`
  (each step 50 ms of simulated time: the Panda station at 1 ms, the TP controller at 1 kHz,
  the cable), wall clock after the build and the first reset; ``env_guard_switches``: steps
  the env's energy guard redid with implicit Euler (diagrams/dlo/env.py, issue 17).

Ratios: ``dt_ratio_rule_to_thesis_median`` (the rule's median explicit step / 5 us) and
``env_real_time_ratio`` (simulated / wall seconds of the env).

Quick mode (budget <= 30 s): 100 physical + 40 fitted-length samples, 10 env steps; full: 400 +
400 samples, 60 env steps.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ura.systems.dlo.model import CableParams
from ura.systems.dlo.randomization import RANGES, evaluate
from ura.systems.dlo.table import FITTED_LENGTH_NOTE, fitted_length


def _env_rate(steps: int, seed: int = 0) -> dict[str, Any]:
    from ura.diagrams.dlo.env import DloDepositionEnv

    t0 = time.perf_counter()
    env = DloDepositionEnv()
    build = time.perf_counter() - t0
    env.reset(seed=seed)
    env.action_space.seed(seed)
    rewards = []
    switches = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        _, r, term, trunc, info = env.step(env.action_space.sample())
        rewards.append(r)
        switches += int(info["guard_switched"])
        if term or trunc:
            env.reset()
    wall = time.perf_counter() - t0
    return {"env_steps_per_s": steps / wall, "env_sim_s_per_step": env.cfg.env_dt,
            # simulated seconds per wall second of the env
            "env_real_time_ratio": steps * env.cfg.env_dt / wall,
            "env_build_s": build, "env_mean_reward": float(np.mean(rewards)),
            "env_integrator": env.choice.integrator, "env_guard_switches": switches}


def run(quick: bool = False) -> dict[str, Any]:
    base = CableParams()
    phys_n, fit_n = (100, 40) if quick else (400, 400)
    t0 = time.perf_counter()
    out: dict[str, Any] = evaluate(base, phys_n)
    out["dr_wall_s"] = time.perf_counter() - t0
    if out["dr_rule_dt_s_median"]:  # the rule's explicit step over the thesis's fixed one
        out["dt_ratio_rule_to_thesis_median"] = out["dr_rule_dt_s_median"] / out[
            "dr_thesis_step_s"]
    out["dr_ranges"] = {k: list(v) for k, v in RANGES.items()}
    t0 = time.perf_counter()
    fitted = evaluate(base.with_(length=fitted_length(base)), fit_n)
    fitted["dr_wall_s"] = time.perf_counter() - t0
    fitted["note"] = "cable length " + FITTED_LENGTH_NOTE
    out["dr_fitted_length_cable"] = fitted
    out.update(_env_rate(10 if quick else 60))
    return out
