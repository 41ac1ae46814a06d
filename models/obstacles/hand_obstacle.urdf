<?xml version="1.0"?>
<!-- A person's hand as a moving obstacle (thesis Sec. 4.5, Fig. 4.15): palm, four fingers and a
     thumb, moved by three prismatic joints x, y, z from hand_base, which the registry welds to the world (the station drives them
     along a scripted path with PD actuators and a gravity feed-forward). Light (0.4 kg) so
     that the drive is stiff; skin-coloured so that the depth camera and the replay show it. -->
<robot name="hand_obstacle">
  <material name="skin"><color rgba="0.93 0.72 0.60 1"/></material>
  <link name="hand_base"/>
  <link name="hand_x">
    <inertial><mass value="0.01"/><inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="hand_y">
    <inertial><mass value="0.01"/><inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="hand">
    <inertial><mass value="0.4"/><inertia ixx="4e-4" iyy="4e-4" izz="2e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.03 0.085 0.095"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 -0.030 0.090"/><geometry><cylinder radius="0.009" length="0.085"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 -0.010 0.097"/><geometry><cylinder radius="0.0095" length="0.1"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0.010 0.093"/><geometry><cylinder radius="0.0093" length="0.092"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0.030 0.083"/><geometry><cylinder radius="0.008" length="0.072"/></geometry><material name="skin"/></visual>
    <visual><origin xyz="0 0.058 0.005" rpy="0.9 0 0"/><geometry><cylinder radius="0.011" length="0.07"/></geometry><material name="skin"/></visual>
    <collision><origin xyz="0 0 0.04"/><geometry><box size="0.03 0.09 0.19"/></geometry></collision>
  </link>
  <joint name="hand_x_joint" type="prismatic">
    <parent link="hand_base"/><child link="hand_x"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="200" velocity="3"/>
  </joint>
  <joint name="hand_y_joint" type="prismatic">
    <parent link="hand_x"/><child link="hand_y"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="200" velocity="3"/>
  </joint>
  <joint name="hand_z_joint" type="prismatic">
    <parent link="hand_y"/><child link="hand"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="200" velocity="3"/>
  </joint>
</robot>
