"""The URA station: one Diagram, two backends, the same exported ports.

``make_station(scenario, meshcat=None, hardware=False, lcm=None)`` returns a :class:`Station`
(a Drake Diagram) exporting, for every robot ``R`` of the scenario:

========================  =====  ===========================================================
port                      kind   meaning
========================  =====  ===========================================================
``R.position_command``    in     (n,) joint position command [rad]   (control_mode=position)
``R.velocity_command``    in     (n,) joint velocity command [rad/s] (control_mode=velocity)
``R.body_velocity_command`` in   mobile bases (control_mode=body_velocity): body twist
                                 (v_x, omega) diff-drive / (v_x, v_y, omega) omni [m/s, rad/s],
                                 then the other joints' velocities [rad/s]
``R.position_commanded``  out    (n,) position target the driver is tracking [rad]
``R.position_measured``   out    (n,) measured joint positions [rad]
``R.velocity_estimated``  out    (n,) joint velocities [rad/s]
``R.state_estimated``     out    (2n,) [q; v]
``R.torque_measured``     out    (n,) joint torques applied by the actuators [N m]
========================  =====  ===========================================================

n is the number of controlled joints (RobotInfo.joint_names, in that order). The station also
exports, once, ``body_poses`` / ``body_spatial_velocities`` (out: the plant's lists X_WB, V_WB per
BodyIndex; hardware: computed from the measured joints) and ``applied_spatial_force`` (in: a list
of ExternallyAppliedSpatialForce on plant bodies, e.g. a simulated cable held by a gripper;
ignored on hardware, where the world applies its own forces). For every
``cameras`` entry C the station also exports ``C.point_cloud`` (a Drake PointCloud [m] in the
world frame; simulation: a rendered depth camera; hardware: Drake
``lcmt_point_cloud`` messages), and ``moving_obstacles`` are simulated bodies following their
scripted paths (see :mod:`.station_perception`).

Simulation backend: a discrete MultibodyPlant + SceneGraph; each robot gets a discrete driver
(:class:`SimJointDriver`) feeding the plant's implicit PD actuators, plus gravity compensation
from Drake's InverseDynamics on a controller plant of that robot alone (so an unmodelled payload
shows up as a tracking error, as on the real arm). Joints that are not controlled (e.g. the
Panda's fingers) are held by PD at their default positions.

Hardware backend: the same ports backed by LCM (Drake's Panda interface for Franka arms, URA's
joint interface for the rest), with a status watchdog per robot that commands a stop and raises
when status stops arriving. A plant (not simulated) turns measured positions into geometry poses,
so Meshcat shows the real robot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role, SceneGraph
from pydrake.lcm import DrakeLcm
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    ExternallyAppliedSpatialForce,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import JointActuatorIndex, PdControllerGains
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Demultiplexer, MatrixGain

from ura import models
from ura.models.display import use_display_meshes
from ura.systems.drivers.joint_driver import BODY_VELOCITY, JointMap, command_size
from ura.systems.drivers.sim_joint_driver import SimJointDriver

from ..scenario import RobotSpec, Scenario, ScenarioError
from .station_perception import (
    add_camera_lcm,
    add_camera_sim,
    add_obstacle_drive,
    add_obstacle_model,
    check_obstacles,
)

# Gains for joints that are held, not controlled (e.g. Panda fingers) [N/m], [N s/m].
_HELD_KP = 200.0
_HELD_KD = 5.0
_HELD_EFFORT = 100.0

ROBOT_OUTPUTS = (
    "position_commanded",
    "position_measured",
    "velocity_estimated",
    "state_estimated",
    "torque_measured",
)


def command_port_name(robot: str, control_mode: str) -> str:
    """Name of the station input port that commands ``robot`` in ``control_mode``."""
    return f"{robot}.{control_mode}_command"


@dataclass
class StationRobot:
    """What the station knows about one driven robot."""

    name: str
    model: str  # registry robot model (RobotInfo source)
    info: models.RobotInfo
    spec: RobotSpec
    q0: np.ndarray  # (n,) initial positions [rad]
    q_lower: np.ndarray  # (n,) [rad]
    q_upper: np.ndarray  # (n,) [rad]
    command_channel: str
    status_channel: str

    @property
    def num_joints(self) -> int:
        return len(self.info.joint_names)

    @property
    def command_port(self) -> str:
        return command_port_name(self.name, self.spec.control_mode)

    @property
    def command_size(self) -> int:
        return command_size(self.spec.control_mode, self.num_joints, self.info.base_type)

    @property
    def command_names(self) -> tuple[str, ...]:
        """What each entry of the command vector is (for logs, plots and LCM messages)."""
        if self.spec.control_mode != BODY_VELOCITY:
            return self.info.joint_names
        base = ("v_x", "omega") if self.info.base_type == "diff_drive" else (
            "v_x", "v_y", "omega")
        return base + self.info.joint_names[3:]


class Station(Diagram):
    """The station Diagram; also carries its plant, robots and (hardware) LCM handles."""

    def __init__(self) -> None:
        super().__init__()
        self.scenario: Scenario | None = None
        self.hardware = False
        self.plant: MultibodyPlant | None = None
        self.scene_graph: SceneGraph | None = None
        self.robots: dict[str, StationRobot] = {}
        self.lcm: DrakeLcm | None = None
        self.hardware_ports: dict[str, object] = {}
        self.visualizer: MeshcatVisualizer | None = None
        self._keep_alive: list[object] = []

    @property
    def diagram(self) -> Diagram:
        """The station itself (the station protocol of :mod:`.station_protocol`)."""
        return self

    @property
    def backend(self) -> str:
        return "hardware" if self.hardware else "simulation"

    def robot(self, name: str) -> StationRobot:
        if name not in self.robots:
            raise KeyError(f"no robot '{name}' in the station; robots: {sorted(self.robots)}")
        return self.robots[name]


# ----------------------------------------------------------------------------- model loading


def _pose(spec_pose) -> RigidTransform:
    rpy = RollPitchYaw(np.deg2rad(np.asarray(spec_pose.rpy_deg, dtype=float)))
    return RigidTransform(rpy, np.asarray(spec_pose.translation, dtype=float))


def _load_models(plant: MultibodyPlant, scenario: Scenario) -> dict[str, tuple[str, object]]:
    """Add every scenario model; returns {instance name: (robot model name, instance index)}."""
    instances: dict[str, tuple[str, object]] = {}
    for i, spec in enumerate(scenario.models):
        info = models.get_model(spec.model)  # UnknownModelError lists the known models
        parent = None
        if spec.parent != "world":
            if "::" not in spec.parent:
                raise ScenarioError(
                    f"models[{i}].parent: '{spec.parent}' must be 'world' or 'INSTANCE::FRAME'"
                )
            inst_name, frame_name = spec.parent.split("::", 1)
            if not plant.HasModelInstanceNamed(inst_name):
                raise ScenarioError(
                    f"models[{i}].parent: no model instance '{inst_name}' loaded before it; "
                    f"loaded: {sorted(instances)}"
                )
            parent = plant.GetFrameByName(frame_name, plant.GetModelInstanceByName(inst_name))
        added = models.add_model(
            plant, spec.model, instance_name=spec.name or None, X_PB=_pose(spec.X_PB),
            parent_frame=parent,
        )
        for inst_name, index in added.items():
            robot_model = info.instances.get(inst_name)
            if robot_model is None and spec.name and len(info.instances) == 1:
                robot_model = next(iter(info.instances.values()))
            instances[inst_name] = (robot_model or "", index)
    return instances


def _actuators(plant: MultibodyPlant, instance) -> list:
    """The instance's joint actuators in index order (GetJointActuatorIndices is only
    populated at Finalize, and we need this before)."""
    actuators = [plant.get_mutable_joint_actuator(JointActuatorIndex(k))
                 for k in range(plant.num_actuators())]
    return [a for a in actuators if a.model_instance() == instance]


def _add_actuators(plant: MultibodyPlant, instance, info: models.RobotInfo) -> None:
    """Give every 1-dof joint of ``instance`` an actuator (URDFs without transmissions have none).

    Actuators are added in joint-index order, so a controller plant of the same model gets the
    same actuator order (checked by the station)."""
    actuated = {a.joint().index() for a in _actuators(plant, instance)}
    limits = dict(zip(info.joint_names, info.effort_limits, strict=True))
    for j in plant.GetJointIndices(instance):
        joint = plant.get_joint(j)
        if joint.num_velocities() != 1 or j in actuated:
            continue
        effort = limits.get(joint.name(), _HELD_EFFORT)
        plant.AddJointActuator(f"{joint.name()}_actuator", joint, effort)


def _set_gains(plant: MultibodyPlant, instance, robot: StationRobot) -> None:
    spec, info = robot.spec, robot.info
    kp = np.asarray(spec.kp or info.kp, dtype=float)
    kd = np.asarray(spec.kd or info.kd, dtype=float)
    n = robot.num_joints
    if kp.shape != (n,) or kd.shape != (n,):
        raise ScenarioError(
            f"robot '{robot.name}': kp and kd need {n} values (joints {list(info.joint_names)}), "
            f"got {kp.size} and {kd.size}"
        )
    gains = {name: (p, d) for name, p, d in zip(info.joint_names, kp, kd, strict=True)}
    for actuator in _actuators(plant, instance):
        p, d = gains.get(actuator.joint().name(), (_HELD_KP, _HELD_KD))
        actuator.set_controller_gains(PdControllerGains(p=p, d=d))


def _actuated_joint_names(plant: MultibodyPlant, instance) -> list[str]:
    return [a.joint().name() for a in _actuators(plant, instance)]


def _resolve_robots(
    plant: MultibodyPlant, scenario: Scenario, instances: dict[str, tuple[str, object]]
) -> dict[str, StationRobot]:
    robots: dict[str, StationRobot] = {}
    for i, spec in enumerate(scenario.robots):
        if spec.name not in instances:
            drivable = sorted(k for k, (m, _) in instances.items() if m)
            raise ScenarioError(
                f"robots[{i}].name: no model instance '{spec.name}' in the scenario's models; "
                f"drivable instances: {drivable}"
            )
        robot_model = spec.model or instances[spec.name][0]
        if not robot_model:
            raise ScenarioError(
                f"robots[{i}]: instance '{spec.name}' has no drivable joints; "
                "give `model:` to say which registry robot it is"
            )
        info = models.robot_info(robot_model)
        if spec.control_mode == BODY_VELOCITY and info.base_type is None:
            raise ScenarioError(
                f"robots[{i}].control_mode: body_velocity needs a mobile base, but "
                f"'{robot_model}' has none; use position or velocity"
            )
        n = len(info.joint_names)
        q0 = np.asarray(spec.q0 or info.q_home, dtype=float)
        if q0.shape != (n,):
            raise ScenarioError(
                f"robots[{i}].q0: need {n} values for joints {list(info.joint_names)}, "
                f"got {q0.size}"
            )
        instance = instances[spec.name][1]
        lower, upper = [], []
        for name in info.joint_names:
            joint = plant.GetJointByName(name, instance)
            lower.append(joint.position_lower_limits()[0])
            upper.append(joint.position_upper_limits()[0])
        lower, upper = np.array(lower), np.array(upper)
        outside = np.flatnonzero((q0 < lower) | (q0 > upper))
        if outside.size:
            bad = ", ".join(
                f"{info.joint_names[k]}={q0[k]:.4f} not in [{lower[k]:.4f}, {upper[k]:.4f}]"
                for k in outside
            )
            raise ScenarioError(f"robots[{i}].q0 outside the joint limits: {bad}")
        upper_name = spec.name.upper()
        robots[spec.name] = StationRobot(
            name=spec.name, model=robot_model, info=info, spec=spec, q0=q0,
            q_lower=lower, q_upper=upper,
            command_channel=spec.command_channel or f"{upper_name}_COMMAND",
            status_channel=spec.status_channel or f"{upper_name}_STATUS",
        )
    return robots


def _set_default_positions(plant: MultibodyPlant, instance, robot: StationRobot) -> None:
    for name, q in zip(robot.info.joint_names, robot.q0, strict=True):
        plant.GetJointByName(name, instance).set_default_positions([q])


def _instance_indices(plant: MultibodyPlant, instance, robot: StationRobot):
    """Indices of the controlled joints' q and v inside the instance state [q_i; v_i]."""
    q_global = plant.GetPositionsFromArray(instance, np.arange(plant.num_positions()))
    v_global = plant.GetVelocitiesFromArray(instance, np.arange(plant.num_velocities()))
    q_idx, v_idx = [], []
    for name in robot.info.joint_names:
        joint = plant.GetJointByName(name, instance)
        if joint.num_positions() != 1:
            raise ScenarioError(f"robot '{robot.name}': joint '{name}' is not a 1-dof joint")
        q_idx.append(int(np.flatnonzero(q_global == joint.position_start())[0]))
        v_idx.append(int(np.flatnonzero(v_global == joint.velocity_start())[0]))
    return np.array(q_idx), np.array(v_idx), len(q_global), len(v_global)


