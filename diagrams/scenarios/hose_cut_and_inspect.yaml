# Thesis Sec. 1.3.4, Fig. 1.20 / 1.23: the cut-and-inspect branch of the workflow (Fig. 1.16) for
# three hose sections (double lumen 1.6 mm, single lumen 1.25 mm, single lumen with burrs): pick,
# align on the support, re-pick, spiral into the cutter's countersunk block, cut (CutterSystem
# over the simulated board), then under the simulated microscope Algorithm 1 (centring,
# epsilon = 10 px) and Algorithm 2 (autofocus, T_f = 400, alpha = 0.5, dz = 10 mm) close the loop
# through the arm; the burr case must be reported as a defect (rejected). The hose arrives 27 mm
# beyond the focus and 0.7 mm off centre (focus_offset_mm). Devices: ura/systems/hose/cutter*.py,
# microscope*.py (the devices engineer's); the workflow and the cell are this app's.
name: hose_cut_and_inspect
description: Cut, centre and focus hose sections under the microscope (thesis Fig. 1.23)
duration: 40.0
time_step: 0.02
log_period: 0.02
models:
  - model: hande_tactile_5x5
app: !HoseCutAndInspect
  seed: 0
  section_kinds: [double, single, single_burr]
  focus_offset_mm: [27.0, 0.6, -0.4]
  gonogo: false
  cut_and_inspect: true
