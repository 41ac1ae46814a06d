# Cable warehouse, filling (thesis Sec. 1.5, Fig. 1.38): a UR5 with the 2FG7 and its
# inverted-kinematics adapter picks each cable of an EPLAN list (Fig. 1.34b) at the Komax
# release point, in CSV order, and inserts both of its ends into a clip pair of the LIFO
# matrix (pairs per 4-clip block, 55 mm between the clips). The insertion force (the 65 deg
# clip's compliant-tab model, read as a wrist F/T would) is checked against the clip's
# limit; it cannot see a tab yielding from the placement offset (the peak is independent of
# the offset), so after the snap the still-gripped cable is lifted back above the snap line
# and the pull read (app.retention_check): intact tabs hold, a yielded one does not; failed
# insertions are flagged and retried (max_attempts).
# `ura sim warehouse_fill --json`: cables_imported, rows_rejected, cables_placed,
# insertions_failed, retention_failures_detected, insertions_retried, plus the world's truth
# (cables_in_warehouse, cables_not_retained: released where a tab had yielded,
# tab_yield_events: seated attempts with a yielded tab).
# Another export: set app.csv (a path from the working directory).
# Measured (seed 0, 22 cables): completed, 22 placed, 10 yield events, all 10 detected by
# the retention check and retried, 0 not retained, 22 in the warehouse. Without the check
# (retention_check: false, as before it existed): 22 placed, 0 flagged, 9 not retained.
# The clip model puts the 65 deg clip's tabs at 0.83 of the ABS yield strain when centred
# (ura bench clips: 67 % success against the thesis's 100 %).
name: warehouse_fill
description: UR5 + 2FG7 fills the cable warehouse from the shipped EPLAN sample (LIFO plan, clip force checked, retries).
time_step: 0.004
control_period: 0.004
duration: 140.0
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
