"""The digital twin converges against an emulated robot over LCM (memq://), thesis Sec. 3.2.3.

The robot (:class:`FrictionJointLcmEmulator`, hidden damping and Coulomb friction, velocity
noise 1e-3 rad/s) and the twin get the same sinusoidal velocity reference; the twin sees the
robot only through ``lcmt_ura_joint_status`` on the LCM bus. Three joints keep the default run
short (``ura bench real2sim`` runs all seven).
"""

from __future__ import annotations

import numpy as np

from ura.systems.identification.twin import TwinSettings, default_arm, run_twin
from ura.systems.identification.twin_math import RHO


def test_twin_converges_against_the_emulated_robot_over_lcm():
    arm = default_arm().first(3)
    # a fixed 14 s: Eq. 3.19 is scale-invariant, so rho is reached (about 8 s) before the
    # last activated joint has converged in amplitude; the MAE is read at the end
    res = run_twin(arm, TwinSettings(), duration=14.0, url="memq://")
    assert res.matched > 1300  # the status stream arrived and was paired by utime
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
    assert abs(res.damping[0] - 1.0) > 1.0  # joint 1 adapted
