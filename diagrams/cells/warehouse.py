"""The cable-warehouse applications (thesis Sec. 1.5): ``warehouse_fill`` and ``warehouse_unload``.

One arm of the station (position control) with the 2FG7 and its inverted adapter
(:class:`~ura.systems.cells.gripper_2fg7.Gripper2FG7`, a model with its own command / status
ports; on hardware ports either the same model or, with ``app.gripper: lcm``, the same ports
over LCM: :func:`~ura.systems.cells.gripper_2fg7.add_gripper_lcm`, played by
``ura.systems.hardware.gripper2fg_emulator`` until a 2FG7 driver exists), driven by
:class:`~ura.systems.cells.warehouse_sequencer.WarehouseSequencer` through the station's
``R.position_measured`` / ``R.position_command`` ports only. The surroundings (Komax release
point, clips, cables) are :class:`~ura.systems.cells.warehouse_world.WarehouseWorld`: the
insertion force is the clip model's, read as a wrist F/T would be; it does not act on the
plant (the plant holds the arm only).

``warehouse_fill``: the EPLAN list (``app.csv``) imported, the LIFO plan made
(:func:`~ura.systems.cells.warehouse.plan_fill`), each cable picked at the Komax release point
and inserted into its slot, the insertion force checked against the clip's limit, then
(``app.retention_check``, default on) the still-gripped cable lifted back above the snap line
and the pull read: intact tabs hold it, a yielded one does not (the failure the force limit
cannot see: the peak is independent of the offset that yields a tab); failed insertions
flagged and retried.

``warehouse_unload``: the warehouse starts filled as the plan says and is emptied in the
wiring order, each cable delivered to the wiring cell; whether the delivered order (which
cable the world handed over at each grip) is the wiring order is the result. The wiring order
is ``app.wiring_order``, else the CSV order (the assumption: the thesis keeps the cables in
production order "for subsequent wiring"). A fill in production order
(``app.fill_order: production``) cannot serve the CSV order (``csv_order_servable`` false):
the unload then pops the stack (``wiring_order_source: lifo_pop``);
``app.fill_order: reverse_of_wiring`` plans the fill from the wiring order (the Komax
produces the list reversed) so that the unload serves it.
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import DiagramBuilder

from ura.systems.cells.clips import (
    ClipGeometry,
    PlacementError,
    force_limit,
    peak_force,
    pull_out_lift,
    retention_force,
    snap_depth,
)
from ura.systems.cells.eplan import EplanFormatError, EplanImport, load_eplan_csv, sample_csv_path
from ura.systems.cells.gripper_2fg7 import Gripper2FG7, add_gripper_lcm
from ura.systems.cells.warehouse import (
    FillPlan,
    WarehouseError,
    WarehouseLayout,
    can_serve,
    plan_fill,
    plan_for_wiring,
    unload_sequence,
)
from ura.systems.cells.warehouse_ik import IkError, TcpPosition, arm_plant, solve_tcp_ik
from ura.systems.cells.warehouse_sequencer import Operation, SequencerTiming, WarehouseSequencer
from ura.systems.cells.warehouse_world import FILL, UNLOAD, CellGeometry, WarehouseWorld

from ..app import AppDiagram, Logs, add_logger
from ..arms.station import make_station
from ..scenario import Scenario, ScenarioError

#: PVC insulation wall assumed for the cable's outer diameter from its section [m].
INSULATION_M = 0.7e-3
#: Height above the clips' first contact where the slow insertion stroke starts [m].
PRE_HEIGHT_M = 0.006


def cable_diameter(section_mm2: float) -> float:
    """Outer diameter [m]: the conductor's (a full circle of the section) + 2 insulation walls."""
    return 2.0 * math.sqrt(section_mm2 * 1e-6 / math.pi) + 2.0 * INSULATION_M


def _import(spec: Any) -> tuple[EplanImport, str]:
    path = spec.csv or str(sample_csv_path())
    try:
        return load_eplan_csv(path), path
    except EplanFormatError as exc:
        raise ScenarioError(f"app.csv: {exc}") from None


