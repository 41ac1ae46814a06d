"""Sigmoid joint friction (thesis Eq. 3.18) and its LeafSystem on a Panda plant."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.plant import DiscreteContactApproximation, MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import VectorLogSink

from ura.models.registry import add_model
from ura.systems.identification.friction import (
    TABLE_3_4_NEW,
    FrictionParameters,
    JointFriction,
    sigmoid_friction,
    static_friction,
)

ARM = [f"panda_joint{i}" for i in range(1, 8)]
DT = 5e-4  # [s] plant step


def test_eq_3_18_zero_at_rest_asymmetric_and_saturating():
    phi1, phi2, phi3 = 2.0, 10.0, 0.05
    assert abs(sigmoid_friction(0.0, phi1, phi2, phi3)) < 1e-15  # by construction
    fast = sigmoid_friction(np.array([-5.0, 5.0]), phi1, phi2, phi3)
    # saturates at phi1 (1 - sigma(phi2 phi3)) forward and -phi1 sigma(phi2 phi3) backward
    c = 1.0 / (1.0 + np.exp(-phi2 * phi3))
    np.testing.assert_allclose(fast, [-phi1 * c, phi1 * (1 - c)], rtol=1e-9)
    assert fast[1] < -fast[0]  # phi3 > 0: asymmetric (less torque forwards)
    # static term: +-f_s beyond a few v_s, odd
    s = static_friction(np.array([-0.1, 0.1]), 0.7, 0.01)
    np.testing.assert_allclose(s, [-0.7, 0.7], rtol=1e-6)


def _spin_down(enabled_joint1: bool, v0: float = 1.0, t_end: float = 1.2):
    # a discrete (SAP) plant: the Panda hand's mimic finger is a constraint, and SAP can
    # lock joints, so joint 1 turns alone about its vertical axis
    plant = MultibodyPlant(DT)
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
    add_model(plant, "panda")
    for name in ARM:  # the model's own viscous joint damping would add to the friction
        plant.GetJointByName(name).set_default_damping(0.0)
    plant.Finalize()
    phi = TABLE_3_4_NEW.copy()
    params = FrictionParameters(phi)
    builder = DiagramBuilder()
    builder.AddSystem(plant)
    friction = builder.AddSystem(JointFriction(plant, ARM, params,
                                               enabled=[enabled_joint1] + [False] * 6))
    builder.Connect(plant.get_state_output_port(), friction.get_input_port())
    builder.Connect(friction.get_output_port(), plant.get_applied_generalized_force_input_port())
    log = builder.AddSystem(VectorLogSink(plant.num_positions() + plant.num_velocities(),
                                          publish_period=0.01))
    builder.Connect(plant.get_state_output_port(), log.get_input_port())
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    pctx = plant.GetMyMutableContextFromRoot(ctx)
    v = np.zeros(plant.num_velocities())
    v[0] = v0
    plant.SetVelocities(pctx, v)
    for name in ARM[1:] + ["panda_finger_joint1"]:  # finger 2 follows finger 1 (mimic)
        plant.GetJointByName(name).Lock(pctx)
    sim.AdvanceTo(t_end)
    data = log.FindLog(ctx)
    m11 = plant.CalcMassMatrix(plant.GetMyContextFromRoot(ctx))[0, 0]
    return data.sample_times(), data.data()[plant.num_positions()], m11, phi[:, 0]


def _closed_form_time(v, v0, m, phi):
    """Time for m v' = -tau_f(v) (Eq. 3.18) to go from v0 to v: integral of m dv / tau_f."""
    phi1, phi2, phi3 = phi
    c = 1.0 / (1.0 + np.exp(-phi2 * phi3))
    a = 1.0 - c

    def antiderivative(s):
        return -s / c + np.log(np.abs(a * np.exp(s) - c)) / (c * a)

    return m / (phi1 * phi2) * (antiderivative(phi2 * (v0 + phi3))
                                - antiderivative(phi2 * (v + phi3)))


def test_joint_with_friction_decelerates_as_the_closed_form_predicts():
    t, v, m11, phi = _spin_down(True)
    # joint 1's axis is vertical and the other joints are locked, so its inertia M11 is
    # constant and m11 dv/dt = -tau_f(v) has the closed-form time t(v) above
    mask = (v < 0.95) & (v > 0.1)
    assert mask.sum() > 20
    predicted = _closed_form_time(v[mask], 1.0, m11, phi)
    # tolerance: the plant's implicit step (DT) lags the continuous solution by O(DT) per
    # unit of time; 1 % of the elapsed time plus 2 steps covers it
    np.testing.assert_allclose(predicted, t[mask], rtol=0.01, atol=2 * DT)


def test_friction_switched_off_per_joint_keeps_the_joint_spinning():
    t, v, _, _ = _spin_down(False, t_end=0.6)
    # no friction on joint 1 (and its inertia constant): its velocity is conserved; the
    # bound allows the SAP solver's tolerance
    assert np.max(np.abs(v - 1.0)) < 1e-6


def test_joint_friction_rejects_bad_sizes():
    plant = MultibodyPlant(0.0)
    add_model(plant, "panda")
    plant.Finalize()
    with pytest.raises(ValueError, match="friction parameter columns"):
        JointFriction(plant, ARM[:3], FrictionParameters(TABLE_3_4_NEW))
    with pytest.raises(ValueError, match="3 rows"):
        FrictionParameters(np.zeros((2, 7)))