def _joint_map(plant: MultibodyPlant, instance, robot: StationRobot) -> JointMap:
    actuated = _actuated_joint_names(plant, instance)
    controlled = [actuated.index(n) for n in robot.info.joint_names]
    held = [k for k in range(len(actuated)) if k not in controlled]
    held_q = [plant.GetJointByName(actuated[k], instance).default_positions()[0] for k in held]
    return JointMap(np.array(controlled, dtype=int), np.array(held, dtype=int),
                    np.array(held_q, dtype=float), len(actuated))


def _controller_plant(plant: MultibodyPlant, instance, robot: StationRobot) -> MultibodyPlant:
    """The robot alone, welded where it stands in the world, for gravity compensation."""
    base = plant.GetBodyByName(robot.info.base_link, instance)
    X_WB = plant.EvalBodyPoseInWorld(plant.CreateDefaultContext(), base)
    ctrl = MultibodyPlant(0.0)
    (ctrl_instance,) = models.add_model(ctrl, robot.model, instance_name=robot.name,
                                        X_PB=X_WB).values()
    _add_actuators(ctrl, ctrl_instance, robot.info)
    ctrl.Finalize()
    if _actuated_joint_names(ctrl, ctrl_instance) != _actuated_joint_names(plant, instance):
        raise RuntimeError(
            f"robot '{robot.name}': controller plant actuator order differs from the station's"
        )
    if ctrl.num_positions() != plant.num_positions(instance):
        raise RuntimeError(
            f"robot '{robot.name}': instance has {plant.num_positions(instance)} positions but "
            f"the registry model '{robot.model}' has {ctrl.num_positions()}"
        )
    return ctrl


