# Thesis Sec. 1.4.4, Eq. 1.21, Table 1.3: grasp-and-lift of cables R = 1, 2, 3 mm and the
# aluminium tube with the minimum clamping force F_n = F_g / (2 mu) of the nominal object
# ("P_mean") and 10 % above it; per trial probe + closed-form Hertz fit + regressor, feedforward
# + pressure feedback, lift 15 mm and carry 20 mm slowly; success = object-pad slip < 1 mm.
# Seeded per-trial mass / friction (+- 3 % each, a simulation choice). One trial per object and
# level by default (8 cells); set lift_trials: 5 (or more) for success rates (~5x longer).
name: grasp_and_lift
application: grasp_and_lift
description: Grasp and lift with the Eq. 1.21 minimum clamping force, Table 1.3 layout
duration: 2.3
time_step: 0.002
log_period: 0.01
camera:
  position: [0.3, -0.3, 0.45]
  target: [0.0, 0.7, 0.3]
models:
  - model: hande_tactile_5x5
tactile:
  - seed: 0
    objects: [cable_r1, cable_r2, cable_r3, al_tube]
    lift_trials: 1
    force_margins: [0.0, 0.1]
    mass_spread: 0.03
    mu_spread: 0.03
    lift_height: 0.015
    carry_distance: 0.02
    slip_threshold: 0.001
    lift_max_indentation: 0.00025
