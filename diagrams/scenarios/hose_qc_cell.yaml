# Thesis Sec. 1.3.2, Fig. 1.15-1.16: the whole hose QC workflow as one state machine per hose:
# pick from the extrusion-line collector, release on the inclined alignment support (the hose
# slides to the mechanical stop), re-pick, spiral search (Eq. 1.6-1.7) + Go test on the Go unit,
# spiral search + No-Go test on the No-Go unit (Eq. 1.8-1.9), accept / reject bin, home. Three
# hoses: nominal (accepted), undersized and oversized (rejected), with seeded placement errors
# of the two units. `inject` runs a failure path instead (spiral_exhausted, gonogo_ambiguous,
# pick_failed): it must end in that named outcome and the SAFE state. The cut-and-inspect branch
# is not wired to the cutter / microscope devices here yet (cut_and_inspect: false).
name: hose_qc_cell
description: Hose QC workflow of Fig. 1.16 (pick, align, re-pick, spiral + Go/No-Go, bins)
duration: 20.0
time_step: 0.02
log_period: 0.02
models:
  - model: hande_tactile_5x5
app: !HoseQcCell
  seed: 0
  hoses: 3
  placement_error_mm: 8.0
  gonogo: true
  cut_and_inspect: false
  inject: ""
