"""Application classes of the deformable-cable (DLO) studies (thesis Sec. 3.1).

Plain dataclasses loaded by ``pydrake.common.yaml.yaml_load_typed`` as part of
:class:`ura.diagrams.scenario.Scenario`; registered in :mod:`.scenario_apps`. No ``from
__future__ import annotations``: Drake's loader needs real type objects.
"""

import dataclasses as dc
import math
import typing


@dc.dataclass
class DloStability:
    """Application ``dlo_stability``: Table 3.1 (Sec. 3.1.3) on URA's mass-spring-damper cable.

    The cable's length, radius, density and damping (the thesis gives E, n and dt only);
    defaults: the thesis's Table 1.3 cable ``cable_r2`` (radius 2 mm, 0.7-1.1 m: 0.9 m; Cu core
    + PVC jacket, 4.1e3 kg/m^3) and a light air-like damping (k_d / m = 0.22 1/s). Each row
    runs for the scenario's ``duration`` [s].
    """

    NAME: typing.ClassVar[str] = "dlo_stability"
    BUILDER: typing.ClassVar[str] = "ura.diagrams.dlo.stability:build_dlo_stability_diagram"
    BACKENDS: typing.ClassVar[tuple[str, ...]] = ("sim",)

    length: float = 0.9  # [m]
    radius: float = 2.0e-3  # [m]
    density: float = 0.36 * 8900.0 + 0.64 * 1400.0  # [kg/m^3]
    damping: float = 1.0e-3  # k_d [N s/m] per mass (Eq. 3.1)
    # Fixed step of the implicit-Euler rows [s].
    implicit_dt: float = 1.0e-3
    # Also run the explicit rows on the cable length inside the range where the step bound
    # predicts the thesis's pattern (table_3_1_pattern_length in the metrics).
    pattern_check: bool = True
    # The forward-Euler reading (table_3_1_forward_euler): its horizon [s] (0: skip; row 5
    # costs ~12 s of wall time per simulated second) and its k_d [N s/m] per mass (chosen,
    # heavily damped: not in the thesis).
    forward_euler_horizon: float = 1.0
    forward_euler_damping: float = 2.0

    def check(self, scenario: typing.Any) -> list[str]:
        errors = []
        for name in ("length", "radius", "density", "implicit_dt"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                errors.append(f"app.{name}: must be > 0, got {value}")
        for name in ("damping", "forward_euler_horizon", "forward_euler_damping"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                errors.append(f"app.{name}: must be >= 0, got {value}")
        if scenario.duration <= 0:
            errors.append(f"duration: the rows need a horizon > 0 s, got {scenario.duration}")
        return errors
