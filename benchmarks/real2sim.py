"""``ura bench real2sim``: identification (thesis Eq. 3.17, Sec. 3.2.2) and the digital twin
(Sec. 3.2.3) on emulated hardware with hidden parameters.

Identification: the registry Panda with :class:`~ura.systems.identification.excitation.
HiddenTruth` (Table 3.4's identified friction, a 0.6 kg payload in the hand, link 4 +10 % and
link 6 -10 % mass), FORWARD-SIMULATED (:func:`~ura.systems.identification.forward.
simulate_real_robot`: 1 ms discrete Drake plant with the changes on its Context, the
JointFriction system, the model file's joint damping, a computed-torque controller on the
nominal model) tracking a seeded 5-harmonic Fourier excitation (|qd| <= 1 rad/s, +-0.6 rad
around the home pose), logged at 100 Hz with torque noise ``noise_torque_std`` (0.05 N m) and
velocity noise 1e-3 rad/s; accelerations estimated from the noisy velocities. The recording is
not made by the fitted model: what separates them (time discretisation, damping, finger joints,
tracked instead of commanded motion) is listed in that module and keeps the residual somewhat
above the noise floor. ``sim_*``: the simulation's wall time and tracking error.
Both methods fit the same recording (:mod:`ura.systems.identification.identify`):

* ``de``: (a) the thesis's stochastic search, scipy ``differential_evolution`` (seed 0, Sobol
  init, no gradient polish) on Eq. 3.17 over phi_1..3 per joint + payload + body mass scales;
* ``regressor``: (b) the base-parameter least squares with variable projection over the
  friction's phi_2, phi_3 (initial guess: Table 3.4's "old" values).

``*_seconds``: host wall time of the optimisation alone; the shared regressor build (Drake
inverse dynamics on unit parameter perturbations, which the DE's objective evaluates through
too) is ``regressor_build_seconds``. ``*_torque_rmse`` [N m]: fit residual on the data
(the noise floor is ``noise_torque_std``); parameter errors against the hidden truth as in
:func:`~ura.systems.identification.identify.parameter_errors` (phi errors over joints 1-6;
joint 7's phi_2 = 1.7 s/rad makes only its slope identifiable).

Twin: :func:`~ura.systems.identification.twin.run_twin` on the 7-joint default arm (3 joints in
quick mode) over memq:// LCM. The emulated robot's friction is Stribeck (static 1.3 x the
kinetic mu, v_s 0.05 rad/s), a structure the twin's viscous + Coulomb model lacks
(``twin_model_matches_robot_structure``: false): the twin's friction is an effective value
between the kinetic ``twin_hidden_friction`` and ``twin_hidden_static_friction``, and its
damping need not match ``twin_hidden_damping``. ``twin_seconds_to_rho`` is simulated time
until every joint was active with Eq. 3.19 >= 0.9; ``twin_velocity_mae`` [rad/s] per joint
over the last 200 samples at the end of the run (velocity noise 1e-3 rad/s: E|noise| = 0.8e-3).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np


def _identification(quick: bool) -> dict[str, Any]:
    from pydrake.multibody.plant import MultibodyPlant

    from ura.models.registry import add_model
    from ura.systems.hardware.emulators import PANDA_HOME, PANDA_LOWER, PANDA_UPPER
    from ura.systems.identification.excitation import HiddenTruth
    from ura.systems.identification.forward import simulate_real_robot
    from ura.systems.identification.identify import (
        identify_de,
        identify_regressor,
        model_base,
        parameter_errors,
        prepare,
    )
    from ura.systems.identification.regressor import InverseDynamicsModel

    noise = 0.05
    duration = 4.0 if quick else 20.0
    de_opts = dict(maxiter=30, popsize=6) if quick else dict(maxiter=400, popsize=12)
    plant = MultibodyPlant(0.0)
    add_model(plant, "panda")
    plant.Finalize()
    model = InverseDynamicsModel(plant)
    base = model_base(model, PANDA_LOWER, PANDA_UPPER, num=40 if quick else 200)
    truth = HiddenTruth()
    rec, info = simulate_real_robot(truth, PANDA_HOME, duration,
                                    f0=1.0 / duration if not quick else 0.25, qd_max=1.0,
                                    q_range=0.6, seed=3, tau_noise=noise)
    data = prepare(model, rec, base)
    beta_true = base.beta(truth.pi(model))
    out: dict[str, Any] = {
        "noise_torque_std": noise, "samples": int(rec.num_samples), "record_s": duration,
        "base_parameters": base.rank, "regressor_build_seconds": data.build_seconds,
        "recording": "forward simulation (1 ms discrete plant, computed-torque tracking)",
        "sim_wall_seconds": info["sim_wall_seconds"],
        "sim_tracking_rms_rad": info["tracking_rms_rad"],
    }
    for name, fn in (("regressor", lambda: identify_regressor(data)),
                     ("de", lambda: identify_de(data, seed=0, **de_opts))):
        res = fn()
        out[f"{name}_seconds"] = res.seconds
        out[f"{name}_torque_rmse"] = res.torque_rmse
        out[f"{name}_evaluations"] = res.evaluations
        out[f"{name}_errors"] = parameter_errors(res, beta_true, truth.friction, range(6))
        out[f"{name}_phi"] = np.round(res.friction.phi, 4).tolist()
    out["de_options"] = de_opts
    out["true_phi"] = truth.friction.phi.tolist()
    out["de_to_regressor_seconds_ratio"] = out["de_seconds"] / out["regressor_seconds"]
    return out


def _twin(quick: bool) -> dict[str, Any]:
    from ura.systems.identification.twin import TwinSettings, default_arm, run_twin

    arm = default_arm().first(3) if quick else default_arm()
    # quick: 14 s, the 3-joint run's rho time against the Stribeck robot is ~12 s
    duration = 14.0 if quick else 40.0
    res = run_twin(arm, TwinSettings(), duration=duration, url="memq://")
    return {
        "twin_joints": arm.num_joints,
        "twin_sim_seconds": duration,
        "twin_wall_seconds": res.wall_seconds,
        "twin_seconds_to_rho": res.seconds_to_rho,
        "twin_velocity_mae": res.velocity_mae.tolist(),
        "twin_initial_velocity_mae": res.initial_mae.tolist(),
        "twin_initial_correlation": res.initial_correlation.tolist(),
        "twin_damping": res.damping.tolist(),
        "twin_hidden_damping": res.hidden_damping.tolist(),
        "twin_friction": res.friction.tolist(),
        "twin_hidden_friction": res.hidden_friction.tolist(),
        "twin_hidden_static_friction": (arm.static_ratio * res.hidden_friction).tolist(),
        "twin_robot_friction_model": f"Stribeck: mu_s = {arm.static_ratio} mu, v_s = "
                                     f"{arm.stribeck_velocity} rad/s, viscous zeta",
        "twin_model_matches_robot_structure": arm.static_ratio == 1.0,
        "twin_estimator": "recursive prediction-error (RLS on log10 damping/friction with "
                          "output sensitivities), Pearson-gated curriculum T=200, rho=0.9",
    }


def run(quick: bool = False) -> dict[str, Any]:
    """Runs both parts; returns the JSON-ready result (module docstring)."""
    start = time.perf_counter()
    result: dict[str, Any] = {"quick": quick}
    result.update(_identification(quick))
    result.update(_twin(quick))
    result["wall_s"] = time.perf_counter() - start
    return result
