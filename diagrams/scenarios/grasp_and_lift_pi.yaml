# URA'S ff_pi VARIANT of grasp_and_lift.yaml (NOT the thesis' loop): the same trials with
# pressure_loop: ff_pi (feedforward + P + an integral term, ki = kp / integral_time, URA's
# option), which removes the P loop's steady pressure error; everything else as below.
# Thesis Sec. 1.4.4, Eq. 1.21, Table 1.3: grasp-and-lift of cables R = 1, 2, 3 mm and the
# aluminium tube with the minimum clamping force F_n = F_g / (2 mu) of the nominal object
# ("P_mean") and 10 % above the heaviest nominal object of the length range (the thesis' "10 %
# increase over the maximum clamping force observed in the dataset"); per trial probe +
# closed-form Hertz fit (on the probe samples F_ref <= max(3 F_target, 0.25 N)) + regressor
# (on the measured finger position), then URA's ff_pi loop (Fig. 1.25's feedforward + P
# pressure feedback + integral term), lift 15 mm and carry 20 mm (0.35 s each, raised cosines,
# peak acceleration < 0.1 g); success = object-pad slip < 1 mm. The integral term removes
# the P loop's steady pressure error; what remains is the per-trial Hertz calibration's.
# Targets below the Eq. 1.5 feature's
# floor (cable_r1's 0.035 N; sensor_floor in the metrics) are flagged
# target_below_sensor_floor: the loop cannot see them and holds more.
# PREDICTION: 20 seeded real objects per object (length over the Table 1.3 range, density
# 1.8-2.4 t/m^3 from BS EN 50525-2-31 PVC-wire tables, silicone friction PVC 0.4-0.9 / Al
# 0.3-0.7 (assumed, weakly sourced), cable bending modulus 20-200 MPa; sources in
# ura/systems/tactile/lift_objects.py), hanging cable halves as 3-link chains with the mass of
# the drawn length, hydroelastic pads; the controller knows only the nominal (mean) object.
# 160 cells (20 x 4 objects x 2 levels), run as 10 consecutive batches of 16 cells (one plant
# and diagram each: Drake's Build grows ~n^4 with the cells of one plant), logs merged; ~25 min
# wall on a loaded 2-core machine. `lift_trials: 2` for a quick look.
name: grasp_and_lift_pi
description: Grasp and lift, Table 1.3 layout, with URA's ff_pi loop (not the thesis' ff + P)
duration: 1.9
time_step: 0.002
log_period: 0.02
camera:
  position: [0.3, -0.3, 0.45]
  target: [0.0, 0.7, 0.3]
models:
  - model: hande_tactile_5x5
app: !GraspAndLift
  seed: 0
  objects: [cable_r1, cable_r2, cable_r3, al_tube]
  lift_trials: 20
  force_margins: [0.0, 0.1]
  margin_basis: max
  chain_links: 3
  pressure_loop: ff_pi  # URA's variant (integral_time 0.1 s)
  lift_height: 0.015
  carry_distance: 0.02
  slip_threshold: 0.001
  lift_max_indentation: 0.00025
