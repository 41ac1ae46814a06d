"""Scenario section of the production-cell applications: the cable warehouse (thesis Sec. 1.5).

Plain dataclasses only (no imports from the rest of ``ura.diagrams``), loaded by
``pydrake.common.yaml.yaml_load_typed``. No ``from __future__ import annotations``: Drake's
loader needs real type objects.

Example::

    app: !WarehouseFill
      robot: ur5
      csv: ""            # "" -> the shipped sample models/cells/eplan_sample.csv
      max_cables: 0      # 0 -> every imported cable
"""

import dataclasses as dc
import math
import typing
from pathlib import Path


@dc.dataclass
class WarehouseSpec:
    """One warehouse run on one arm with the 2FG7 adapter. SI units unless the name says
    otherwise (``_mm``, ``_deg``)."""

    # The arm (a scenario robot in position control).
    robot: str = ""
    # EPLAN cable list (Fig. 1.34b); "" -> the shipped sample. Relative paths are taken from
    # the working directory.
    csv: str = ""
    # Cables of the list to handle, in CSV order; 0 -> all.
    max_cables: int = 0
    # A list with rejected rows is refused (the plan follows the CSV rows); true: fill the
    # valid ones, each at its CSV row position's slot, the rejected rows' slots left empty.
    allow_rejected_rows: bool = False
    # warehouse_unload: the order the wiring cell wants the cables in (production indices,
    # 0-based); empty -> the LIFO order (the fill stack popped). Any order in which each
    # block's top cable comes before its bottom one can be served.
    wiring_order: list[int] = dc.field(default_factory=list)
    # How the fill is planned: "production" (the Komax output in CSV order, placed LIFO; the
    # CSV order then cannot be unloaded, the unload pops the stack) or "reverse_of_wiring"
    # (the Komax produces the list in the reverse of the wiring order - app.wiring_order, or
    # the CSV order when that is empty - so that the LIFO unload serves the wiring order).
    fill_order: str = "production"
    # Warehouse matrix (blocks of 4 clips, 2 cables each) and its pitches [m].
    rows: int = 3
    columns: int = 4
    block_pitch: float = 0.09
    row_pitch: float = 0.07
    level_pitch: float = 0.025
    # TCP positions [m] (world): the Komax release point, the first clip pair's first
    # contact, the wiring cell's delivery point.
    komax_release: list[float] = dc.field(default_factory=lambda: [0.45, -0.30, 0.20])
    warehouse_origin: list[float] = dc.field(default_factory=lambda: [0.30, 0.25, 0.10])
    delivery: list[float] = dc.field(default_factory=lambda: [0.0, 0.45, 0.20])
    approach_height: float = 0.05
    # Clip angle [deg] (48 / 65 / 77.7 in the thesis; 65 is the chosen design).
    clip_angle_deg: float = 65.0
    # Placement error of the cable at the clips: lateral sigma [m], yaw sigma [deg].
    placement_error_std: float = 0.5e-3
    placement_yaw_std_deg: float = 0.5
    # Insertion attempts per cable (the first + retries).
    max_attempts: int = 3
    # warehouse_fill: after the snap, lift the still-gripped cable back above the snap line
    # and require the clips' pull (a yielded tab does not hold); false: force limit only.
    retention_check: bool = True
    # Seed of the insertion draws.
    seed: int = 0
    # The 2FG7 on hardware ports: "model" (the gripper model in the diagram, as in
    # simulation) or "lcm" (URA's joint messages on these channels: a driver, or
    # python -m ura.systems.hardware.gripper2fg_emulator). Simulation always uses the model.
    gripper: str = "model"
    gripper_command_channel: str = "2FG7_COMMAND"
    gripper_status_channel: str = "2FG7_STATUS"
    # Motion times [s]: between stations, the short strokes, the insertion stroke.
    move_time: float = 1.0
    short_time: float = 0.3
    insert_time: float = 0.8


def _check(spec: WarehouseSpec, scenario: typing.Any) -> list[str]:
    errors = []
    robots = {r.name: r for r in scenario.robots}
    if spec.robot not in robots:
        errors.append(f"app.robot: '{spec.robot}' is not a robot; robots: {sorted(robots)}")
    elif robots[spec.robot].control_mode != "position":
        errors.append(f"app.robot: '{spec.robot}' must be in position control")
    if spec.csv and not Path(spec.csv).is_file():
        errors.append(f"app.csv: no file '{spec.csv}' (from {Path.cwd()})")
    for key in ("rows", "columns", "max_attempts"):
        if getattr(spec, key) < 1:
            errors.append(f"app.{key}: must be >= 1, got {getattr(spec, key)}")
    if spec.fill_order not in ("production", "reverse_of_wiring"):
        errors.append(f"app.fill_order: '{spec.fill_order}' is not 'production' or "
                      "'reverse_of_wiring'")
    if spec.gripper not in ("model", "lcm"):
        errors.append(f"app.gripper: '{spec.gripper}' is not 'model' or 'lcm'")
    if spec.max_cables < 0:
        errors.append(f"app.max_cables: must be >= 0 (0: all), got {spec.max_cables}")
    if not 0.0 < spec.clip_angle_deg < 90.0:
        errors.append(f"app.clip_angle_deg: must be in (0, 90), got {spec.clip_angle_deg}")
    for key in ("komax_release", "warehouse_origin", "delivery"):
        value = getattr(spec, key)
        if len(value) != 3 or not all(math.isfinite(v) for v in value):
            errors.append(f"app.{key}: must be 3 finite numbers [m], got {value}")
    for key in ("block_pitch", "row_pitch", "level_pitch", "approach_height", "move_time",
                "short_time", "insert_time"):
        if not getattr(spec, key) > 0:
            errors.append(f"app.{key}: must be > 0, got {getattr(spec, key)}")
    for key in ("placement_error_std", "placement_yaw_std_deg"):
        if not getattr(spec, key) >= 0:
            errors.append(f"app.{key}: must be >= 0, got {getattr(spec, key)}")
    return errors


@dc.dataclass
class WarehouseFill(WarehouseSpec):
    """Application ``warehouse_fill``: Komax -> warehouse, LIFO plan, clip insertion checked
    on the force, retried (Sec. 1.5.4)."""

    NAME: typing.ClassVar[str] = "warehouse_fill"
    BUILDER: typing.ClassVar[str] = "ura.diagrams.cells.warehouse:build_warehouse_fill_diagram"
    BACKENDS: typing.ClassVar[tuple[str, ...]] = ("sim", "hw")

    def check(self, scenario: typing.Any) -> list[str]:
        return _check(self, scenario)


@dc.dataclass
class WarehouseUnload(WarehouseSpec):
    """Application ``warehouse_unload``: a filled warehouse emptied in wiring order."""

    NAME: typing.ClassVar[str] = "warehouse_unload"
    BUILDER: typing.ClassVar[str] = (
        "ura.diagrams.cells.warehouse:build_warehouse_unload_diagram")
    BACKENDS: typing.ClassVar[tuple[str, ...]] = ("sim", "hw")

    def check(self, scenario: typing.Any) -> list[str]:
        return _check(self, scenario)
