"""CableSystem under Drake's integrators, and held by a plant body (the gripper feels it)."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import PrismaticJoint, SpatialInertia, UnitInertia
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, VectorLogSink

from ura.systems.dlo.model import CableParams, straight_cable
from ura.systems.dlo.stability import explicit_step_bound
from ura.systems.dlo.system import Attachment, CableSystem

SOFT = CableParams(youngs_modulus=12.6e6, n=6, damping=2e-3)  # Table 3.1 row 1, 6 masses


def _falling_cable(integrator: str, dt: float, horizon: float = 0.3,
                   log_period: float = 0.005) -> np.ndarray:
    """A cable anchored at one end, released horizontal; logs the energy (T, 5) every
    ``log_period`` [s] (the simulator shortens a fixed step to land on a publish time)."""
    x0 = straight_cable(SOFT, [0, 0, 1], [1, 0, 0])
    builder = DiagramBuilder()
    cable = builder.AddSystem(CableSystem(SOFT, x0, [Attachment(0, None, tuple(x0[0]))]))
    log = builder.AddSystem(VectorLogSink(5, log_period))
    builder.Connect(cable.GetOutputPort("energy"), log.get_input_port())
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    # Drake's names (pydrake binds them through ResetIntegratorFromFlags)
    scheme = {"rk3": "runge_kutta3", "rk5": "runge_kutta5", "radau": "radau3"}.get(
        integrator, integrator)
    integ = ResetIntegratorFromFlags(sim, scheme, dt)
    if integrator in ("implicit_euler", "radau"):
        integ.set_fixed_step_mode(True)
    elif integrator in ("rk3", "rk5"):
        integ.set_target_accuracy(1e-5)
    del ctx
    sim.AdvanceTo(horizon)
    return log.FindLog(sim.get_context()).data().T


@pytest.mark.parametrize("integrator,dt", [
    ("semi_explicit_euler", 2e-4), ("rk3", 1e-2), ("rk5", 1e-2),
    ("implicit_euler", 2e-3), ("radau", 2e-3)])
def test_energy_never_grows_without_input(integrator: str, dt: float) -> None:
    """Fixed anchor, no input: kinetic + elastic + gravity never exceeds its initial value
    (tolerance 0.2 % of M g L: the explicit step's O(dt^2) energy oscillation), and it falls
    (the cable swings down); the error-controlled schemes also conserve total = mech + dissipated
    within 1 %."""
    e = _falling_cable(integrator, dt)
    mech = e[:, 0] + e[:, 1] + e[:, 2]
    scale = SOFT.total_mass * SOFT.gravity * SOFT.length
    assert np.all(np.isfinite(e))
    assert mech.max() - mech[0] < 2e-3 * scale, (mech.max() - mech[0]) / scale
    assert e[-1, 2] < e[0, 2] - 0.2 * scale  # it fell
    assert e[:, 3].min() >= 0 and np.all(np.diff(e[:, 3]) >= -1e-12)
    if integrator in ("rk3", "rk5", "semi_explicit_euler"):
        assert np.ptp(e[:, 4]) < 1e-2 * scale, np.ptp(e[:, 4]) / scale


def _sliding_cable(p: CableParams) -> tuple[np.ndarray, np.ndarray]:
    """A 0.6 m cable anchored at one end (its anchored mass ringing on the attachment at
    0.5 m/s), 5 cm above the plate, thrown along +x at 0.3 m/s: it lands, slides with
    friction, bounces on the contact damper. RK5 (error-controlled, target accuracy 1e-7) for
    0.4 s; returns the energy log (T, 5) and the points log (T, 3n)."""
    x0 = straight_cable(p, [0, 0, 0.05], [1, 0, 0.02])
    builder = DiagramBuilder()
    cable = builder.AddSystem(CableSystem(p, x0, [Attachment(0, None, tuple(x0[0]))]))
    logs = [builder.AddSystem(VectorLogSink(k, 0.005)) for k in (5, 3 * p.n)]
    builder.Connect(cable.GetOutputPort("energy"), logs[0].get_input_port())
    builder.Connect(cable.GetOutputPort("points"), logs[1].get_input_port())
    sim = Simulator(builder.Build())
    v0 = np.zeros((p.n, 3))
    v0[:, 0] = 0.3
    v0[0] = (0.0, 0.5, 0.5)
    cable.set_positions(cable.GetMyMutableContextFromRoot(sim.get_mutable_context()), x0, v0)
    integ = ResetIntegratorFromFlags(sim, "runge_kutta5", 1e-3)
    integ.set_target_accuracy(1e-7)
    sim.AdvanceTo(0.4)
    return tuple(lg.FindLog(sim.get_context()).data().T for lg in logs)


def test_total_energy_is_conserved_with_contact_friction_and_attachment() -> None:
    """total = kinetic + elastic + gravity + dissipated (D = the integral of the dissipated
    power, >= 0: minus the power of every non-conservative force, so E_mech = E_0 - D) stays
    constant under RK5 with every channel on: k_d, the plate's contact damper and friction,
    the attachment damper. Tolerance 2e-5 M g L: RK5 at target accuracy 1e-7 (measured ~1e-7 to
    2e-6 M g L). Each channel dissipates a measurable share (the run without it loses less)."""
    p = CableParams(length=0.6, n=8, plate_z=0.0, youngs_modulus=10e6)
    scale = p.total_mass * p.gravity * p.length
    e, pts = _sliding_cable(p)
    assert np.ptp(e[:, 4]) < 2e-5 * scale, np.ptp(e[:, 4]) / scale
    mech = e[:, :3].sum(axis=1)
    assert mech[-1] == pytest.approx(mech[0] - e[-1, 3], abs=2e-5 * scale)  # E_mech = E_0 - D
    assert np.all(np.diff(e[:, 3]) >= -1e-12) and e[-1, 3] > 0.02 * scale
    assert pts[:, 2::3].min() < p.plate_z + p.radius  # it touched the plate
    for off in ({"friction": 0.0}, {"contact_damping": 0.0}, {"attachment_damping": 0.0}):
        e_off, _ = _sliding_cable(p.with_(**off))
        assert np.ptp(e_off[:, 4]) < 2e-5 * scale, (off, np.ptp(e_off[:, 4]) / scale)
        assert e_off[-1, 3] < e[-1, 3] - 1e-3 * scale, (off, e_off[-1, 3], e[-1, 3])


def test_drake_semi_explicit_euler_blows_up_above_the_bound() -> None:
    """Drake's SemiExplicitEulerIntegrator at 1.3x the computed bound diverges (the bound is
    the scheme's, not just our kernel's). Logged every 5 steps: a publish period that is not a
    multiple of dt makes the simulator shorten steps to land on it, i.e. a smaller mean step."""
    x0 = straight_cable(SOFT, [0, 0, 1], [1, 0, 0])
    bound = explicit_step_bound(SOFT, x0, np.array([0]))
    e = _falling_cable("semi_explicit_euler", 1.3 * bound, horizon=0.1, log_period=5 * 1.3 * bound)
    mech = e[:, 0] + e[:, 1] + e[:, 2]
    assert not np.all(np.isfinite(mech)) or mech.max() > mech[0] + 10.0 * abs(mech[0])


def test_hanging_cable_pulls_the_gripper_with_its_weight() -> None:
    """A plant body on a vertical prismatic joint holds the cable's top end through the
    spatial-force port; its actuator pushes up with (body + cable) weight. Settled, the
    reaction force at the attachment equals the cable's weight (1 %) and the body stays put
    (it feels the cable: without the cable force it would accelerate upward at M_c g / M_b)."""
    p = CableParams(youngs_modulus=2e6, n=8, damping=0.2)  # k_d / m = 31 1/s: settles fast
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=1e-3)
    body = plant.AddRigidBody("gripper", SpatialInertia.MakeFromCentralInertia(
        0.5, np.zeros(3), UnitInertia.SolidBox(0.05, 0.05, 0.05) * 0.5))
    joint = plant.AddJoint(PrismaticJoint("lift", plant.world_frame(), body.body_frame(),
                                          [0, 0, 1]))
    plant.AddJointActuator("lift", joint)
    plant.Finalize()
    x0 = straight_cable(p, [0, 0, 0], [0, 0, -1])
    cable = builder.AddSystem(CableSystem(p, x0, [Attachment(0, int(body.index()))]))
    builder.Connect(plant.get_body_poses_output_port(), cable.GetInputPort("body_poses"))
    builder.Connect(plant.get_body_spatial_velocities_output_port(),
                    cable.GetInputPort("body_spatial_velocities"))
    builder.Connect(cable.GetOutputPort("spatial_forces"),
                    plant.get_applied_spatial_force_input_port())
    weight = p.total_mass * p.gravity
    push = builder.AddSystem(ConstantVectorSource([0.5 * p.gravity + weight]))
    builder.Connect(push.get_output_port(), plant.get_actuation_input_port())
    diagram = builder.Build()
    sim = Simulator(diagram)
    # fixed 0.4 ms semi-explicit Euler: below the cable + attachment bound (~1 ms)
    ResetIntegratorFromFlags(sim, "semi_explicit_euler", 4e-4)
    sim.AdvanceTo(1.0)
    ctx = sim.get_context()
    forces = cable.GetOutputPort("spatial_forces").Eval(cable.GetMyContextFromRoot(ctx))
    fz = forces[0].F_Bq_W.translational()[2]
    assert fz == pytest.approx(-weight, rel=0.01), (fz, weight)
    z = plant.GetPositions(plant.GetMyContextFromRoot(ctx))[0]
    vz = plant.GetVelocities(plant.GetMyContextFromRoot(ctx))[0]
    # unbalanced by the cable's weight it would rise 0.5 a t^2 = 0.5 (weight / 0.5) 1 s^2
    # (0.45 m); it moves ~1 cm while the cable's tension builds up, then rests
    assert abs(z) < 0.05 * 0.5 * weight / 0.5 * 1.0, z
    assert abs(vz) < 0.01, vz
    pts = cable.GetOutputPort("points").Eval(cable.GetMyContextFromRoot(ctx)).reshape(-1, 3)
    assert pts[-1, 2] < z - 0.95 * p.length  # it hangs below the gripper


def test_cable_held_at_both_ends_shares_its_weight() -> None:
    """Two plant bodies (welded, 0.8 m apart) hold the ends of a 0.9 m cable: settled, the two
    vertical reactions add up to the cable's weight (1 %), the horizontal ones cancel (the
    catenary's constant horizontal tension) and are not zero."""
    p = CableParams(youngs_modulus=2e6, n=10, damping=0.2)
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=1e-3)
    bodies = []
    for k, x in enumerate((0.0, 0.8)):
        b = plant.AddRigidBody(f"holder{k}", SpatialInertia.SolidBoxWithMass(0.5, .05, .05, .05))
        plant.WeldFrames(plant.world_frame(), b.body_frame(), RigidTransform([x, 0.0, 1.0]))
        bodies.append(b)
    plant.Finalize()
    s = np.linspace(0.0, 1.0, p.n)
    sag = 0.173  # parabola of span 0.8 m and arc length ~0.9 m: span + 8 sag^2 / (3 span)
    x0 = np.c_[0.8 * s, np.zeros(p.n), 1.0 - 4.0 * sag * s * (1.0 - s)]
    cable = builder.AddSystem(CableSystem(p, x0, [Attachment(0, int(bodies[0].index())),
                                                  Attachment(-1, int(bodies[1].index()))]))
    builder.Connect(plant.get_body_poses_output_port(), cable.GetInputPort("body_poses"))
    builder.Connect(plant.get_body_spatial_velocities_output_port(),
                    cable.GetInputPort("body_spatial_velocities"))
    builder.Connect(cable.GetOutputPort("spatial_forces"),
                    plant.get_applied_spatial_force_input_port())
    sim = Simulator(builder.Build())
    ResetIntegratorFromFlags(sim, "semi_explicit_euler", 4e-4)
    sim.AdvanceTo(1.0)
    forces = cable.GetOutputPort("spatial_forces").Eval(
        cable.GetMyContextFromRoot(sim.get_context()))
    f = np.array([F.F_Bq_W.translational() for F in forces])
    weight = p.total_mass * p.gravity
    assert f[:, 2].sum() == pytest.approx(-weight, rel=0.01)
    assert abs(f[0, 0] + f[1, 0]) < 0.01 * weight and f[0, 0] > 0.05 * weight  # pulled inward
