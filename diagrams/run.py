"""Run a scenario: simulate (or drive hardware), record Meshcat, log, plot, summarise."""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator

from ura.systems.common.atomic_io import atomic_open, atomic_write_text

from .app import AppDiagram, Logs, collect_logs, merge_logs
from .applications import build_application
from .replay import replay_summary
from .scenario import Scenario


@dataclass
class RunOutputs:
    """Where to write what; None -> not written."""

    html: Path | None = None
    log: Path | None = None
    plot: Path | None = None


def _progress(total: float, enabled: bool):
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a declared dependency
        enabled = False
    if not enabled:
        return None
    return tqdm(total=total, unit="s", desc="simulating", file=sys.stderr,
                bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s [{elapsed}<{remaining}]")


def wait_for_status(app: AppDiagram) -> None:
    """Hardware: pump LCM until every robot's first status message has arrived (wall clock).

    Raises StatusTimeoutError naming the robot, channel and URL if one does not arrive within
    that robot's ``startup_timeout``."""
    from ura.systems.hardware import wait_for_status as wait_one

    station = app.station
    for name, ports in station.hardware_ports.items():
        wait_one(station.lcm, ports, station.robot(name).spec.startup_timeout)


def _simulate(app: AppDiagram, simulator: Simulator, t_final: float, log_period: float,
              bar: Any) -> tuple[Logs, float, BaseException | None]:
    """Advance ``app``'s simulator to ``t_final`` in chunks (for the progress bar; chunk ends
    are k * chunk, not a running sum, so the final time is exactly t_final). Returns its logs,
    the time reached and the fault that stopped it (None when it finished): what was computed
    before a fault is kept."""
    fault: BaseException | None = None
    try:
        simulator.Initialize()
        chunks = max(1, min(100, int(np.ceil(t_final / log_period)))) if t_final else 0
        for k in range(1, chunks + 1):
            t_next = t_final * k / chunks
            before = simulator.get_context().get_time()
            simulator.AdvanceTo(t_next)
            if bar is not None:
                bar.update(t_next - before)
    except BaseException as exc:  # the caller writes what was computed, then re-raises
        fault = exc
    context = simulator.get_context()
    return collect_logs(app, context), context.get_time(), fault


def run_scenario(
    scenario: Scenario,
    *,
    hardware: bool = False,
    lcm: DrakeLcm | str | None = None,
    meshcat: Meshcat | None = None,
    outputs: RunOutputs | None = None,
    duration: float | None = None,
    progress: bool = True,
    realtime_rate: float | None = None,
    measure_replay: bool | None = None,
) -> dict[str, Any]:
    """Build the scenario's diagram, run it, write the requested outputs, return a summary.

    With an HTML replay the summary's ``replay`` entry gives its size [bytes] and, when
    ``measure_replay`` is true (default: ``$URA_MEASURE_REPLAY == "1"``) and Chromium is
    installed, its time to first frame in headless Chromium [s] (see :mod:`.replay`).
    A fault mid-run (e.g. the hardware watchdog) still writes the logs, plot and replay recorded
    so far, then re-raises.
    """
    if measure_replay is None:
        measure_replay = os.environ.get("URA_MEASURE_REPLAY", "").strip() == "1"
    outputs = outputs or RunOutputs()
    if outputs.html is not None and meshcat is None:
        meshcat = Meshcat()
    if meshcat is not None:
        meshcat.SetCameraPose(np.asarray(scenario.camera.position, dtype=float),
                              np.asarray(scenario.camera.target, dtype=float))
    app = build_application(scenario, meshcat=meshcat, hardware=hardware, lcm=lcm)
    station = app.station
    t_final = scenario.duration if duration is None else float(duration)
    simulator = Simulator(app.diagram)
    if hardware:
        simulator.set_target_realtime_rate(1.0 if realtime_rate is None else realtime_rate)
        wait_for_status(app)
    elif realtime_rate is not None:
        simulator.set_target_realtime_rate(realtime_rate)
    recording = outputs.html is not None and station.visualizer is not None
    if recording:
        # Also update the live scene while recording, so --meshcat viewers see the run.
        station.visualizer.StartRecording(set_transforms_while_recording=True)
    wall0 = time.perf_counter()
    bar = _progress(t_final * app.batches, progress)
    parts: list[Logs] = []
    sim_time, simulated, fault = 0.0, 0.0, None
    try:
        for b in range(app.batches):
            try:
                part = app if b == 0 else app.build_batch(b)  # type: ignore[misc]
            except Exception as exc:  # keep the batches already run, then re-raise
                fault = exc
                break
            logs, sim_time, fault = _simulate(
                part, simulator if b == 0 else Simulator(part.diagram), t_final,
                scenario.log_period, bar)
            parts.append(logs)
            simulated += sim_time
            if fault is not None:
                break
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - wall0
    data = merge_logs(parts)
    summary: dict[str, Any] = {
        "scenario": scenario.name,
        "backend": "hardware" if hardware else "simulation",
        "simulated_time_s": sim_time,
        "wall_time_s": wall,
        "real_time_factor": simulated / wall if wall > 0 else math.inf,
        "metrics": app.metrics(data),
        "outputs": {},
    }
    if app.batches > 1:
        summary["batches"] = {"count": app.batches, "run": len(parts)}
    if fault is not None:
        summary["fault"] = f"{type(fault).__name__}: {fault}"
    if outputs.log is not None:
        with atomic_open(outputs.log, "wb") as handle:
            np.savez_compressed(handle, **data)
        summary["outputs"]["log"] = str(outputs.log)
    if outputs.plot is not None and app.plot is not None and data["time"].size > 0:
        app.plot(outputs.plot, data, f"{scenario.name} ({summary['backend']})")
        summary["outputs"]["plot"] = str(outputs.plot)
    if recording:
        station.visualizer.StopRecording()
        station.visualizer.PublishRecording()
        atomic_write_text(outputs.html, meshcat.StaticHtml())
        summary["outputs"]["html"] = str(outputs.html)
        summary["replay"] = replay_summary(outputs.html, measure_first_frame=measure_replay)
    if fault is not None:
        raise fault
    return summary


__all__ = ["RunOutputs", "collect_logs", "run_scenario", "wait_for_status"]
