"""Scenario section of the tactile applications (thesis Sec. 1.1-1.4).

Plain dataclasses only, loaded by ``pydrake.common.yaml.yaml_load_typed`` as part of
:class:`ura.diagrams.scenario.Scenario`. No ``from __future__ import annotations``: Drake's
loader needs real type objects.
"""

import dataclasses as dc


@dc.dataclass
class TactileSpec:
    """One tactile experiment (calibration, alignment, grasp-and-lift, connector pull).

    Units SI unless the name says otherwise (``_mm``, ``_deg``).
    """

    # Seed of sensor noise and trial randomisation.
    seed: int = 0
    # tactile_calibration: cable radii [mm] probed side by side, one cell each.
    radii_mm: list[float] = dc.field(default_factory=lambda: [1.0, 2.0, 3.0])
    # Bayesian optimisation calls per radius (thesis: 200; fewer keep a default run short).
    bo_calls: int = 30
    # Probing: finger travel past first contact [m], close/open cycles, cycle time [s].
    max_indentation: float = 0.5e-3
    n_cycles: int = 2
    cycle_time: float = 2.0
    # Noise of the reference force reading [N] (the F/T sensor of the calibration).
    force_noise_std: float = 0.1
    # Sensor output noise [V] (TaxelArrayParams.noise_std).
    noise_std: float = 0.003
    # connector_pull: centroid-indicator threshold [m], latch stiffness [N/m], pull speed
    # [m/s], normal force the fingers squeeze with [N].
    threshold: float = 0.2e-3
    latch_stiffness: float = 2000.0
    pull_speed: float = 0.004
    clamp_force: float = 15.0
