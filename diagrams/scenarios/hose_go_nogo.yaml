# Thesis Sec. 1.3.3 / 1.3.5, Fig. 1.22: Go/No-Go inner-diameter tests (Eq. 1.8-1.9, s_t = 40 mm,
# C_It = 0.04 mm) on hoses of nominal inner diameter 1.6 mm (+-0.05 mm assumed), the tip aligned
# with the D = 10 mm countersunk block. 10 Go + 10 No-Go tests on nominal hoses (Fig. 1.22) and
# a seeded batch of 30 hoses with known diameters (30 % undersized, 30 % oversized) for the
# confusion matrix. The axial force comes from the pin's interference fit (Lame hoop stiffness
# of the hose wall x friction, ura/systems/hose/fit.py), the indicator from the pads' shear and
# the taxel model. The Go pin is guard-banded by the tactile test's dead band (no undersized
# hose accepted; in-tolerance hoses near the limits are rejected). In-tolerance hoses are
# drawn uniformly over the whole +-0.05 mm band (out-of-tolerance ones uniformly within
# out_band_mm = 0.1 mm beyond it): measured (seed 0) confusion [[6, 6], [0, 18]],
# false_go_rate 0, false_nogo_rate 0.50, dead band 0.0457 mm -> unresolvable_band_fraction
# 0.46; the rejected in-tolerance hoses sit at both edges (1.554-1.570 and 1.629-1.649 mm).
# (The former N(1.6, 0.008 mm) draw never reached the edges: [[12, 0], [0, 18]].)
# ~30 s on one core.
name: hose_go_nogo
description: Go/No-Go tests of the hose inner diameter, Fig. 1.22 and a confusion batch
duration: 3.0
time_step: 0.02
log_period: 0.02
models:
  - model: hande_tactile_5x5
app: !HoseGoNoGo
  seed: 0
  fig_tests: 10
  batch: 30
  undersize_share: 0.3
  oversize_share: 0.3
  nominal_id_mm: 1.6
  tolerance_mm: 0.05
  s_t_mm: 40.0
  C_It_mm: 0.04
