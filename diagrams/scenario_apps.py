"""The application section of a scenario: a tagged union, one dataclass per application.

A scenario names its application by the YAML tag of its ``app`` section, whose mapping holds
that application's settings::

    app: !GraspAndLift
      seed: 0
      objects: [cable_r1, cable_r2]

Each class carries what the rest of URA needs to know about its application, as data: its
``NAME`` (the ``application`` the runner, the CLI and the reports use), the ``BUILDER`` that
wires its diagram on the station (``"module:function"``, imported on first use), the
``BACKENDS`` it runs on ("sim": the plant, "hw": the station's hardware ports), and
``check(scenario)``: the semantic checks of its settings against the rest of the scenario
(robots named, knots increasing, ...), each error naming its key path. The union
(:data:`APP_TYPES`) is the registry: there is no other list of applications.

No ``from __future__ import annotations`` here: Drake's loader needs real type objects.
"""

import dataclasses as dc
import typing

from .scenario_cells import WarehouseFill, WarehouseUnload
from .scenario_climber import ClimberSpec
from .scenario_dlo import DloStability
from .scenario_harness import HarnessAssembly
from .scenario_hose import HoseCutAndInspect, HoseGoNoGo, HoseQcCell, HoseSpiralSearch
from .scenario_tactile import TactileSpec
from .scenario_tp import TaskPrioritySpec

# ura.systems.trajectories.time_laws.make_time_law
TIME_LAWS = ("linear", "trapezoidal", "poly5")


@dc.dataclass
class JointTrajectorySpec:
    """A smooth (C2 cubic spline, zero end velocities) joint-space reference for one robot."""

    robot: str = ""
    # Knot times [s], strictly increasing, first one 0.
    times: list[float] = dc.field(default_factory=list)
    # Knot positions [rad], one row per knot, one column per controlled joint.
    positions: list[list[float]] = dc.field(default_factory=list)
    # Feedback gain of the velocity-mode follower v = v_ref + k (q_ref - q) [1/s].
    feedback_gain: float = 10.0


@dc.dataclass
class BaseTrackingSpec:
    """A mobile base tracking a planar reference (thesis Sec. 4.4.2, 4.5.1)."""

    robot: str = ""
    # A named experiment of ura.systems.bases.experiments (reference, gains, initial
    # estimate), or give control_points + duration for a Bezier reference of your own.
    experiment: str = ""
    control_points: list[list[float]] = dc.field(default_factory=list)  # (K, 2) [m]
    duration: float = 0.0  # [s]
    time_law: str = "linear"
    # Gain overrides: DiffDriveGains fields (k1, k2, k3, v_xm, rate, v_max, omega_max) for a
    # differential drive; OmniGains fields (rate, v_max, omega_max) for an omni base.
    gains: dict[str, float] = dc.field(default_factory=dict)
    # Omni bases: K_omni diagonal [1/s] (Eq. 4.58), and the heading reference: "tangent" or a
    # constant angle in degrees (as a string, e.g. "0").
    K_omni: list[float] = dc.field(default_factory=lambda: [1.0, 1.0, 1.0])
    heading: str = "tangent"
    # Initial heading estimate [deg]; NaN -> the experiment's own (else 0).
    theta_hat0_deg: float = float("nan")
    # Position measurement noise (standard deviation) [m], seeded.
    position_noise_std: float = 0.0
    seed: int = 0
    # Heading-estimate error is reported after this long [s].
    transient_s: float = 5.0


def _robot_names(scenario: typing.Any) -> list[str]:
    return [r.name for r in scenario.robots]


@dc.dataclass
class JointTrajectory:
    """Application ``joint_trajectory``: each robot follows a joint spline (position or velocity
    control). Robots without an entry hold their initial configuration."""

    NAME: typing.ClassVar[str] = "joint_trajectory"
    BUILDER: typing.ClassVar[str] = (
        "ura.diagrams.arms.joint_trajectory:build_joint_trajectory_diagram")
    BACKENDS: typing.ClassVar[tuple[str, ...]] = ("sim", "hw")

    trajectories: list[JointTrajectorySpec] = dc.field(default_factory=list)

    def check(self, scenario: typing.Any) -> list[str]:
        errors, names = [], _robot_names(scenario)
        for i, t in enumerate(self.trajectories):
            at = f"app.trajectories[{i}]"
            if t.robot not in names:
                errors.append(f"{at}.robot: '{t.robot}' is not a robot; robots: {names}")
            if len(t.times) < 2 or len(t.times) != len(t.positions):
                errors.append(f"{at}: need >= 2 knots and one positions row per time (got "
                              f"{len(t.times)} times, {len(t.positions)} rows)")
            elif any(b <= a for a, b in zip(t.times, t.times[1:], strict=False)):
                errors.append(f"{at}.times: must be strictly increasing, got {t.times}")
            widths = {len(row) for row in t.positions}
            if len(widths) > 1:
                errors.append(f"{at}.positions: rows have different lengths {widths}")
        return errors