def _wiring(spec: Any, n: int) -> tuple[list[int], str]:
    """(the wiring order, where it comes from): ``app.wiring_order`` if given, else the CSV
    order (module docstring of :mod:`ura.systems.cells.warehouse`: the assumption)."""
    if spec.wiring_order:
        return list(spec.wiring_order), "app.wiring_order"
    return list(range(n)), "csv"


def _plan(spec: Any, positions: list[int]) -> FillPlan:
    """The fill plan of the handled cables; ``positions``: their CSV row positions
    (:attr:`~ura.systems.cells.eplan.Cable.index`). The plan is made over the row positions
    (a rejected row keeps its slot, left empty) and relabelled to the handled cables'
    0-based order, which the world, the sequencer and the metrics use."""
    n = len(positions)
    try:
        layout = WarehouseLayout(spec.rows, spec.columns, spec.block_pitch, spec.row_pitch,
                                 spec.level_pitch)
        if spec.fill_order == "reverse_of_wiring" and spec.wiring_order:
            wiring, _ = _wiring(spec, n)
            if sorted(wiring) != list(range(n)):
                raise WarehouseError("wiring order must list every cable handled exactly once")
            return plan_for_wiring(wiring, layout)
        rows = range(positions[-1] + 1)
        full = plan_for_wiring(rows, layout) if spec.fill_order == "reverse_of_wiring" else (
            plan_fill(rows, layout))
    except WarehouseError as exc:
        raise ScenarioError(f"app: {exc}") from None
    dense = {pos: k for k, pos in enumerate(positions)}
    return FillPlan(layout, tuple(dc.replace(s, cable=dense[s.cable]) for s in full.slots
                                  if s.cable in dense))


def _unload_sequence(spec: Any, plan: FillPlan) -> tuple[list, str]:
    """(the plan's slots in the unload order, the order's source). ``app.wiring_order`` if
    given (ScenarioError if LIFO cannot serve it); else the CSV order if the plan can serve
    it; else the LIFO pop (source ``lifo_pop``: the CSV order cannot be served)."""
    wiring, source = _wiring(spec, len(plan.slots))
    if source == "csv" and not can_serve(plan, wiring):
        return unload_sequence(plan, None), "lifo_pop"
    try:
        return unload_sequence(plan, wiring), source
    except WarehouseError as exc:
        raise ScenarioError(f"app.wiring_order: {exc}") from None


def _check(clip: ClipGeometry, error: PlacementError, d: float) -> tuple[float, float]:
    """The retention check of a cable of diameter d [m]: (lift target below first contact
    [m], hold threshold [N]). The target is half the pull-out lift above the snap line, where
    each intact clip resists with half its nominal hold: both clips read ``hold``, one
    yielded clip leaves ``hold / 2``. The threshold, ``0.85 hold``, sits above the midpoint:
    the arm settles within ``reach_tol`` (2 mrad, ~0.3 mm of lift) mostly above the target,
    which raises both readings (seed 0, 22 cables: one intact clip read 15.7-21.0 N, two
    32.0-43.7 N, the threshold 25.8 N)."""
    target = snap_depth(clip, d, error) - 0.5 * pull_out_lift(clip, d, error)
    return target, 0.85 * retention_force(clip, d, error=error)


def _operations(spec: Any, model: str, q0: np.ndarray, plan: FillPlan, geometry: CellGeometry,
                depth: float, mode: str, checks: list[tuple[float, float]] | None = None,
                ) -> list[Operation]:
    """Joint configurations of every operation, one IK chain from q0. ``checks``: per cable
    (:func:`_check`), the retention check of a fill (None: none)."""
    plant, info = arm_plant(model)
    up = np.array([0.0, 0.0, geometry.approach_height])
    down = np.array([0.0, 0.0, depth])
    komax = np.asarray(geometry.komax_release)
    delivery = np.asarray(geometry.delivery)
    slots = list(range(len(plan.slots))) if mode == FILL else [
        plan.slots.index(s) for s in _unload_sequence(spec, plan)[0]]
    pre = np.array([0.0, 0.0, PRE_HEIGHT_M])
    targets = [komax + up, komax, delivery + up, delivery + pre, delivery]
    per = 3 if checks is None else 4
    for k in slots:
        contact = geometry.contact(plan, k)
        targets += [contact + up, contact + pre, contact - down]
        if checks is not None:
            targets.append(contact - [0.0, 0.0, checks[plan.slots[k].cable][0]])
    try:
        qs = solve_tcp_ik(plant, info, targets, q0)
    except IkError as exc:
        raise ScenarioError(f"app: {exc} (robot '{spec.robot}')") from None
    ops = []
    for i, k in enumerate(slots):
        above, before, slot_in = qs[5 + per * i: 8 + per * i]
        cable = plan.slots[k].cable
        if mode == FILL:
            check = (qs[8 + per * i], checks[cable][1]) if checks is not None else (None, 0.0)
            ops.append(Operation(cable, qs[0], qs[1], above, before, slot_in, True, *check))
        else:
            ops.append(Operation(cable, above, slot_in, qs[2], qs[3], qs[4], False))
    return ops


