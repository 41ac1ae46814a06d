name: dlo_stability
description: >
  Table 3.1 (thesis Sec. 3.1.3) on URA's mass-spring-damper cable (Eq. 3.1-3.6): five
  (E, n, dt) rows with the thesis's explicit fixed step (semi-implicit Euler) and with Drake's
  implicit Euler, a cable anchored at one end released horizontal; the explicit step bound per
  row; the same explicit rows on the cable length where the bound predicts the thesis's pattern.
# Each row runs for `duration` (row 5: 1e7 explicit steps of 1e-7 s per simulated second).
duration: 1.0
log_period: 0.005
# The study builds its own cable diagram (no plant); a scenario names at least one model:
# the rigid registry segment of the same cable (Table 1.3 cable_r2), unused by the study.
models:
  - model: cable_r2
    X_PB:
      translation: [0.0, 0.0, 1.0]
app: !DloStability
  # The thesis gives E, n and dt only: the cable is Table 1.3's cable_r2 (radius 2 mm,
  # 0.7-1.1 m long -> 0.9 m, Cu core + PVC jacket 4.1e3 kg/m^3), k_d a light air-like
  # damping (k_d / m = 0.22 1/s).
  length: 0.9
  radius: 0.002
  density: 4100.0
  damping: 0.001
  implicit_dt: 0.001
  pattern_check: true
  # Forward Euler on the physical cable with k_d = 2 N s/m per mass (chosen, heavily damped:
  # not in the thesis) for 1 s: the rival reading of "explicit" (table_3_1_forward_euler).
  forward_euler_horizon: 1.0
  forward_euler_damping: 2.0
