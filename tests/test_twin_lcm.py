"""The digital twin converges against an emulated robot over LCM (memq://), thesis Sec. 3.2.3.

The robot (:class:`FrictionJointLcmEmulator`, hidden damping and Stribeck friction - static
1.3 x the kinetic mu, a structure the twin's viscous + Coulomb model does not have - velocity
noise 1e-3 rad/s) and the twin get the same sinusoidal velocity reference; the twin sees the
robot only through ``lcmt_ura_joint_status`` on the LCM bus. Three joints keep the default run
short (``ura bench real2sim`` runs all seven). A second run gives the robot the twin's own
structure (``static_ratio=1``, Coulomb): only there are the hidden parameters recovered.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from ura.systems.identification.twin import TwinSettings, default_arm, run_twin
from ura.systems.identification.twin_math import RHO


def test_twin_converges_against_the_emulated_stribeck_robot_over_lcm():
    arm = default_arm().first(3)
    assert arm.static_ratio > 1.0  # the robot's friction is not the twin's model
    # a fixed 14 s: Eq. 3.19 is scale-invariant, so rho is reached (about 12 s here) before
    # the last activated joint has converged in amplitude; the MAE is read at the end
    res = run_twin(arm, TwinSettings(), duration=14.0, url="memq://")
    assert res.matched > 1300  # the status stream arrived and was paired by utime
    assert res.initial_correlation[0] < RHO
    assert res.seconds_to_rho is not None and res.active_joints == 3
    # the twin reproduces the robot's velocities in spite of the mismatch: within a few
    # times the noise (E|noise| = 0.8e-3 rad/s; measured 1.2-3.6e-3, the error sits at the
    # velocity reversals where Stribeck acts) and >= 50x below the nominal twin's
    assert np.all(res.velocity_mae < 5e-3)
    assert np.all(res.velocity_mae < res.initial_mae / 50)
    # its Coulomb mu stands for the Stribeck curve: between the kinetic mu and mu_s (measured
    # +13 to +30 %); its damping is NOT the hidden one (joint 1, which the reference barely
    # breaks away, trades it for friction down to the range's 1 N m s/rad): not asserted
    mu, mu_s = arm.friction, arm.static_ratio * arm.friction
    assert np.all(res.friction > 0.95 * mu) and np.all(res.friction < 1.05 * mu_s), res.friction


def test_twin_recovers_the_parameters_of_a_same_structure_robot():
    arm = dc.replace(default_arm().first(3), static_ratio=1.0)  # Coulomb: the twin's model
    res = run_twin(arm, TwinSettings(), duration=14.0, url="memq://")
    assert res.matched > 1300
    # the nominal twin (damping = friction = 1) does not pass the gate on joint 1: the
    # curriculum had to adapt before moving on
    assert res.initial_correlation[0] < RHO
    assert res.seconds_to_rho is not None and res.active_joints == 3
    # final velocity error at the noise level (E|noise| = 0.8e-3 rad/s; 2.5e-3 allows the
    # twin's 1 ms step vs the robot's 0.25 ms) and >= 50x below the nominal twin's
    assert np.all(res.velocity_mae < 2.5e-3)
    assert np.all(res.velocity_mae < res.initial_mae / 50)
    # the hidden parameters, to 10 % (noise and the step difference)
    np.testing.assert_allclose(res.damping, arm.damping, rtol=0.1)
    np.testing.assert_allclose(res.friction, arm.friction, rtol=0.1)


def test_twin_keeps_masked_joints_at_their_initial_values():
    arm = default_arm().first(2)
    # rho > 1 can never be reached: the curriculum stays on joint 1
    res = run_twin(arm, TwinSettings(rho=1.01), duration=4.0)
    assert res.active_joints == 1 and res.seconds_to_rho is None
    np.testing.assert_allclose([res.damping[1], res.friction[1]], [1.0, 1.0], rtol=1e-12)
    # joint 1 adapted: its friction (against the Stribeck robot its damping stays near the
    # range's 1 N m s/rad, see above)
    assert abs(res.friction[0] - 1.0) > 1.0
