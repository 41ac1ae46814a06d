# Wire-harness cell (thesis Sec. 1.2, Figs. 1.3, 1.9-1.10): the thesis's three-branch example
# harness (models/cells/harness_example.yaml; positions assumed) planned from its configuration
# and executed as one diagram on the harness cell: ur5_manip (the tactile-finger arm) inserts the
# 6-, 11- and 10-pin connectors (pull stopped by the tactile indicator at 0.2 mm), routes the
# wires through the clips (the 11-pin branch split in two sub-branches with +-3 mm offsets) and
# pushes; ur5_aux (a UR5 standing in for the Doosan M0609) spot-tapes and parks (it does not
# hold the harness). Simulation only (`ura hw` is refused: no tactile port). Then the per-clip
# inspection of a synthetic depth cloud of where the wires ended up; failed clips are re-pushed
# and inspected again. q0: each arm parked, tool down, clear of the other (IK: ur5_manip's TCP
# at [0.45, 0.12, 0.25], ur5_aux's at [0.62, -0.45, 0.25]); an arm returns there before the other
# one works (the arms' links collide otherwise).
# PREDICTION: the indicator's stiffness is the pad shear model's (61.8 N/mm, 0.2 mm at 12.4 N,
# ura.systems.cells.harness_world.K_TACTILE): the 10/11-pin holders lock, the 6-pin pull (fins
# 1 + 15 N) stops inside the fins, before locking (its insert is reported failed).
# `ura sim harness_assembly --json`: per operation `outcome` ("ok" / "failed: reason"),
# `completed`, the inspections and the corrective pushes.
name: harness_assembly
description: Dual-UR5 harness cell routes and tapes the thesis's three-branch harness from its configuration; per-clip inspection with corrective pushes.
time_step: 0.004
control_period: 0.008
duration: 129.0
log_period: 0.04
camera:
  position: [1.5, -0.9, 1.0]
  target: [0.62, -0.15, 0.05]
models:
  - model: harness_cell
robots:
  - name: ur5_manip
    control_mode: position
    q0: [-1.1335, -2.1831, 2.0415, -1.4292, -1.5707, 2.008]
  - name: ur5_aux
    control_mode: position
    q0: [-0.6512, -2.4332, 2.1045, -1.2421, -1.5709, -0.6512]
app: !HarnessAssembly
  config: ""
  manipulation: ur5_manip
  auxiliary: ur5_aux
  max_operations: 0
  max_corrections: 2
  unseated_clips: []