# ----------------------------------------------------------------------------- builders


def _build_plant(builder: DiagramBuilder, scenario: Scenario, time_step: float):
    config = MultibodyPlantConfig(
        time_step=time_step,
        discrete_contact_approximation=scenario.discrete_contact_approximation,
    )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    plant.set_name("plant")
    scene_graph.set_name("scene_graph")
    instances = _load_models(plant, scenario)
    robots = _resolve_robots(plant, scenario, instances)
    return plant, scene_graph, instances, robots


def _add_sim_robot(builder, plant, instance, robot: StationRobot, period: float) -> MultibodyPlant:
    """Driver, gravity compensation and measurement ports of one robot; returns the controller
    plant, which the caller must keep alive (InverseDynamics only holds a pointer to it)."""
    name, n = robot.name, robot.num_joints
    q_idx, v_idx, nq_i, nv_i = _instance_indices(plant, instance, robot)
    jmap = _joint_map(plant, instance, robot)
    driver = builder.AddNamedSystem(
        f"{name}.driver",
        SimJointDriver(robot.spec.control_mode, period, jmap,
                       q_idx, nq_i + nv_i, robot.q_lower, robot.q_upper, robot.info.base_type),
    )
    state_port = plant.get_state_output_port(instance)
    builder.Connect(state_port, driver.get_input_port(1))
    builder.Connect(driver.get_output_port(0), plant.get_desired_state_input_port(instance))

    # Gravity compensation: generalized forces of the robot-alone plant -> actuator efforts.
    ctrl = _controller_plant(plant, instance, robot)
    gravity = builder.AddNamedSystem(
        f"{name}.gravity_compensation",
        InverseDynamics(ctrl, InverseDynamics.InverseDynamicsMode.kGravityCompensation),
    )
    to_actuators = builder.AddNamedSystem(
        f"{name}.gravity_to_actuators", MatrixGain(ctrl.MakeActuationMatrix().T)
    )
    builder.Connect(state_port, gravity.get_input_port_estimated_state())
    builder.Connect(gravity.get_output_port_generalized_force(), to_actuators.get_input_port())
    builder.Connect(to_actuators.get_output_port(), plant.get_actuation_input_port(instance))

    # Measured signals of the controlled joints.
    select = np.zeros((2 * n, nq_i + nv_i))
    select[np.arange(n), q_idx] = 1.0
    select[n + np.arange(n), nq_i + v_idx] = 1.0
    state = builder.AddNamedSystem(f"{name}.state_selector", MatrixGain(select))
    builder.Connect(state_port, state.get_input_port())
    split = builder.AddNamedSystem(f"{name}.state_demux", Demultiplexer([n, n]))
    builder.Connect(state.get_output_port(), split.get_input_port())
    torque_select = np.zeros((n, jmap.num_actuators))
    torque_select[np.arange(n), jmap.controlled_to_actuator] = 1.0
    torque = builder.AddNamedSystem(f"{name}.torque_selector", MatrixGain(torque_select))
    builder.Connect(plant.get_net_actuation_output_port(instance), torque.get_input_port())

    builder.ExportInput(driver.get_input_port(0), robot.command_port)
    builder.ExportOutput(driver.get_output_port(1), f"{name}.position_commanded")
    builder.ExportOutput(split.get_output_port(0), f"{name}.position_measured")
    builder.ExportOutput(split.get_output_port(1), f"{name}.velocity_estimated")
    builder.ExportOutput(state.get_output_port(), f"{name}.state_estimated")
    builder.ExportOutput(torque.get_output_port(), f"{name}.torque_measured")
    return ctrl


