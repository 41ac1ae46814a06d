"""Simulated station: closed loop reaches targets; ports; bad input."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from ura.diagrams.app import collect_logs
from ura.diagrams.arms.joint_trajectory import build_joint_trajectory_diagram, tracking_metrics
from ura.diagrams.arms.station import ROBOT_OUTPUTS, make_station
from ura.diagrams.scenario import RobotSpec, ScenarioError, load_scenario
from ura.diagrams.scenario_apps import JointTrajectory

Q0 = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
TARGET = np.array([0.4, -0.2, 0.3, -1.8, 0.2, 1.9, 1.1])


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("panda_joint_trajectory")


def run_constant(scenario, mode: str, command: np.ndarray, duration: float):
    s = dc.replace(scenario, robots=[dc.replace(scenario.robots[0], control_mode=mode)],
                   app=JointTrajectory())
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(s))
    source = builder.AddSystem(ConstantVectorSource(command))
    builder.Connect(source.get_output_port(), station.GetInputPort(f"panda.{mode}_command"))
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(duration)
    ctx = station.GetMyContextFromRoot(sim.get_context())
    return (station.GetOutputPort("panda.position_measured").Eval(ctx),
            station.GetOutputPort("panda.velocity_estimated").Eval(ctx), station, ctx)


def test_position_mode_reaches_target_within_1mrad(scenario) -> None:
    q, v, _, _ = run_constant(scenario, "position", TARGET, 3.0)
    assert np.max(np.abs(q - TARGET)) < 1e-3
    assert np.max(np.abs(v)) < 1e-2


def test_velocity_mode_integrates_command(scenario) -> None:
    rate = np.array([0.1, 0.0, -0.1, 0.05, 0.0, 0.0, 0.1])
    q, v, station, _ = run_constant(scenario, "velocity", rate, 1.0)
    np.testing.assert_allclose(q, np.array(Q0) + rate * 1.0, atol=5e-3)
    np.testing.assert_allclose(v, rate, atol=5e-3)


def test_holds_against_gravity_at_start(scenario) -> None:
    # With gravity compensation the arm holds its initial configuration with no command change.
    q, v, _, _ = run_constant(scenario, "position", np.array(Q0), 1.0)
    assert np.max(np.abs(q - np.array(Q0))) < 1e-4


def test_default_trajectory_tracks(scenario) -> None:
    s = dc.replace(scenario, duration=8.0)
    app = build_joint_trajectory_diagram(s)
    sim = Simulator(app.diagram)
    sim.AdvanceTo(s.duration)
    data = collect_logs(app, sim.get_context())
    m = tracking_metrics(app, data)["panda"]
    assert m["final_error_rad"] < 1e-3
    assert m["max_tracking_error_rad"] < 0.02
    # The logs are consistent: the commanded signal is the spline itself.
    np.testing.assert_allclose(data["panda.position_commanded"][-1],
                               np.asarray(s.trajectories[0].positions[-1]), atol=1e-9)


def test_meshcat_scene_has_every_panda_link(scenario) -> None:
    from pydrake.geometry import Meshcat

    meshcat = Meshcat()
    app = build_joint_trajectory_diagram(dc.replace(scenario, duration=0.1), meshcat=meshcat)
    Simulator(app.diagram).AdvanceTo(0.1)
    for k in range(8):
        assert meshcat.HasPath(f"/drake/visualizer/panda/panda_link{k}"), k


def test_ports_named_per_robot(scenario) -> None:
    station = make_station(scenario)
    outputs = {station.get_output_port(i).get_name() for i in range(station.num_output_ports())}
    inputs = {station.get_input_port(i).get_name() for i in range(station.num_input_ports())}
    # per robot, plus the plant's body kinematics and external forces, once
    assert outputs == {f"panda.{p}" for p in ROBOT_OUTPUTS} | {"body_poses",
                                                               "body_spatial_velocities"}
    assert inputs == {"panda.position_command", "applied_spatial_force"}
    assert station.GetOutputPort("panda.state_estimated").size() == 14


def test_unknown_robot_lists_drivable_instances(scenario) -> None:
    s = dc.replace(scenario, robots=[RobotSpec(name="pandaa")], app=JointTrajectory())
    with pytest.raises(ScenarioError, match=r"no model instance 'pandaa'.*\['panda'\]"):
        make_station(s)


def test_q0_outside_limits_is_refused(scenario) -> None:
    bad = list(Q0)
    bad[3] = 0.5  # panda_joint4 upper limit is -0.0698 rad
    s = dc.replace(scenario, robots=[dc.replace(scenario.robots[0], q0=bad)], app=JointTrajectory())
    with pytest.raises(ScenarioError, match="panda_joint4"):
        make_station(s)


def test_wrong_gain_count_is_refused(scenario) -> None:
    s = dc.replace(scenario, robots=[dc.replace(scenario.robots[0], kp=[1.0, 2.0])],
                   app=JointTrajectory())
    with pytest.raises(ScenarioError, match="kp and kd need 7 values"):
        make_station(s)


def test_diff_drive_base_obeys_the_unicycle_model() -> None:
    """body_velocity mode on the TIAGo base: constant (v, omega) drives the closed-form arc,
    with (almost) no lateral slip."""
    from ura.diagrams.scenario import ModelSpec, Scenario

    s = Scenario(name="base", models=[ModelSpec(model="tiago_base")],
                 robots=[RobotSpec(name="tiago_base", control_mode="body_velocity")])
    v, w, T = 0.5, 0.4, 4.0
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(s))
    src = builder.AddSystem(ConstantVectorSource(np.array([v, w])))
    builder.Connect(src.get_output_port(), station.GetInputPort("tiago_base.body_velocity_command"))
    sim = Simulator(builder.Build())
    ctx = station.GetMyContextFromRoot(sim.get_context())
    lateral = []
    for t in np.arange(0.1, T + 1e-9, 0.1):
        sim.AdvanceTo(t)
        x, y, th = station.GetOutputPort("tiago_base.position_measured").Eval(ctx)
        xd, yd, _ = station.GetOutputPort("tiago_base.velocity_estimated").Eval(ctx)
        lateral.append(-np.sin(th) * xd + np.cos(th) * yd)
    expected = np.array([v / w * np.sin(w * T), v / w * (1 - np.cos(w * T)), w * T])
    np.testing.assert_allclose([x, y, th], expected, atol=0.01)
    assert np.max(np.abs(lateral)) < 0.01  # [m/s]


def test_body_velocity_needs_a_base(scenario) -> None:
    s = dc.replace(scenario, robots=[dc.replace(scenario.robots[0],
                                                control_mode="body_velocity")],
                   app=JointTrajectory())
    with pytest.raises(ScenarioError, match="body_velocity needs a mobile base"):
        make_station(s)


def test_meshcat_shows_display_meshes_cameras_keep_the_full_ones(scenario) -> None:
    """With a visualizer the illustration role draws the derived display meshes; perception
    (depth cameras) and proximity keep the converted meshes the RDF weights were trained on.
    Without one the plant's geometry is untouched."""
    import os

    from pydrake.geometry import Mesh, Meshcat, Role

    from ura.models import display

    def mesh_files(station, role):
        inspector = station.scene_graph.model_inspector()
        out = []
        for g in inspector.GetAllGeometryIds(role):
            shape = inspector.GetShape(g)
            if isinstance(shape, Mesh):
                out.append(str(shape.source().path()))
        return out

    marker = f"{os.sep}{display.GROUP}{os.sep}"
    plain = make_station(scenario)
    shown = make_station(scenario, meshcat=Meshcat())
    for role in (Role.kPerception, Role.kProximity):
        assert sorted(mesh_files(shown, role)) == sorted(mesh_files(plain, role))
        assert not any(marker in f for f in mesh_files(shown, role))
    illustrated = mesh_files(shown, Role.kIllustration)
    assert len(illustrated) == len(mesh_files(plain, Role.kIllustration)) == 11
    assert all(marker in f for f in illustrated)
    assert not any(marker in f for f in mesh_files(plain, Role.kIllustration))
