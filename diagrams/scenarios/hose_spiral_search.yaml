# Thesis Sec. 1.3.3 / 1.3.5, Fig. 1.21: blind Archimedean spiral search (Eq. 1.6-1.7) for the
# countersink entrance of resin blocks with D = 10 mm and D = 5 mm, 50 seeded lateral placement
# errors each (uniform in an 8 mm disc: assumed bound of the hose tip's error after the re-pick
# plus the block's placement; the thesis gives no distribution, only one run per D: 12 attempts
# at D = 10 mm, up to 16 at D = 5 mm). Contact = the tactile indicator C_I above 0.04 mm
# (from the pads' shear under the axial load the hose tip meets: ura/systems/hose/cell.py),
# found = the centring validation depth s_st = 20 mm reached. Reduced cell plant (no Drake
# MultibodyPlant: the tactile bench's wrist has no second lateral axis): see the module
# docstrings. ~1.5-2 min on one core for the 100 trials; tests run fewer.
name: hose_spiral_search
description: Blind spiral search for the countersink, D = 10 and 5 mm (thesis Fig. 1.21)
duration: 16.0
time_step: 0.02
log_period: 0.02
models:
  - model: hande_tactile_5x5
app: !HoseSpiralSearch
  seed: 0
  trials: 50
  diameters_mm: [10.0, 5.0]
  placement_error_mm: 8.0
  search_radius_mm: 12.0
  C_It_mm: 0.04
  s_st_mm: 20.0
  insert_speed: 0.04