def _add_hardware_robot(builder, lcm, robot: StationRobot, period: float):
    from ura.systems.hardware import add_joint_lcm_interface, add_panda_lcm_interface

    spec = robot.spec
    # A base's body-velocity command travels as a velocity command of its own length; its
    # odometry comes back as the planar joints' status.
    mode = "velocity" if spec.control_mode == BODY_VELOCITY else spec.control_mode
    common = dict(
        name=robot.name, control_mode=mode,
        command_channel=robot.command_channel, status_channel=robot.status_channel,
        publish_period=period, status_timeout=spec.status_timeout,
        startup_timeout=spec.startup_timeout,
    )
    if robot.info.lcm_interface == "panda":
        ports = add_panda_lcm_interface(builder, lcm, **common)
    elif robot.info.lcm_interface == "joint":
        ports = add_joint_lcm_interface(
            builder, lcm, num_joints=robot.num_joints, joint_names=robot.info.joint_names,
            command_size=robot.command_size, command_names=robot.command_names, **common)
    else:
        raise ScenarioError(
            f"robot '{robot.name}': unknown lcm_interface '{robot.info.lcm_interface}'"
        )
    builder.ExportInput(ports.command, robot.command_port)
    for port in ROBOT_OUTPUTS:
        builder.ExportOutput(getattr(ports, port), f"{robot.name}.{port}")
    return ports


