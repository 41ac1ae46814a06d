"""Identification of hidden friction and inertial parameters (thesis Eq. 3.17), both methods.

The "real" robot is the registry Panda with hidden changes (:class:`HiddenTruth`: Table 3.4's
identified friction, a 0.6 kg payload in the hand, link 4 +10 % and link 6 -10 % mass),
FORWARD-SIMULATED (:func:`~ura.systems.identification.forward.simulate_real_robot`: a 1 ms
discrete Drake plant with the changes on its Context, the JointFriction system, the model's
joint damping, a computed-torque controller on the nominal model) tracking a 4 s Fourier
excitation, logged at 100 Hz with torque noise 0.05 N m and velocity noise 1e-3 rad/s;
accelerations are estimated from the noisy velocities. So the recording is not made by the
model being fitted (no "inverse crime"). The full-length comparison is ``ura bench real2sim``.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

from ura.models.registry import add_model
from ura.systems.hardware.emulators import PANDA_HOME, PANDA_LOWER, PANDA_UPPER
from ura.systems.identification.excitation import HiddenTruth
from ura.systems.identification.forward import simulate_real_robot
from ura.systems.identification.friction import TABLE_3_4_OLD, FrictionParameters
from ura.systems.identification.identify import (
    IdentificationResult,
    eq_3_17,
    identify_de,
    identify_regressor,
    model_base,
    parameter_errors,
    prepare,
)
from ura.systems.identification.regressor import InverseDynamicsModel, add_point_mass

NOISE = 0.05  # [N m]


@pytest.fixture(scope="module")
def setup():
    plant = MultibodyPlant(0.0)
    add_model(plant, "panda")
    plant.Finalize()
    model = InverseDynamicsModel(plant)
    base = model_base(model, PANDA_LOWER, PANDA_UPPER, num=60)
    truth = HiddenTruth()
    rec, info = simulate_real_robot(truth, PANDA_HOME, 4.0, f0=0.25, qd_max=1.0, q_range=0.6,
                                    seed=3, tau_noise=NOISE)
    # the controller tracks (RMS error a few centi-radians: it knows neither the payload nor
    # the friction); the fingers stay put
    assert info["tracking_rms_rad"] < 0.1 and info["finger_max_travel_m"] < 1e-4
    data = prepare(model, rec, base)
    return model, base, truth, data


def test_regressor_is_drakes_inverse_dynamics(setup):
    model, base, _, _ = setup
    rng = np.random.default_rng(5)
    q, qd, qdd = model.random_states(20, rng, PANDA_LOWER, PANDA_UPPER)
    Y, tau_fixed = model.regressor(q, qd, qdd)
    pi = model.pi0.copy().reshape(-1, 10)
    pi[-1] = add_point_mass(pi[-1], 1.3, [0.01, -0.03, 0.1])
    pi[2] *= 1.2
    pi = pi.reshape(-1)
    tau = model.inverse_dynamics(q, qd, qdd, pi)
    scale = np.abs(tau).max()
    # linear in pi: equal to Drake's inverse dynamics up to rounding (1e-12 of the torques)
    np.testing.assert_allclose(Y @ pi + tau_fixed, tau, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(base.reduce(Y) @ base.beta(pi) + tau_fixed, tau, rtol=0,
                               atol=1e-9 * scale)
    assert 30 <= base.rank < model.num_parameters
    # Eq. 3.16 by another route: M(q) qdd + C(q, qd) qd - tau_g(q) from Drake's mass matrix,
    # bias term and gravity (CalcInverseDynamics alone omits gravity)
    plant, ctx = model.plant, model.plant.CreateDefaultContext()
    x = plant.GetPositions(ctx)
    for k in range(3):
        x[:7] = q[k]
        plant.SetPositions(ctx, x)
        plant.SetVelocities(ctx, np.r_[qd[k], 0.0, 0.0])
        tau_k = (plant.CalcMassMatrix(ctx)[:7, :7] @ qdd[k] + plant.CalcBiasTerm(ctx)[:7]
                 - plant.CalcGravityGeneralizedForces(ctx)[:7])
        np.testing.assert_allclose(model.inverse_dynamics(q[k], qd[k], qdd[k])[0], tau_k,
                                   rtol=0, atol=1e-9 * np.abs(tau_k).max())


def test_regressor_method_recovers_the_hidden_parameters(setup):
    model, base, truth, data = setup
    res = identify_regressor(data)
    # residual near the noise level: the noise is 0.05 N m, the fit has 46 parameters for
    # 2800 torques (~1 % below sigma); the acceleration estimate and the simulation's
    # mismatch (1 ms steps, joint damping, flexible fingers) add ~13 % (0.0565 measured)
    assert 0.9 * NOISE < res.torque_rmse < 1.3 * NOISE
    err = parameter_errors(res, base.beta(truth.pi(model)), truth.friction, joints=range(6))
    assert err["beta_rel_error"] < 0.05
    assert err["phi1_max_abs_error"] < 0.1  # [N m], of 1.2-3.4 N m (joints 1-6)
    assert err["phi2_max_rel_error"] < 0.15
    # phi_3 shifts the sigmoid: at 0.01 rad/s (Table 3.4) it changes the torque by ~0.1 N m
    # near rest only, so a 4 s record pins it loosely: the right sign on joints 1-6 and within
    # 80 % of each |phi_3| = 0.01 rad/s (phi_3 = 0, or the wrong sign, fails; measured: worst
    # 62 %, joint 5; the bench's 20 s record: within 35 %)
    est, tru = res.friction.phi[2, :6], truth.friction.phi[2, :6]
    assert np.all(np.sign(est) == np.sign(tru)), est
    assert np.max(np.abs(est / tru - 1)) < 0.8, est
    # joint 7 (phi_2 = 1.7 s/rad: nearly linear over |qd| <= 1 rad/s): only its slope
    assert err["slope_max_rel_error"] < 0.1


def test_differential_evolution_reduces_eq_3_17(setup):
    model, base, truth, data = setup
    nominal = data.Y @ data.pi0 + data.tau_fixed + FrictionParameters(TABLE_3_4_OLD).torque(
        data.qd)
    e_nominal = eq_3_17(nominal, data.tau)
    res: IdentificationResult = identify_de(data, seed=0, maxiter=40, popsize=6)
    e_de = eq_3_17(res.tau_pred, data.tau)
    # a short seeded search (40 generations): far below the nominal model's error, though
    # not at the noise floor (the benchmark runs the long search)
    assert e_de < 0.25 * e_nominal
    assert res.torque_rmse < 0.3 * np.sqrt(np.mean((nominal - data.tau) ** 2))
    # and the parameters move toward the hidden ones: the base parameters' error (nominal
    # 8.2 %, measured 1.9 %) and the hand's total mass (true 1.33 kg with the 0.6 kg payload,
    # nominal 0.73 kg; measured 1.44 kg)
    beta_true = base.beta(truth.pi(model))
    err = parameter_errors(res, beta_true, truth.friction, joints=range(6))
    nominal_beta_err = (np.linalg.norm(base.beta(model.pi0) - beta_true)
                        / np.linalg.norm(beta_true))
    assert err["beta_rel_error"] < min(0.04, 0.5 * nominal_beta_err)
    hand_mass_true = truth.pi(model)[-10]
    assert abs(res.pi[-10] - hand_mass_true) < 0.2  # [kg], nominal is 0.6 kg off
    again = identify_de(data, seed=0, maxiter=3, popsize=6)
    first = identify_de(data, seed=0, maxiter=3, popsize=6)
    np.testing.assert_allclose(again.friction.phi, first.friction.phi, rtol=0, atol=1e-12)
