"""The wire-harness application ``harness_assembly`` (thesis Sec. 1.2.3-1.2.5): one diagram.

    station ur5_manip / ur5_aux .position_measured
        -> HarnessExecutor (both arms' TCP references by differential IK; the pull stops on
           the tactile indicator) -> .position_command
    executor .tcp_measured, .active -> HarnessWorld (holder fins, wires at the clips, pushes,
           taping points) -> indicator -> executor
    world state -> HarnessInspector (synthetic depth cloud, per-clip check at the first and
           the final inspection) -> failed clips -> executor (corrective pushes)

The configuration (``app.config``) is planned by :func:`~ura.systems.cells.harness_plan.
plan_harness`; the schedule, executor, world and inspector are in :mod:`ura.systems.cells`
(``harness_exec``, ``harness_world``). Simulation only: the pull's stop indicator is the
modelled force / K even with real arms (the harness station has no tactile port), and the
holder, wires, clips and the inspection cloud are models, so ``hardware=True`` is refused
(``HW_REFUSED``). The auxiliary arm tapes and parks; it does not hold the harness (asked for
by the issue, not done). ``app.world_clip_offsets`` displaces clips in the WORLD only (the
plan, pushes and inspection crops keep the configured frames: what the robot believes).
JSON (metrics): per operation ``outcome`` ("ok" or "failed: reason"), the corrective pushes'
results, ``aux_arm_role``, ``tactile_indicator`` and the run's ``completed`` (every operation
ok and every clip passing the final inspection).
"""

from __future__ import annotations

import dataclasses as dc
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import DiagramBuilder

from ura.systems.cells.harness_config import (
    HarnessConfig,
    HarnessConfigError,
    Operation,
    load_harness_config,
)
from ura.systems.cells.harness_exec import (
    ArmKinematics,
    HarnessExecutor,
    build_schedule,
)
from ura.systems.cells.harness_plan import (
    HarnessPlanError,
    PlannedOp,
    plan_harness,
    tool_quaternion,
)
from ura.systems.cells.harness_world import HarnessInspector, HarnessWorld

from ..app import AppDiagram, add_logger
from ..arms.station import make_station
from ..scenario import Scenario, ScenarioError
from .harness_report import harness_metrics, plot_harness

EXAMPLE = Path(__file__).resolve().parents[2] / "models" / "cells" / "harness_example.yaml"
HW_REFUSED = ("harness_assembly: simulation only: the connector pull stops on a tactile "
              "indicator that is modelled from the world's force (the harness cell has no "
              "tactile port), and the holder, wires, clips and the inspection cloud are models; "
              "nothing of the cell but the two arms exists on hardware")


def load_plan(spec: Any) -> tuple[HarnessConfig, list[PlannedOp], dict[str, PlannedOp]]:
    """The configuration, its plan (first ``max_operations``) and a push per clip."""
    try:
        cfg = load_harness_config(spec.config or EXAMPLE)
        if spec.max_operations:
            cfg = dc.replace(cfg, sequence=cfg.sequence[:spec.max_operations])
        plans = plan_harness(cfg)
        pushes = {c: plan_harness(dc.replace(cfg, sequence=(Operation("push", clip=c),)))[0]
                  for c in cfg.clips}
    except (HarnessConfigError, HarnessPlanError) as exc:
        raise ScenarioError(f"app.config: {exc}") from None
    for key, names in (("unseated_clips", spec.unseated_clips),
                       ("world_clip_offsets", spec.world_clip_offsets)):
        bad = sorted(set(names) - set(cfg.clips))
        if bad:
            raise ScenarioError(f"app.{key}: {bad} are not clips; clips: {sorted(cfg.clips)}")
    return cfg, plans, pushes