@dc.dataclass
class BaseTracking:
    """Application ``base_tracking``: mobile bases track planar references (Sec. 4.4.2)."""

    NAME: typing.ClassVar[str] = "base_tracking"
    BUILDER: typing.ClassVar[str] = "ura.diagrams.arms.base_tracking:build_base_tracking_diagram"
    BACKENDS: typing.ClassVar[tuple[str, ...]] = ("sim", "hw")

    bases: list[BaseTrackingSpec] = dc.field(default_factory=list)

    def check(self, scenario: typing.Any) -> list[str]:
        errors, names = [], _robot_names(scenario)
        if not self.bases:
            errors.append("app.bases: at least one base to track is needed")
        for i, b in enumerate(self.bases):
            at = f"app.bases[{i}]"
            if b.robot not in names:
                errors.append(f"{at}.robot: '{b.robot}' is not a robot; robots: {names}")
            if not b.experiment and (len(b.control_points) < 2 or b.duration <= 0):
                errors.append(f"{at}: name an experiment, or give >= 2 control_points and a "
                              "duration > 0")
            if b.time_law not in TIME_LAWS:
                errors.append(f"{at}.time_law: '{b.time_law}' is not one of {list(TIME_LAWS)}")
        return errors


@dc.dataclass
class TaskPriority:
    """Application ``task_priority``: one task-priority controller per entry (Sec. 4.5)."""

    NAME: typing.ClassVar[str] = "task_priority"
    BUILDER: typing.ClassVar[str] = "ura.diagrams.arms.task_priority:build_task_priority_diagram"
    BACKENDS: typing.ClassVar[tuple[str, ...]] = ("sim", "hw")

    controllers: list[TaskPrioritySpec] = dc.field(default_factory=list)

    def check(self, scenario: typing.Any) -> list[str]:
        return [] if self.controllers else ["app.controllers: at least one task-priority "
                                            "controller is needed"]


def _no_checks(self: typing.Any, scenario: typing.Any) -> list[str]:
    return []


@dc.dataclass
class TactileCalibration(TactileSpec):
    """Application ``tactile_calibration``: probing run and Hertz calibration (Sec. 1.4.1-2)."""

    NAME: typing.ClassVar[str] = "tactile_calibration"
    BUILDER: typing.ClassVar[str] = "ura.diagrams.tactile:build_tactile_calibration_diagram"
    BACKENDS: typing.ClassVar[tuple[str, ...]] = ("sim", "hw")
    check = _no_checks


@dc.dataclass
class ConnectorPull(TactileSpec):
    """Application ``connector_pull``: pull until the tactile indicator stops (Sec. 1.2.5)."""

    NAME: typing.ClassVar[str] = "connector_pull"
    BUILDER: typing.ClassVar[str] = "ura.diagrams.tactile:build_connector_pull_diagram"
    BACKENDS: typing.ClassVar[tuple[str, ...]] = ("sim", "hw")
    check = _no_checks


@dc.dataclass
class CableAlignment(TactileSpec):
    """Application ``cable_alignment``: tactile line fit and corrections (Fig. 1.29-1.31)."""

    NAME: typing.ClassVar[str] = "cable_alignment"
    BUILDER: typing.ClassVar[str] = (
        "ura.diagrams.tactile.alignment:build_cable_alignment_diagram")
    BACKENDS: typing.ClassVar[tuple[str, ...]] = ("sim", "hw")
    check = _no_checks


@dc.dataclass
class GraspAndLift(TactileSpec):
    """Application ``grasp_and_lift``: Eq. 1.21 grasps, lift and carry, Table 1.3."""

    NAME: typing.ClassVar[str] = "grasp_and_lift"
    BUILDER: typing.ClassVar[str] = "ura.diagrams.tactile.grasp:build_grasp_and_lift_diagram"
    BACKENDS: typing.ClassVar[tuple[str, ...]] = ("sim", "hw")
    check = _no_checks


@dc.dataclass
class Climber(ClimberSpec):
    """Application ``climber``: the CM3DP climbs a WAAM structure (thesis Ch. 2)."""

    NAME: typing.ClassVar[str] = "climber"
    BUILDER: typing.ClassVar[str] = "ura.diagrams.climber:build_climber_diagram"
    BACKENDS: typing.ClassVar[tuple[str, ...]] = ("sim", "hw")
    check = _no_checks


#: Every application, in the order `ura scenarios list` documents them: the registry.
APP_TYPES: tuple[type, ...] = (JointTrajectory, BaseTracking, TaskPriority, TactileCalibration,
                               ConnectorPull, CableAlignment, GraspAndLift, Climber,
                               HoseSpiralSearch, HoseGoNoGo, HoseQcCell, HoseCutAndInspect,
                               WarehouseFill, WarehouseUnload, DloStability, HarnessAssembly)
#: The type of a scenario's ``app`` field.
App = typing.Union[JointTrajectory, BaseTracking, TaskPriority, TactileCalibration,  # noqa: UP007
                   ConnectorPull, CableAlignment, GraspAndLift, Climber,
                   HoseSpiralSearch, HoseGoNoGo, HoseQcCell, HoseCutAndInspect,
                   WarehouseFill, WarehouseUnload, DloStability, HarnessAssembly]
assert set(typing.get_args(App)) == set(APP_TYPES)
#: Application name -> its class (the YAML tag is the class name).
APP_BY_NAME: dict[str, type] = {cls.NAME: cls for cls in APP_TYPES}
TAGS: dict[str, type] = {cls.__name__: cls for cls in APP_TYPES}
