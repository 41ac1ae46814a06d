# URA wire-harness cell (thesis Sec. 1.2.1, Fig. 1.3): the pinboard of the example harness
# (models/cells/harness_example.yaml; harness_bench.sdf is generated from it by
# ura.systems.cells.harness_model.bench_sdf) and two 6-DoF arms on the same table level
# (world z = 0 = the board's top):
#   ur5_manip  the manipulation arm (thesis: UR5 with the tactile 2x6-proximity fingers), behind
#              the board's +y edge, facing -y;
#   ur5_aux    the auxiliary arm with the taping gun (thesis: Doosan M0609; no model package of
#              it exists here, so a second UR5 stands in), behind the -y edge, facing +y.
# The bench link frame is the configuration's bench frame (xyz [0.35, -0.10, 0]). Placements
# chosen so that every TCP reference of the example plan is reachable with the tool down
# (tool length 0.16 m). Requires the converted UR5 (get_model("harness_cell").path()).
directives:
- add_model:
    name: harness_bench
    file: package://ura_models/cells/harness_bench.sdf
- add_weld:
    parent: world
    child: harness_bench::bench
    X_PC:
      translation: [0.35, -0.10, 0.0]
- add_model:
    name: ur5_manip
    file: package://ura_erd/ur5/ur5.urdf
    default_joint_positions:
      shoulder_pan_joint: [0.0]
      shoulder_lift_joint: [-1.5707963267948966]
      elbow_joint: [1.5707963267948966]
      wrist_1_joint: [-1.5707963267948966]
      wrist_2_joint: [-1.5707963267948966]
      wrist_3_joint: [0.0]
- add_weld:
    parent: world
    child: ur5_manip::base_link
    X_PC:
      translation: [0.62, 0.32, 0.0]
      rotation: !Rpy { deg: [0.0, 0.0, -90.0] }
- add_model:
    name: ur5_aux
    file: package://ura_erd/ur5/ur5.urdf
    default_joint_positions:
      shoulder_pan_joint: [0.0]
      shoulder_lift_joint: [-1.5707963267948966]
      elbow_joint: [1.5707963267948966]
      wrist_1_joint: [-1.5707963267948966]
      wrist_2_joint: [-1.5707963267948966]
      wrist_3_joint: [0.0]
- add_weld:
    parent: world
    child: ur5_aux::base_link
    X_PC:
      translation: [0.62, -0.63, 0.0]
      rotation: !Rpy { deg: [0.0, 0.0, 90.0] }
