"""The "real" robot's recording by forward simulation of a Drake MultibodyPlant.

The identification (:mod:`.identify`) fits inverse dynamics + Eq. 3.18 to recorded torques.
Generating those torques with the same inverse-dynamics model and friction function would be an
"inverse crime" (the data lie exactly in the fitted family, up to the added noise). Here the
recording comes from a different computation, as a real robot's would:

* a **discrete** MultibodyPlant (``time_step`` 1 ms, Drake's SAP solver) of the registry Panda
  with the hidden inertial changes of :class:`~.excitation.HiddenTruth` applied to the plant
  Context (``SetSpatialInertiaInBodyFrame``: link mass scalings, the payload on the hand);
* the hidden friction as the :class:`~.friction.JointFriction` LeafSystem on the plant's
  ``applied_generalized_force`` (evaluated at the step's start state: explicit in time);
* the joint damping of the model file (0.003 N m s/rad per arm joint, 0.3 on the fingers),
  which the identification model does not have;
* the motor torques of a computed-torque controller (Drake's ``InverseDynamicsController`` on
  a *nominal* plant: no payload, no mass changes, no friction compensation; PD gains
  ``kp``, ``kd`` [1/s^2, 1/s]) that tracks the Fourier excitation; the fingers are held at their
  default opening by the same controller (measured travel ~1e-8 m).

Logged at ``log_period`` [s] (100 Hz default): the plant's arm q, qd and the controller's
generalized force (the "measured" motor torque: what the motors apply, friction included), each
with Gaussian noise (``tau_noise`` [N m], ``qd_noise`` [rad/s], ``q_noise`` [rad]).

**Mismatch this leaves** between the recording and the identification model (so the fit residual
sits somewhat above the noise floor): (1) time discretisation: the plant integrates with 1 ms
semi-implicit steps while the model is continuous inverse dynamics at the sampled state with qdd
estimated from noisy qd by a Savitzky-Golay derivative; (2) joint damping in the plant, not in
the model (partly absorbed by the friction slope); (3) the fingers are not rigid (prismatic
joints held by PD; the model keeps them at rest, a negligible effect here); (4) the motion is
the tracked one, not the commanded excitation (the identification uses the measured states).
Contact-free: the plant has no SceneGraph, so no contact or self-collision acts (the excitation,
+-0.6 rad around the home pose, is not checked for it); the reference stays >= 0.11 rad inside
the joint limits (bench and tests). Measured: the regressor fit's residual at 0.05 N m noise is
0.056 N m on the bench's 20 s record (tracking error 0.034 rad RMS); on the tests' 4 s record
0.0565 N m forward-simulated against 0.0536 N m for the same record made algebraically
(:func:`~.excitation.record_real_robot`).
"""

from __future__ import annotations

import numpy as np

from .data import Recording
from .excitation import HiddenTruth, apply_inertial_changes, fourier_excitation
from .regressor import PANDA_ARM_JOINTS, PANDA_BODIES, pi_to_spatial_inertia


