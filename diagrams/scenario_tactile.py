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
    # Gripper loop (Fig. 1.25): integral time [s] of the optional integral term added to the
    # proportional pressure feedback (ki = kp / integral_time; 0 = the thesis' pure P loop).
    integral_time: float = 0.1
    # cable_alignment (Sec. 1.4.4, Fig. 1.29-1.31): radii [mm], trials per radius, target
    # forces [N] per finger (cycled over the trials), seeded initial misalignment bounds,
    # alignment thresholds, corrective steps allowed (thesis: within five).
    alignment_radii_mm: list[float] = dc.field(default_factory=lambda: [2.0, 3.0])
    alignment_trials: int = 2
    target_forces_N: list[float] = dc.field(default_factory=lambda: [1.0, 2.0])
    max_angle_deg: float = 15.0
    max_offset_mm: float = 2.0
    angle_tol_deg: float = 2.0
    offset_tol_mm: float = 0.5
    max_steps: int = 5
    # grasp_and_lift (Table 1.3, Eq. 1.21): objects (objects.OBJECTS names), trials per
    # object and force level, force margins over the Eq. 1.21 minimum (0 = P_mean, 0.1 =
    # P_mean + 10 %), per-trial mass / friction spread (uniform +- fraction, seeded), lift
    # height and carry distance [m], slip threshold [m] (object-pad displacement that counts
    # as a failure).
    objects: list[str] = dc.field(
        default_factory=lambda: ["cable_r1", "cable_r2", "cable_r3", "al_tube"])
    lift_trials: int = 1
    force_margins: list[float] = dc.field(default_factory=lambda: [0.0, 0.1])
    mass_spread: float = 0.03
    mu_spread: float = 0.03
    lift_height: float = 0.015
    carry_distance: float = 0.02
    slip_threshold: float = 1.0e-3
    lift_max_indentation: float = 0.25e-3