def _measured_to_plant_state(plant: MultibodyPlant, robots: dict[str, StationRobot]):
    """(D_q, y0, D_v) of the affine maps q_plant = D_q q_measured + y0 and
    v_plant = D_v v_measured, where the measured vectors stack every robot's controlled joints;
    the other joints keep their default positions and zero velocity."""
    y0 = plant.GetPositions(plant.CreateDefaultContext()).copy()
    n_meas = sum(r.num_joints for r in robots.values())
    D = np.zeros((plant.num_positions(), n_meas))
    Dv = np.zeros((plant.num_velocities(), n_meas))
    col = 0
    for robot in robots.values():
        instance = plant.GetModelInstanceByName(robot.name)
        for name in robot.info.joint_names:
            joint = plant.GetJointByName(name, instance)
            y0[joint.position_start()] = 0.0
            D[joint.position_start(), col] = 1.0
            Dv[joint.velocity_start(), col] = 1.0
            col += 1
    return D, y0, Dv


def _add_hardware_kinematics(builder, plant, scene_graph, robots, ports) -> None:
    """Drive the (unsimulated) plant's geometry from measured positions, and export the
    plant's ``body_poses`` / ``body_spatial_velocities`` computed from the measured state (the
    simulated station's plant ports of the same names)."""
    from pydrake.systems.primitives import AffineSystem, ConstantVectorSource, Multiplexer
    from pydrake.systems.rendering import MultibodyPositionToGeometryPose

    from ura.systems.common.body_kinematics import BodyKinematicsFromState

    sizes = [r.num_joints for r in robots.values()]
    kin = builder.AddNamedSystem("body_kinematics", BodyKinematicsFromState(plant))
    builder.ExportOutput(kin.GetOutputPort("body_poses"), "body_poses")
    builder.ExportOutput(kin.GetOutputPort("body_spatial_velocities"), "body_spatial_velocities")
    if not sizes:
        x0 = builder.AddSystem(ConstantVectorSource(np.r_[
            plant.GetPositions(plant.CreateDefaultContext()), np.zeros(plant.num_velocities())]))
        builder.Connect(x0.get_output_port(), kin.get_input_port())
        return
    D, y0, Dv = _measured_to_plant_state(plant, robots)
    mux = builder.AddNamedSystem("measured_positions_mux", Multiplexer(sizes))
    vmux = builder.AddNamedSystem("measured_velocities_mux", Multiplexer(sizes))
    for k, name in enumerate(robots):
        builder.Connect(ports[name].position_measured, mux.get_input_port(k))
        builder.Connect(ports[name].velocity_estimated, vmux.get_input_port(k))
    full = builder.AddNamedSystem("measured_to_plant_positions", AffineSystem(D=D, y0=y0))
    builder.Connect(mux.get_output_port(), full.get_input_port())
    to_pose = builder.AddNamedSystem("positions_to_poses", MultibodyPositionToGeometryPose(plant))
    builder.Connect(full.get_output_port(), to_pose.get_input_port())
    builder.Connect(to_pose.get_output_port(),
                    scene_graph.get_source_pose_port(plant.get_source_id()))
    vfull = builder.AddNamedSystem("measured_to_plant_velocities", AffineSystem(D=Dv))
    builder.Connect(vmux.get_output_port(), vfull.get_input_port())
    state = builder.AddNamedSystem("measured_plant_state", Multiplexer(
        [plant.num_positions(), plant.num_velocities()]))
    builder.Connect(full.get_output_port(), state.get_input_port(0))
    builder.Connect(vfull.get_output_port(), state.get_input_port(1))
    builder.Connect(state.get_output_port(), kin.get_input_port())