def _build(truth: HiddenTruth, t_grid: np.ndarray, q_ref: np.ndarray, qd_ref: np.ndarray,
           qdd_ref: np.ndarray, time_step: float, kp: float, kd: float, log_period: float):
    """The diagram: real plant + friction + controller on a nominal plant + loggers."""
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.controllers import InverseDynamicsController
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import Adder, TrajectorySource, VectorLogSink
    from pydrake.trajectories import PiecewisePolynomial

    from ura.models.registry import add_model

    from .friction import JointFriction
    from .regressor import spatial_inertia_to_pi

    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(time_step))
    add_model(plant, "panda")
    plant.Finalize()
    nominal = MultibodyPlant(time_step)
    add_model(nominal, "panda")
    for j in list(nominal.GetJointIndices()):  # the controller wants a fully actuated model
        joint = nominal.get_joint(j)
        if joint.num_velocities() == 1:
            nominal.AddJointActuator(joint.name(), joint)
    nominal.Finalize()
    nq, nv = plant.num_positions(), plant.num_velocities()
    arm_q = np.array([plant.GetJointByName(j).position_start() for j in PANDA_ARM_JOINTS])
    arm_v = np.array([plant.GetJointByName(j).velocity_start() for j in PANDA_ARM_JOINTS])
    ctrl = builder.AddSystem(InverseDynamicsController(
        nominal, np.full(nv, kp), np.zeros(nv), np.full(nv, kd), True))
    friction = builder.AddSystem(JointFriction(plant, PANDA_ARM_JOINTS, truth.friction))
    adder = builder.AddSystem(Adder(2, nv))
    # desired state [q; v] and acceleration of all joints (fingers at their default, at rest)
    q_default = plant.GetDefaultPositions()
    xd = np.zeros((nq + nv, t_grid.size))
    xd[:nq] = q_default[:, None]
    xd[arm_q] = q_ref.T
    xd[nq + arm_v] = qd_ref.T
    ad = np.zeros((nv, t_grid.size))
    ad[arm_v] = qdd_ref.T
    src_x = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(t_grid, xd)))
    src_a = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(t_grid, ad)))
    builder.Connect(plant.get_state_output_port(), ctrl.get_input_port_estimated_state())
    builder.Connect(src_x.get_output_port(), ctrl.get_input_port_desired_state())
    builder.Connect(src_a.get_output_port(), ctrl.get_input_port_desired_acceleration())
    builder.Connect(plant.get_state_output_port(), friction.get_input_port())
    builder.Connect(ctrl.get_output_port_generalized_force(), adder.get_input_port(0))
    builder.Connect(friction.get_output_port(), adder.get_input_port(1))
    builder.Connect(adder.get_output_port(), plant.get_applied_generalized_force_input_port())
    log_x = builder.AddSystem(VectorLogSink(nq + nv, log_period))
    log_u = builder.AddSystem(VectorLogSink(nv, log_period))
    builder.Connect(plant.get_state_output_port(), log_x.get_input_port())
    builder.Connect(ctrl.get_output_port_generalized_force(), log_u.get_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    pc = plant.GetMyMutableContextFromRoot(context)
    # the hidden inertial changes, on the plant's Context
    bodies = [plant.GetBodyByName(b) for b in PANDA_BODIES]
    pi0 = np.concatenate([spatial_inertia_to_pi(b.CalcSpatialInertiaInBodyFrame(pc))
                          for b in bodies])
    pi = apply_inertial_changes(pi0, truth.link_scale, truth.payload_kg,
                                truth.payload_p).reshape(len(bodies), -1)
    for body, p in zip(bodies, pi, strict=True):
        body.SetSpatialInertiaInBodyFrame(pc, pi_to_spatial_inertia(p))
    x0 = xd[:, 0].copy()
    plant.SetPositionsAndVelocities(pc, x0)
    return diagram, context, log_x, log_u, arm_q, arm_v, nq


def simulate_real_robot(
    truth: HiddenTruth, q0: np.ndarray, duration: float, *, f0: float = 0.25,
    qd_max: float = 1.0, q_range: float = 0.6, seed: int = 3, time_step: float = 1e-3,
    kp: float = 400.0, kd: float = 40.0, log_period: float = 0.01, tau_noise: float = 0.05,
    qd_noise: float = 1e-3, q_noise: float = 1e-5, noise_seed: int = 1,
) -> tuple[Recording, dict[str, float]]:
    """Forward-simulates the hidden robot tracking a Fourier excitation (module docstring).

    ``q0`` (7,) [rad] the excitation's centre, ``duration`` [s]; ``f0``, ``qd_max``,
    ``q_range``, ``seed``: :func:`~.excitation.fourier_excitation`. Returns the noisy
    recording (100 Hz by default) and ``info``: ``tracking_rms_rad`` (RMS of q - q_ref over the
    record), ``sim_wall_seconds``, ``finger_max_travel_m`` (the fingers' largest excursion
    from their default opening).
    """
    import time

    from pydrake.systems.analysis import Simulator

    t_grid = np.arange(0.0, duration + 0.5 * time_step, time_step)
    q_ref, qd_ref, qdd_ref = fourier_excitation(t_grid, q0, f0=f0, qd_max=qd_max,
                                                q_range=q_range, seed=seed)
    diagram, context, log_x, log_u, arm_q, arm_v, nq = _build(
        truth, t_grid, q_ref, qd_ref, qdd_ref, time_step, kp, kd, log_period)
    start = time.perf_counter()
    sim = Simulator(diagram, context)
    sim.AdvanceTo(duration)
    wall = time.perf_counter() - start
    lx = log_x.FindLog(context)
    lu = log_u.FindLog(context)
    t = lx.sample_times()
    keep = t < duration - 0.5 * log_period  # whole periods only
    t, X, U = t[keep], lx.data()[:, keep].T, lu.data()[:, keep].T
    q, qd, tau = X[:, arm_q], X[:, nq + arm_v], U[:, arm_v]
    finger = np.setdiff1d(np.arange(nq), arm_q)
    q_default = X[0, finger]
    ref = np.interp(t, t_grid, np.arange(t_grid.size)).round().astype(int)
    info = {"tracking_rms_rad": float(np.sqrt(np.mean((q - q_ref[ref]) ** 2))),
            "sim_wall_seconds": wall,
            "finger_max_travel_m": float(np.abs(X[:, finger] - q_default).max())}
    rng = np.random.default_rng(noise_seed)
    rec = Recording(t, q + q_noise * rng.standard_normal(q.shape),
                    qd + qd_noise * rng.standard_normal(qd.shape),
                    tau + tau_noise * rng.standard_normal(tau.shape),
                    PANDA_ARM_JOINTS, source="forward-simulated real robot")
    return rec, info