def _build(scenario: Scenario, mode: str, meshcat: Meshcat | None, hardware: bool,
           lcm: DrakeLcm | str | None) -> AppDiagram:
    spec = scenario.app
    imported, csv_path = _import(spec)
    if imported.rejected and not spec.allow_rejected_rows:
        raise ScenarioError(
            f"app.csv: {len(imported.rejected)} row(s) of {csv_path} rejected (first: "
            f"{imported.rejected[0]}); the warehouse plan follows the CSV rows, so it is not "
            "filled from a list with holes unless app.allow_rejected_rows: true (their slots "
            "are then left empty)")
    cables = imported.cables[: spec.max_cables or None]
    if not cables:
        raise ScenarioError(f"app.csv: no valid cable in {csv_path}")
    plan = _plan(spec, [c.index for c in cables])
    diameters = [cable_diameter(c.section_mm2) for c in cables]
    builder = DiagramBuilder()
    station = builder.AddNamedSystem(
        "station", make_station(scenario, meshcat=meshcat, hardware=hardware, lcm=lcm))
    robot = station.robot(spec.robot)
    geometry = CellGeometry(tuple(spec.komax_release), tuple(spec.warehouse_origin),
                            tuple(spec.delivery), spec.approach_height)
    clip = ClipGeometry(angle_deg=spec.clip_angle_deg)
    error = PlacementError(lateral_std=spec.placement_error_std,
                           yaw_std_deg=spec.placement_yaw_std_deg)
    d_max = max(diameters)
    depth = snap_depth(clip, d_max, error) + 0.5 * clip.seat_depth
    # the wrist reads both clips of the cable: twice the per-clip limit
    limit = 2.0 * force_limit(clip, d_max, error=error)
    checks = [_check(clip, error, d) for d in diameters] if (
        mode == FILL and spec.retention_check) else None
    ops = _operations(spec, robot.model, robot.q0, plan, geometry, depth, mode, checks)
    period = scenario.control_period * 5
    tcp = builder.AddNamedSystem("tcp", TcpPosition(robot.model))
    world = builder.AddNamedSystem("world", WarehouseWorld(
        plan, diameters, mode, geometry=geometry, clip=clip, error=error, seed=spec.seed,
        period=period))
    snap_force = 2.0 * peak_force(clip, min(diameters), error=error)
    seq = builder.AddNamedSystem("sequencer", WarehouseSequencer(
        ops, robot.q0, limit, snap_force, max_attempts=spec.max_attempts, period=period,
        timing=SequencerTiming(spec.move_time, spec.short_time, spec.insert_time)))
    measured = station.GetOutputPort(f"{spec.robot}.position_measured")
    builder.Connect(measured, tcp.get_input_port())
    builder.Connect(measured, seq.GetInputPort("position_measured"))
    builder.Connect(tcp.get_output_port(), world.GetInputPort("tcp_position"))
    if hardware and spec.gripper == "lcm":  # a driver / emulator senses the cable itself
        gripper_command, gripper_status = add_gripper_lcm(
            builder, station.lcm, spec.gripper_command_channel, spec.gripper_status_channel,
            period)
    else:
        gripper = builder.AddNamedSystem("gripper_2fg7", Gripper2FG7(period=period))
        builder.Connect(world.GetOutputPort("object_diameter"),
                        gripper.GetInputPort("object_diameter"))
        gripper_command, gripper_status = gripper.GetInputPort("command"), gripper.GetOutputPort(
            "status")
    builder.Connect(gripper_status, world.GetInputPort("gripper_status"))
    builder.Connect(gripper_status, seq.GetInputPort("gripper_status"))
    builder.Connect(world.GetOutputPort("insertion_force"), seq.GetInputPort("insertion_force"))
    builder.Connect(seq.GetOutputPort("position_command"), station.GetInputPort(
        robot.command_port))
    builder.Connect(seq.GetOutputPort("gripper_command"), gripper_command)
    log = scenario.log_period
    loggers = {
        "progress": add_logger(builder, seq.GetOutputPort("progress"), "progress", log),
        "world": add_logger(builder, world.GetOutputPort("world_log"), "world", log),
        "force": add_logger(builder, world.GetOutputPort("insertion_force"), "force", log),
        "delivered": add_logger(builder, world.GetOutputPort("delivered_order"), "delivered",
                                log),
        "tcp": add_logger(builder, tcp.get_output_port(), "tcp", log),
        "gripper": add_logger(builder, gripper_status, "gripper", log),
        "position_measured": add_logger(builder, measured, "position_measured", log),
    }
    diagram = builder.Build()
    diagram.set_name(f"ura_{scenario.name}")
    extras = {"imported": imported, "csv": csv_path, "plan": plan, "mode": mode, "spec": spec,
              "force_limit_N": limit, "cables": cables, "ops": ops}
    app = AppDiagram(diagram, station, {"sequencer": seq}, loggers, extras=extras)
    app.metrics = lambda data: warehouse_metrics(app, data)
    app.plot = lambda path, data, title: _plot(app, path, data, title)
    if meshcat is not None:
        _show_slots(meshcat, plan, geometry)
    return app


