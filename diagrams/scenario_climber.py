"""Scenario section of the climber applications (thesis Ch. 2, CM3DP).

Plain dataclasses only, loaded by ``pydrake.common.yaml.yaml_load_typed`` as part of
:class:`ura.diagrams.scenario.Scenario`. No ``from __future__ import annotations``: Drake's
loader needs real type objects.
"""

import dataclasses as dc


@dc.dataclass
class ClimberSpec:
    """One climbing run of the CM3DP robot on a generated WAAM structure."""

    # Seed of the generated structure (per-hole deviations, Tables 2.1-2.2).
    structure_seed: int = 0