def build_harness_diagram(scenario: Scenario, meshcat: Meshcat | None = None,
                          hardware: bool = False, lcm: DrakeLcm | str | None = None,
                          ) -> AppDiagram:
    """Station + executor + world + inspector + loggers (module docstring)."""
    if hardware:
        raise ScenarioError(HW_REFUSED)
    spec = scenario.app
    cfg, plans, pushes = load_plan(spec)
    builder = DiagramBuilder()
    station = builder.AddNamedSystem(
        "station", make_station(scenario, meshcat=meshcat, hardware=hardware, lcm=lcm))
    plant = station.plant
    ctx = plant.CreateDefaultContext()
    names = {"manipulation": spec.manipulation, "auxiliary": spec.auxiliary}
    arms, q0, start = {}, {}, {}
    for arm, name in names.items():
        robot = station.robot(name)
        base = plant.GetFrameByName(robot.info.base_link, plant.GetModelInstanceByName(name))
        arms[arm] = ArmKinematics(robot.model, plant.CalcRelativeTransform(
            ctx, plant.world_frame(), base))
        q0[arm] = robot.q0
        p, R = arms[arm].pose(robot.q0)
        start[arm] = (p, tool_quaternion(R))
    schedule = build_schedule(plans, start, pushes, spec.max_corrections)
    period = scenario.control_period
    frames = {c: cfg.bench.matrix() @ f.matrix() for c, f in cfg.clips.items()}  # believed
    actual = {c: X.copy() for c, X in frames.items()}  # where the clips are (perturbation)
    for c, d in spec.world_clip_offsets.items():
        actual[c][:3, 3] += cfg.bench.rotation() @ np.asarray(d, float)
    execu = builder.AddNamedSystem("executor", HarnessExecutor(schedule, arms, q0, period))
    world = builder.AddNamedSystem("world", HarnessWorld(
        cfg, plans, actual, period, unseated_clips=tuple(spec.unseated_clips)))
    inspector = builder.AddNamedSystem("inspector", HarnessInspector(
        world, (schedule.t_inspect, schedule.t_final - 0.25), period,
        noise_std=spec.cloud_noise_std, seed=spec.seed, crop_frames=frames))
    for arm, name in names.items():
        robot = station.robot(name)
        builder.Connect(station.GetOutputPort(f"{name}.position_measured"),
                        execu.GetInputPort(f"{arm}.position_measured"))
        builder.Connect(execu.GetOutputPort(f"{arm}.position_command"),
                        station.GetInputPort(robot.command_port))
        builder.Connect(execu.GetOutputPort(f"{arm}.tcp_measured"),
                        world.GetInputPort(f"{arm}.tcp"))
    builder.Connect(execu.GetOutputPort("auxiliary.tool_z_measured"),
                    world.GetInputPort("auxiliary.tool_z"))
    builder.Connect(execu.GetOutputPort("active"), world.GetInputPort("active"))
    builder.Connect(world.GetOutputPort("indicator"), execu.GetInputPort("indicator"))
    builder.Connect(world.GetOutputPort("state"), inspector.GetInputPort("world_state"))
    builder.Connect(inspector.GetOutputPort("failed"), execu.GetInputPort("failed_clips"))
    log = scenario.log_period
    loggers = {key: add_logger(builder, port, key, log) for key, port in {
        "world": world.GetOutputPort("state"),
        "force": world.GetOutputPort("force"),
        "indicator": world.GetOutputPort("indicator"),
        "inspection": inspector.GetOutputPort("probabilities"),
        "pull_stops": execu.GetOutputPort("pull_stops"),
        "active": execu.GetOutputPort("active"),
        "manipulation.tcp": execu.GetOutputPort("manipulation.tcp_measured"),
        "manipulation.tcp_reference": execu.GetOutputPort("manipulation.tcp_reference"),
        "auxiliary.tcp": execu.GetOutputPort("auxiliary.tcp_measured"),
        "auxiliary.tcp_reference": execu.GetOutputPort("auxiliary.tcp_reference"),
    }.items()}
    diagram = builder.Build()
    diagram.set_name(f"ura_{scenario.name}")
    extras = {"config": cfg, "plans": plans, "schedule": schedule, "world": world,
              "inspector": inspector, "frames": frames, "executor": execu}
    app = AppDiagram(diagram, station, {"executor": execu}, loggers, extras=extras)
    app.metrics = lambda data: harness_metrics(app, data)
    app.plot = lambda path, data, title: plot_harness(app, path, data, title)
    return app


__all__ = ["HW_REFUSED", "build_harness_diagram", "load_plan"]
