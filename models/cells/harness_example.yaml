# The thesis's example harness (Sec. 1.2, Figs. 1.5, 1.9, 1.10): three branches with 6-, 11- and
# 10-pin connectors in snap-fit holders, routed through clips on the workbench and spot-taped.
# The thesis shows the layout (Fig. 1.9) but gives no coordinates: the positions below are
# ASSUMED, on a 0.6 m x 0.45 m board in front of the manipulation arm, holders on the left edge
# with their pull (x) axis pointing to the edge, clips with x along the wire's passage.
# Units: metres and degrees. Read by ura.systems.cells.harness_config.load_harness_config.
name: thesis_three_branch
bench: {xyz: [0.35, -0.10, 0.0], rpy_deg: [0, 0, 0]}
holders:
  H6:  {type: pin6,     xyz: [0.05,  0.12, 0.02], rpy_deg: [0, 0, 180]}
  H11: {type: pin10_11, xyz: [0.05,  0.00, 0.02], rpy_deg: [0, 0, 180]}
  H10: {type: pin10_11, xyz: [0.05, -0.12, 0.02], rpy_deg: [0, 0, 180]}
clips:
  C1: {xyz: [0.15,  0.12, 0.03], rpy_deg: [0, 0, 0]}
  C2: {xyz: [0.30,  0.12, 0.03], rpy_deg: [0, 0, 0]}
  C3: {xyz: [0.45, -0.02, 0.03], rpy_deg: [0, 0, -90]}
  C4: {xyz: [0.15,  0.00, 0.03], rpy_deg: [0, 0, 0]}
  C5: {xyz: [0.28,  0.00, 0.03], rpy_deg: [0, 0, 0]}
  C6: {xyz: [0.36, -0.14, 0.03], rpy_deg: [0, 0, -90]}
  C7: {xyz: [0.52,  0.00, 0.03], rpy_deg: [0, 0, 0]}
  C8: {xyz: [0.15, -0.12, 0.03], rpy_deg: [0, 0, 0]}
  C9: {xyz: [0.24, -0.24, 0.03], rpy_deg: [0, 0, -90]}
vias:
  V1: {xyz: [0.45,  0.12, 0.03]}
  V2: {xyz: [0.36,  0.00, 0.03]}
  V4: {xyz: [0.24, -0.12, 0.03]}
branches:
  B6:  {connector: H6,  pins: 6,  pitch: 0.0025, wire_diameter: 0.0016, length: 0.60}
  B11: {connector: H11, pins: 11, pitch: 0.0025, wire_diameter: 0.0014, length: 0.65}
  B10: {connector: H10, pins: 10, pitch: 0.0025, wire_diameter: 0.0014, length: 0.45}
sequence:
  - {op: insert, branch: B6}
  - {op: route, branch: B6, through: [C1, C2, V1, C3]}
  - {op: push, clip: C1, side: left}
  - {op: tape, clip: C2, dx: 0.02, dz: 0.015, x_rot_deg: 30}
  - {op: insert, branch: B11}
  # wire separation (Fig. 1.10b): two sub-branches in the same clips, side by side
  - {op: route, branch: B11, wires: [0, 5], through: [C4, C5, V2, C6], offset: -0.003}
  - {op: route, branch: B11, wires: [6, 10], through: [C4, C5, C7], offset: 0.003}
  - {op: push, clip: C4, side: right}
  - {op: tape, clip: C5, dx: 0.02, dz: 0.015, x_rot_deg: 30}
  - {op: insert, branch: B10}
  - {op: route, branch: B10, through: [C8, V4, C9]}
  - {op: tape, clip: C8, dx: 0.02, dz: 0.015, x_rot_deg: -30}
