"""Application class of the wire-harness cell (thesis Sec. 1.2): ``harness_assembly``.

Plain dataclasses loaded by ``pydrake.common.yaml.yaml_load_typed`` as part of
:class:`ura.diagrams.scenario.Scenario`; registered in :mod:`.scenario_apps`. No ``from
__future__ import annotations``: Drake's loader needs real type objects.

Example::

    app: !HarnessAssembly
      config: ""                 # "" -> models/cells/harness_example.yaml
      manipulation: ur5_manip
      auxiliary: ur5_aux
      max_operations: 0          # 0 -> the whole sequence
"""

import dataclasses as dc
import typing
from pathlib import Path


@dc.dataclass
class HarnessAssembly:
    """Application ``harness_assembly``: the harness configuration planned (insert / route /
    push / tape) and executed as one diagram on two arms, then inspected per clip, failed clips
    re-pushed and inspected again (Sec. 1.2.3-1.2.5). The manipulation arm inserts, routes and
    pushes; the auxiliary arm tapes and parks: it does NOT hold the harness (the issue asks for
    a holding arm; not done). Simulation only (``BACKENDS``)."""

    NAME: typing.ClassVar[str] = "harness_assembly"
    BUILDER: typing.ClassVar[str] = "ura.diagrams.cells.harness:build_harness_diagram"
    # Simulation only: on the hardware station the connector pull's stop indicator would still
    # be the modelled force / K (the harness cell has no tactile port), and the holder, wires,
    # clips and the inspection cloud are models: ``ura hw harness_assembly`` is refused.
    BACKENDS: typing.ClassVar[tuple[str, ...]] = ("sim",)

    # Harness configuration file (ura.systems.cells.harness_config); "" -> the thesis's
    # example harness. Relative paths are taken from the working directory.
    config: str = ""
    # The manipulation arm (tactile fingers: inserts, routes, pushes) and the auxiliary arm
    # (taping gun: tapes, then parks; it does not hold the harness): scenario robots in
    # position control.
    manipulation: str = "ur5_manip"
    auxiliary: str = "ur5_aux"
    # Operations of the sequence to run, in order; 0 -> all.
    max_operations: int = 0
    # Corrective pushes available after the first inspection (slots in the schedule).
    max_corrections: int = 2
    # Fault injection: clips whose retention tab catches the routed wires (they stay on the tab
    # until pushed; the inspection must find them).
    unseated_clips: list[str] = dc.field(default_factory=list)
    # Perturbation of the WORLD, not of the plan: clip -> [dx, dy, dz] [m] (bench frame) by
    # which the clip actually sits off its configured frame. The configuration is what the
    # robot believes: the plan, the pushes and the inspection's crops use the configured frame.
    world_clip_offsets: dict[str, list[float]] = dc.field(default_factory=dict)
    # Depth noise of the synthetic inspection cloud (standard deviation) [m], seeded.
    cloud_noise_std: float = 0.2e-3
    seed: int = 0

    def check(self, scenario: typing.Any) -> list[str]:
        errors = []
        robots = {r.name: r for r in scenario.robots}
        for key in ("manipulation", "auxiliary"):
            name = getattr(self, key)
            if name not in robots:
                errors.append(f"app.{key}: '{name}' is not a robot; robots: {sorted(robots)}")
            elif robots[name].control_mode != "position":
                errors.append(f"app.{key}: '{name}' must be in position control")
        if self.manipulation == self.auxiliary:
            errors.append("app.auxiliary: must be another robot than app.manipulation")
        if self.config and not Path(self.config).is_file():
            errors.append(f"app.config: no file '{self.config}' (from {Path.cwd()})")
        if self.max_operations < 0:
            errors.append(f"app.max_operations: must be >= 0 (0: all), got "
                          f"{self.max_operations}")
        if self.max_corrections < 0:
            errors.append(f"app.max_corrections: must be >= 0, got {self.max_corrections}")
        for clip, d in self.world_clip_offsets.items():
            if len(d) != 3 or not all(abs(v) < 0.05 for v in d):
                errors.append(f"app.world_clip_offsets.{clip}: expected [dx, dy, dz] [m], each "
                              f"under 0.05 m, got {d}")
        if not self.cloud_noise_std >= 0:
            errors.append(f"app.cloud_noise_std: must be >= 0, got {self.cloud_noise_std}")
        return errors
