"""The stations' ``body_poses`` / ``body_spatial_velocities`` / ``applied_spatial_force``
ports: the hardware station computes the first two from the measured state
(BodyKinematicsFromState), which must equal the simulated plant's own output ports."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from ura.diagrams.arms.station import make_station
from ura.diagrams.scenario import load_scenario
from ura.models.registry import configure_package_map, get_model
from ura.systems.common.body_kinematics import BodyKinematicsFromState


def test_body_kinematics_equal_the_plants_ports() -> None:
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    configure_package_map(parser.package_map())
    parser.AddModels(str(get_model("panda").path()))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("panda_link0"))
    plant.Finalize()
    system = BodyKinematicsFromState(plant)
    rng = np.random.default_rng(0)
    x = np.r_[rng.uniform(-1, 1, plant.num_positions()), rng.normal(0, 1, plant.num_velocities())]
    ctx = system.CreateDefaultContext()
    system.get_input_port().FixValue(ctx, x)
    pc = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(pc, x)
    poses = system.GetOutputPort("body_poses").Eval(ctx)
    vels = system.GetOutputPort("body_spatial_velocities").Eval(ctx)
    ref_p = plant.get_body_poses_output_port().Eval(pc)
    ref_v = plant.get_body_spatial_velocities_output_port().Eval(pc)
    assert len(poses) == len(ref_p) == plant.num_bodies()
    for a, b in zip(poses, ref_p, strict=True):
        assert np.allclose(a.GetAsMatrix4(), b.GetAsMatrix4(), atol=1e-12)
    for a, b in zip(vels, ref_v, strict=True):
        assert np.allclose(a.get_coeffs(), b.get_coeffs(), atol=1e-12)


def test_both_backends_export_the_body_ports() -> None:
    scenario = load_scenario("panda_joint_trajectory")
    for hardware in (False, True):
        station = make_station(scenario, hardware=hardware)
        assert station.HasInputPort("applied_spatial_force")
        ctx = station.CreateDefaultContext()
        poses = station.GetOutputPort("body_poses").Eval(ctx)
        assert len(poses) == station.plant.num_bodies()