def build_warehouse_fill_diagram(scenario: Scenario, meshcat: Meshcat | None = None,
                                 hardware: bool = False, lcm: DrakeLcm | str | None = None,
                                 ) -> AppDiagram:
    """Komax -> warehouse (module docstring)."""
    return _build(scenario, FILL, meshcat, hardware, lcm)


def build_warehouse_unload_diagram(scenario: Scenario, meshcat: Meshcat | None = None,
                                   hardware: bool = False, lcm: DrakeLcm | str | None = None,
                                   ) -> AppDiagram:
    """Warehouse -> wiring cell in wiring order (module docstring)."""
    return _build(scenario, UNLOAD, meshcat, hardware, lcm)


def _last(data: Logs, key: str) -> np.ndarray:
    rows = data.get(key)
    return rows[-1] if rows is not None and rows.shape[0] else np.zeros(0)


def warehouse_metrics(app: AppDiagram, data: Logs) -> dict[str, Any]:
    """The issue's JSON keys (module docstring); counts from the last logged sample."""
    ex = app.extras
    imported: EplanImport = ex["imported"]
    progress, world = _last(data, "progress"), _last(data, "world")
    out: dict[str, Any] = {
        "csv": ex["csv"], "cables_imported": len(imported.cables),
        "rows_rejected": [{"line": e.line, "column": e.column, "column_name": e.column_name,
                           "message": e.message} for e in imported.rejected],
        "cables_handled": len(ex["cables"]),
        # per handled cable (0-based, the metrics' cable ids): its CSV row position
        "csv_row_position": [c.index for c in ex["cables"]],
        "fill_order": ex["spec"].fill_order,
        # can the plan's LIFO unload hand the cables out in the CSV (production) order?
        "csv_order_servable": can_serve(ex["plan"], list(range(len(ex["plan"].slots)))),
    }
    if progress.size == 0:
        return out
    out["completed"] = bool(progress[7] > 0.5)
    if ex["mode"] == FILL:
        peaks = _insertion_peaks(data)
        out.update({
            "cables_placed": int(progress[3]), "insertions_failed": int(progress[6]),
            # the controller's retention checks that failed (part of insertions_failed)
            "retention_failures_detected": int(progress[9]),
            "insertions_retried": int(progress[5]), "cables_rejected": int(progress[4]),
            # ground truth: cables released in a slot where a tab had yielded (lost), and
            # the seated attempts with a yielded tab (what the retention check should see)
            "cables_in_warehouse": int(world[2]), "cables_not_retained": int(world[3]),
            "tab_yield_events": int(world[6]),
            "cables_dropped": int(world[4]),
            "force_limit_N": ex["force_limit_N"],
            # per insertion: the peak before the snap, both clips (the wrist's reading)
            "max_insertion_force_N": max(peaks, default=0.0),
            # the same per clip, averaged over the cables (Table 1.4's quantity)
            "mean_insertion_force_per_clip_N": float(np.mean(peaks)) / 2.0 if peaks else 0.0,
        })
    else:
        plan: FillPlan = ex["plan"]
        sequence, source = _unload_sequence(ex["spec"], plan)
        wiring = [s.cable for s in sequence]
        delivered = [int(c) for c in _last(data, "delivered") if c >= 0]
        out.update({
            # the order the unload was asked for and where it came from: "csv" (the
            # production order), "app.wiring_order", or "lifo_pop" (the CSV order cannot be
            # served: the stack popped, matching it says nothing about the wiring cell)
            "wiring_order": wiring, "wiring_order_source": source, "delivered_order": delivered,
            "delivered_in_csv_order": delivered == list(range(len(plan.slots))),
            "cables_delivered": len(delivered),
            "unload_order_matches_wiring_order": delivered == wiring,
        })
    return out


