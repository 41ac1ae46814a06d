"""Registry of application diagrams: a scenario's ``application`` names its builder.

Builders are imported on first use, so one application's dependencies never slow down (or
break) another's.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from pydrake.geometry import Meshcat
from pydrake.lcm import DrakeLcm

from .app import AppDiagram
from .scenario import Scenario, ScenarioError

Builder = Callable[..., AppDiagram]

# application name -> "module:function" building it (scenario, meshcat, hardware, lcm)
APPLICATIONS: dict[str, str] = {
    "joint_trajectory": "ura.diagrams.joint_trajectory:build_joint_trajectory_diagram",
    "base_tracking": "ura.diagrams.base_tracking:build_base_tracking_diagram",
    "task_priority": "ura.diagrams.task_priority:build_task_priority_diagram",
    "tactile_calibration": "ura.diagrams.tactile:build_tactile_calibration_diagram",
    "connector_pull": "ura.diagrams.tactile:build_connector_pull_diagram",
    "cable_alignment": "ura.diagrams.tactile_alignment:build_cable_alignment_diagram",
    "grasp_and_lift": "ura.diagrams.tactile_grasp:build_grasp_and_lift_diagram",
    "climber": "ura.diagrams.climber:build_climber_diagram",
}


def application_builder(name: str) -> Builder:
    """The builder function of application ``name``."""
    if name not in APPLICATIONS:
        raise ScenarioError(f"unknown application '{name}'; known: {sorted(APPLICATIONS)}")
    module, function = APPLICATIONS[name].split(":")
    return getattr(importlib.import_module(module), function)


def build_application(
    scenario: Scenario,
    meshcat: Meshcat | None = None,
    hardware: bool = False,
    lcm: DrakeLcm | str | None = None,
) -> AppDiagram:
    """Build the diagram of ``scenario.application`` (station + controllers + loggers)."""
    try:
        builder = application_builder(scenario.application)
    except ScenarioError as exc:
        raise ScenarioError(f"scenario '{scenario.name}': {exc}") from None
    return builder(scenario, meshcat=meshcat, hardware=hardware, lcm=lcm)
