"""Scenario section of the tactile applications (thesis Sec. 1.1-1.4).

Plain dataclasses only, loaded by ``pydrake.common.yaml.yaml_load_typed`` as part of
:class:`ura.diagrams.scenario.Scenario`. No ``from __future__ import annotations``: Drake's
loader needs real type objects.
"""

import dataclasses as dc


@dc.dataclass
class TactileSpec:
    """One tactile experiment (calibration, alignment, grasp-and-lift, connector pull)."""

    # Seed of sensor noise and trial randomisation.
    seed: int = 0