def _insertion_peaks(data: Logs) -> list[float]:
    """Each operation's last insertion peak [N] (the sequencer's pre-snap peak, both clips)."""
    progress = data.get("progress")
    if progress is None or progress.shape[0] == 0:
        return []
    peaks = []
    for op in np.unique(progress[:, 0]):
        rows = progress[progress[:, 0] == op]
        if rows[:, 8].max() > 0:
            peaks.append(float(rows[-1, 8]) if rows[-1, 8] > 0 else float(rows[:, 8].max()))
    return peaks


def _show_slots(meshcat: Meshcat, plan: FillPlan, geometry: CellGeometry) -> None:
    """Clip pairs as boxes (the plant has no warehouse geometry)."""
    from pydrake.geometry import Box, Rgba
    from pydrake.math import RigidTransform

    for k, slot in enumerate(plan.slots):
        for j, p in enumerate(slot.clips(plan.layout)):
            centre = np.asarray(geometry.warehouse_origin) + p - [0.0, 0.0, 0.008]
            path = f"/warehouse/slot{k}/clip{j}"
            meshcat.SetObject(path, Box(0.02, 0.012, 0.016), Rgba(0.9, 0.6, 0.1, 0.8))
            meshcat.SetTransform(path, RigidTransform(centre))


def _plot(app: AppDiagram, path: Path, data: Logs, title: str) -> Path:
    import matplotlib.pyplot as plt

    t = data["time"]
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    if app.extras["mode"] == FILL:
        axes[0].plot(t, data["force"][:, 0], label="insertion force (both clips)")
        axes[0].axhline(app.extras["force_limit_N"], color="r", ls="--", label="clip limit")
        axes[0].set_ylabel("force [N]")
    else:
        axes[0].plot(t, data["world"][:, 5], label="cables delivered to the wiring cell")
        axes[0].plot(t, data["world"][:, 2], label="cables in the warehouse")
        axes[0].set_ylabel("cables")
    axes[0].legend(loc="upper right")
    axes[1].plot(t, data["tcp"][:, 2], label="TCP z")
    axes[1].set_ylabel("TCP z [m]")
    ax2 = axes[1].twinx()
    ax2.plot(t, data["gripper"][:, 1] * 1e3, color="g", alpha=0.6, label="fingertip gap")
    ax2.set_ylabel("fingertip gap [mm]")
    labels = ("done", "failed ops", "retries", "flagged")
    for j, name in zip((3, 4, 5, 6), labels, strict=True):
        axes[2].plot(t, data["progress"][:, j], label=name)
    axes[2].set_ylabel("count")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(loc="upper left")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
