"""Scenario sections of perception (thesis Sec. 4.5): depth cameras, moving obstacles and the
clouds the collision-avoidance task reads.

Plain dataclasses only, loaded by ``pydrake.common.yaml.yaml_load_typed`` as part of
:class:`ura.diagrams.scenario.Scenario`. No ``from __future__ import annotations``: Drake's
loader needs real type objects.

Example (a ZED-like camera above the workspace, a hand moving into the robot's way, and the
cloud the CA task reads)::

    cameras:
      - name: camera
        position: [1.4, 0.0, 1.3]
        target: [0.35, 0.0, 0.4]
    moving_obstacles:
      - name: hand
        times: [0.0, 3.0, 5.0, 7.0]
        positions: [[0.9, 0.4, 0.5], [0.9, 0.4, 0.5], [0.55, 0.15, 0.5], [0.9, 0.4, 0.5]]
    perception:
      - name: environment
        camera: camera
"""

import dataclasses as dc

from ura.systems.perception.filters import CloudFilterParams
from ura.systems.perception.reflections import ReflectionParams


@dc.dataclass
class DepthCameraSpec:
    """A depth camera (RgbdSensor in simulation, an LCM cloud on hardware).

    Pose by look-at: ``position`` of the optical centre and a ``target`` it looks at [m],
    world frame, image "up" as close to +z as possible. Intrinsics from ``width`` x ``height``
    [px] and the vertical field of view; depth range [z_near, z_far] [m] (ZED 2i: 0.3-20 m,
    110 x 70 deg). ``period`` [s]: how often the pipeline takes a frame. Hardware: the cloud
    arrives as Drake ``lcmt_point_cloud`` messages (world frame) on ``lcm_channel``.
    """

    name: str = "camera"
    position: list[float] = dc.field(default_factory=lambda: [1.4, 0.0, 1.3])
    target: list[float] = dc.field(default_factory=lambda: [0.35, 0.0, 0.4])
    width: int = 320
    height: int = 200
    fov_y_deg: float = 70.0
    z_near: float = 0.3
    z_far: float = 5.0
    period: float = 0.1
    lcm_channel: str = "CAMERA_POINT_CLOUD"


@dc.dataclass
class MovingObstacleSpec:
    """A simulated body moved along a scripted path (a person's hand, a tool): the registry
    model (three prismatic joints x, y, z) follows a C2 cubic spline through ``positions``
    [m] (world) at ``times`` [s] (held after the last). Simulation only: on hardware the real
    obstacle shows up in the real camera's cloud."""

    name: str = "hand"
    model: str = "hand_obstacle"
    times: list[float] = dc.field(default_factory=list)
    positions: list[list[float]] = dc.field(default_factory=list)


@dc.dataclass
class PlaneCloudSpec:
    """A static grid of points on a horizontal rectangle (e.g. the table top the dual-arm
    experiment's ECA watches): centre [m], size (x, y) [m], spacing [m]; size 0: none."""

    center: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    size: list[float] = dc.field(default_factory=lambda: [0.0, 0.0])
    spacing: float = 0.05


@dc.dataclass
class PerceptionSpec:
    """One environment cloud for collision avoidance: a camera's filtered cloud and/or a
    static plane grid. The robots whose returns are filtered out are those of the task that
    reads the cloud."""

    name: str = "environment"
    camera: str = ""
    # the camera pipeline (crop box, SOR + ROR, RDF self filter), lengths in m
    filter: CloudFilterParams = dc.field(default_factory=CloudFilterParams)
    # seeded spurious clusters near the robot; clusters 0: none (simulation only)
    reflections: ReflectionParams = dc.field(
        default_factory=lambda: ReflectionParams(clusters=0.0))
    plane: PlaneCloudSpec = dc.field(default_factory=PlaneCloudSpec)