class _IgnoredForces(LeafSystem):
    """The hardware station's ``applied_spatial_force`` input: accepted so that one application
    diagram connects on both backends, and ignored (the real world applies its own forces)."""

    def __init__(self) -> None:
        super().__init__()
        self.DeclareAbstractInputPort(
            "applied_spatial_force", AbstractValue.Make([ExternallyAppliedSpatialForce()]))


def make_station(
    scenario: Scenario,
    meshcat: Meshcat | None = None,
    hardware: bool = False,
    lcm: DrakeLcm | str | None = None,
) -> Station:
    """Build the station Diagram for ``scenario`` (see the module docstring for its ports).

    Args:
      scenario: a loaded :class:`Scenario`.
      meshcat: if given, a MeshcatVisualizer (illustration geometry) is added, named
        "meshcat_visualizer"; the caller may record it to a static HTML replay. The
        illustration role then shows decimated display meshes (:mod:`ura.models.display`);
        perception (cameras) and the RDF keep the full visual meshes.
      hardware: False -> simulated plant and drivers; True -> LCM transports.
      lcm: hardware only: a DrakeLcm, or an LCM URL validated up front (default "memq://").
    """
    station = Station()
    builder = DiagramBuilder()
    period = scenario.control_period
    if hardware:
        from pydrake.systems.lcm import LcmInterfaceSystem

        from ura.systems.hardware import open_lcm

        if lcm is None or isinstance(lcm, str):
            lcm = open_lcm(lcm or "memq://")
        scene_graph = builder.AddNamedSystem("scene_graph", SceneGraph())
        plant = MultibodyPlant(0.0)
        plant.set_name("plant")
        plant.RegisterAsSourceForSceneGraph(scene_graph)
        instances = _load_models(plant, scenario)
        robots = _resolve_robots(plant, scenario, instances)
        for robot in robots.values():
            _set_default_positions(plant, plant.GetModelInstanceByName(robot.name), robot)
        if meshcat is not None:
            use_display_meshes(plant, scene_graph)
        plant.Finalize()
        builder.AddNamedSystem("lcm_interface", LcmInterfaceSystem(lcm))
        ports = {name: _add_hardware_robot(builder, lcm, robot, period)
                 for name, robot in robots.items()}
        _add_hardware_kinematics(builder, plant, scene_graph, robots, ports)
        ignored = builder.AddNamedSystem("ignored_applied_forces", _IgnoredForces())
        builder.ExportInput(ignored.get_input_port(), "applied_spatial_force")
        station.lcm = lcm
        station.hardware_ports = ports
        station._keep_alive.append(plant)
    else:
        plant, scene_graph, instances, robots = _build_plant(builder, scenario, scenario.time_step)
        for robot in robots.values():
            instance = plant.GetModelInstanceByName(robot.name)
            _add_actuators(plant, instance, robot.info)
            _set_default_positions(plant, instance, robot)
        for robot in robots.values():
            _set_gains(plant, plant.GetModelInstanceByName(robot.name), robot)
        check_obstacles(scenario)
        for i, obstacle in enumerate(scenario.moving_obstacles):
            add_obstacle_model(plant, obstacle, f"moving_obstacles[{i}]")
        if meshcat is not None:
            use_display_meshes(plant, scene_graph)
        plant.Finalize()
        for robot in robots.values():
            station._keep_alive.append(_add_sim_robot(
                builder, plant, plant.GetModelInstanceByName(robot.name), robot, period))
        for obstacle in scenario.moving_obstacles:
            add_obstacle_drive(builder, plant, obstacle)
        builder.ExportInput(plant.get_applied_spatial_force_input_port(), "applied_spatial_force")
        builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
        builder.ExportOutput(plant.get_body_spatial_velocities_output_port(),
                             "body_spatial_velocities")
    for camera in scenario.cameras:
        cloud = (add_camera_lcm(builder, lcm, camera) if hardware
                 else add_camera_sim(builder, scene_graph, camera))
        builder.ExportOutput(cloud, f"{camera.name}.point_cloud")

    if meshcat is not None:
        params = MeshcatVisualizerParams(role=Role.kIllustration,
                                         publish_period=scenario.visualization_period)
        station.visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)
        station.visualizer.set_name("meshcat_visualizer")

    builder.BuildInto(station)
    station.set_name("station")
    station.scenario = scenario
    station.hardware = hardware
    station.plant = plant
    station.scene_graph = scene_graph
    station.robots = robots
    return station
