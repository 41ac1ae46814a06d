# Cable warehouse, filling (thesis Sec. 1.5, Fig. 1.38): a UR5 with the 2FG7 and its
# inverted-kinematics adapter picks each cable of an EPLAN list (Fig. 1.34b) at the Komax
# release point, in CSV order, and inserts both of its ends into a clip pair of the LIFO
# matrix (pairs per 4-clip block, 55 mm between the clips). The insertion force (the 65 deg
# clip's compliant-tab model, read as a wrist F/T would) is checked against the clip's limit;
# failed insertions are flagged and retried (max_attempts).
# `ura sim warehouse_fill --json`: cables_imported, rows_rejected, cables_placed,
# insertions_failed, insertions_retried, plus the world's truth (cables_in_warehouse,
# cables_not_retained: a tab that yielded; the controller cannot see it).
# Another export: set app.csv (a path from the working directory).
# Measured (seed 0, 22 cables): completed, 22 placed, 0 flagged / retried, 13 retained and 9
# not retained: the clip model puts the 65 deg clip's tabs at 0.83 of the ABS yield strain
# when centred, so the placement error's residual offset yields a tab in ~1/3 of the cables
# (ura bench clips: 67 % success against the thesis's 100 %). 16 s of CPU.
name: warehouse_fill
description: UR5 + 2FG7 fills the cable warehouse from the shipped EPLAN sample (LIFO plan, clip force checked, retries).
time_step: 0.004
control_period: 0.004
duration: 115.0
log_period: 0.02
camera:
  position: [1.3, -0.6, 0.9]
  target: [0.3, 0.1, 0.15]
models:
  - model: ur5
    name: ur5
robots:
  - name: ur5
    control_mode: position
    q0: [0.0, -1.9, 1.9, -1.57, -1.57, 0.0]
app: !WarehouseFill
  robot: ur5
  csv: ""
  max_cables: 0
  clip_angle_deg: 65.0
  seed: 0
