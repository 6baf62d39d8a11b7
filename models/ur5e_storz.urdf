<?xml version="1.0"?>
<!--
  Universal Robots UR5e with the Storz endoscopes of lbr_med7_r800_storz.urdf (pivot's 6-joint arm).

  Written by the pivot project from published kinematic facts:
  - kinematics: Universal Robots' published standard DH parameters of the UR5e,
      a = [0, -0.425, -0.3922, 0, 0, 0] m, d = [0.1625, 0, 0, 0.1333, 0.0997, 0.0996] m,
      alpha = [pi/2, 0, 0, pi/2, -pi/2, 0] rad.
    Each link frame ur5e_link_k is the DH frame k-1 turned by theta_k about its z axis (joint ur5e_joint_k's axis), so
    joint k's origin is Trans_z(d_{k-1}) Trans_x(a_{k-1}) Rot_x(alpha_{k-1}) and the flange ur5e_flange is DH frame 6:
    the forward kinematics is exactly the DH product (tested in test/robot/test_ur5e.cpp);
  - joint limits: position +-2 pi rad, velocity pi rad/s (180 deg/s) on every joint;
  - masses: the UR5e's published link masses; inertials are coarse solid-cylinder approximations and the geometry
    is deliberately simple (cylinders), sufficient for the simulator's position-controlled arm.

  The endoscopes hang from the flange exactly as on the LBR (same joint origins, same link names from
  storz_*_link_0 on, so robot::tiltEndoscope() and robot::straightEndoscope() work on this arm). The scope
  definitions are copies of those in lbr_med7_r800_storz.urdf; test/robot/test_ur5e.cpp checks that the
  flange -> x_i and flange -> optical-frame transforms of both scopes are identical in the two files.
-->
<robot name="ur5e_storz">
  <material name="ur_blue"><color rgba="0.35 0.55 0.75 1"/></material>
  <material name="ur_grey"><color rgba="0.80 0.80 0.82 1"/></material>
  <material name="steel"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="black"><color rgba="0.08 0.08 0.08 1"/></material>

  <link name="world"/>
  <joint name="ur5e_world_joint" type="fixed">
    <parent link="world"/><child link="ur5e_base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="ur5e_base_link">
    <inertial><origin xyz="0 0 -0.03" rpy="0 0 0"/><mass value="4.0"/>
      <inertia ixx="0.0062" ixy="0" ixz="0" iyy="0.0062" iyz="0" izz="0.0113"/></inertial>
    <visual><origin xyz="0 0 -0.03" rpy="0 0 0"/><geometry><cylinder radius="0.075" length="0.06"/></geometry><material name="ur_grey"/></visual>
    <collision><origin xyz="0 0 -0.03" rpy="0 0 0"/><geometry><cylinder radius="0.075" length="0.06"/></geometry></collision>
  </link>

  <joint name="ur5e_joint_1" type="revolute">
    <parent link="ur5e_base_link"/><child link="ur5e_link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="150"/>
  </joint>
  <link name="ur5e_link_1">
    <inertial><origin xyz="0 0 0.08125" rpy="0 0 0"/><mass value="3.761"/>
      <inertia ixx="0.011661" ixy="0" ixz="0" iyy="0.011661" iyz="0" izz="0.00677"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.065" length="0.13"/></geometry><material name="ur_blue"/></visual>
    <visual><origin xyz="0 0 0.08125" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1625"/></geometry><material name="ur_grey"/></visual>
    <collision><origin xyz="0 0 0.08125" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1625"/></geometry></collision>
  </link>

  <joint name="ur5e_joint_2" type="revolute">
    <parent link="ur5e_link_1"/><child link="ur5e_link_2"/>
    <origin xyz="0 0 0.1625" rpy="1.570796326794897 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="150"/>
  </joint>
  <link name="ur5e_link_2">
    <inertial><origin xyz="-0.2125 0 0" rpy="0 0 0"/><mass value="8.058"/>
      <inertia ixx="0.012188" ixy="0" ixz="0" iyy="0.127384" iyz="0" izz="0.127384"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.065" length="0.13"/></geometry><material name="ur_blue"/></visual>
    <visual><origin xyz="-0.2125 0 0" rpy="0 1.570796326794897 0"/><geometry><cylinder radius="0.055" length="0.425"/></geometry><material name="ur_grey"/></visual>
    <collision><origin xyz="-0.2125 0 0" rpy="0 1.570796326794897 0"/><geometry><cylinder radius="0.055" length="0.425"/></geometry></collision>
  </link>

  <joint name="ur5e_joint_3" type="revolute">
    <parent link="ur5e_link_2"/><child link="ur5e_link_3"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="150"/>
  </joint>
  <link name="ur5e_link_3">
    <inertial><origin xyz="-0.1961 0 0" rpy="0 0 0"/><mass value="2.846"/>
      <inertia ixx="0.002882" ixy="0" ixz="0" iyy="0.037922" iyz="0" izz="0.037922"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.12"/></geometry><material name="ur_blue"/></visual>
    <visual><origin xyz="-0.1961 0 0" rpy="0 1.570796326794897 0"/><geometry><cylinder radius="0.045" length="0.3922"/></geometry><material name="ur_grey"/></visual>
    <collision><origin xyz="-0.1961 0 0" rpy="0 1.570796326794897 0"/><geometry><cylinder radius="0.045" length="0.3922"/></geometry></collision>
  </link>

  <joint name="ur5e_joint_4" type="revolute">
    <parent link="ur5e_link_3"/><child link="ur5e_link_4"/>
    <origin xyz="-0.3922 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="28"/>
  </joint>
  <link name="ur5e_link_4">
    <inertial><origin xyz="0 0 0.06665" rpy="0 0 0"/><mass value="1.37"/>
      <inertia ixx="0.002722" ixy="0" ixz="0" iyy="0.002722" iyz="0" izz="0.001387"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.047" length="0.1"/></geometry><material name="ur_blue"/></visual>
    <visual><origin xyz="0 0 0.06665" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.1333"/></geometry><material name="ur_grey"/></visual>
    <collision><origin xyz="0 0 0.06665" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.1333"/></geometry></collision>
  </link>

  <joint name="ur5e_joint_5" type="revolute">
    <parent link="ur5e_link_4"/><child link="ur5e_link_5"/>
    <origin xyz="0 0 0.1333" rpy="1.570796326794897 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="28"/>
  </joint>
  <link name="ur5e_link_5">
    <inertial><origin xyz="0 0 0.04985" rpy="0 0 0"/><mass value="1.3"/>
      <inertia ixx="0.001735" ixy="0" ixz="0" iyy="0.001735" iyz="0" izz="0.001316"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.047" length="0.1"/></geometry><material name="ur_blue"/></visual>
    <visual><origin xyz="0 0 0.04985" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.0997"/></geometry><material name="ur_grey"/></visual>
    <collision><origin xyz="0 0 0.04985" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.0997"/></geometry></collision>
  </link>

  <joint name="ur5e_joint_6" type="revolute">
    <parent link="ur5e_link_5"/><child link="ur5e_link_6"/>
    <origin xyz="0 0 0.0997" rpy="-1.570796326794897 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="28"/>
  </joint>
  <link name="ur5e_link_6">
    <inertial><origin xyz="0 0 0.0498" rpy="0 0 0"/><mass value="0.365"/>
      <inertia ixx="0.000448" ixy="0" ixz="0" iyy="0.000448" iyz="0" izz="0.000292"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.047" length="0.09"/></geometry><material name="ur_blue"/></visual>
    <visual><origin xyz="0 0 0.0498" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.0996"/></geometry><material name="ur_grey"/></visual>
    <collision><origin xyz="0 0 0.0498" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.0996"/></geometry></collision>
  </link>

  <joint name="ur5e_joint_flange" type="fixed">
    <parent link="ur5e_link_6"/><child link="ur5e_flange"/>
    <origin xyz="0 0 0.0996" rpy="0 0 0"/>
  </joint>
  <link name="ur5e_flange"/>

  <!-- Storz Endocameleon tilt scope (the paper's), side-mounted: optical axis along -y of the flange. -->
  <joint name="ur5e_flange_storz_tilt_endoscope_joint" type="fixed">
    <parent link="ur5e_flange"/><child link="storz_tilt_endoscope_link_0"/>
    <origin xyz="0 0 0" rpy="0 -1.5707963267948966 1.5707963267948966"/>
  </joint>
  <link name="storz_tilt_endoscope_link_0">
    <inertial><origin xyz="0.03 0 0.012" rpy="0 0 0"/><mass value="0.2"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/></inertial>
    <visual><origin xyz="0.03 0 0.0125" rpy="0 0 0"/><geometry><box size="0.07 0.04 0.025"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0.03 0 0.0125" rpy="0 0 0"/><geometry><box size="0.07 0.04 0.025"/></geometry></collision>
  </link>
  <joint name="storz_tilt_endoscope_joint_1" type="fixed">
    <parent link="storz_tilt_endoscope_link_0"/><child link="storz_tilt_endoscope_link_1"/>
    <origin xyz="0.056 0.00165 0.025" rpy="0 0 0"/>
  </joint>
  <link name="storz_tilt_endoscope_link_1">
    <inertial><origin xyz="0 0 0.1437" rpy="0 0 0"/><mass value="0.25"/>
      <inertia ixx="0.0017" ixy="0" ixz="0" iyy="0.0017" iyz="0" izz="0.000003"/></inertial>
    <visual><origin xyz="0 0 -0.03" rpy="0 0 0"/><geometry><cylinder radius="0.016" length="0.06"/></geometry><material name="black"/></visual>
    <visual><origin xyz="0 0 0.1437" rpy="0 0 0"/><geometry><cylinder radius="0.005" length="0.2874"/></geometry><material name="steel"/></visual>
    <collision><origin xyz="0 0 0.1437" rpy="0 0 0"/><geometry><cylinder radius="0.005" length="0.2874"/></geometry></collision>
  </link>
  <joint name="storz_tilt_endoscope_joint_cm" type="fixed">
    <parent link="storz_tilt_endoscope_link_1"/><child link="storz_tilt_endoscope_link_cm"/>
    <origin xyz="0 0 0.2874" rpy="-1.5707963267948966 -1.5707963267948966 0"/>
  </joint>
  <link name="storz_tilt_endoscope_link_cm"/>
  <joint name="storz_tilt_endoscope_joint_cm_optical" type="fixed">
    <parent link="storz_tilt_endoscope_link_cm"/><child link="storz_tilt_endoscope_link_cm_optical"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 -1.5707963267948966"/>
  </joint>
  <link name="storz_tilt_endoscope_link_cm_optical"/>

  <!-- Storz straight scope (variant). -->
  <joint name="ur5e_flange_storz_endoscope_joint" type="fixed">
    <parent link="ur5e_flange"/><child link="storz_endoscope_link_0"/>
    <origin xyz="0 0 0" rpy="0 0 1.5707963267948966"/>
  </joint>
  <link name="storz_endoscope_link_0">
    <inertial><origin xyz="-0.01 0 0.02" rpy="0 0 0"/><mass value="0.2"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/></inertial>
    <visual><origin xyz="-0.0075 0 0.02075" rpy="0 0 0"/><geometry><box size="0.03 0.04 0.0415"/></geometry><material name="black"/></visual>
    <collision><origin xyz="-0.0075 0 0.02075" rpy="0 0 0"/><geometry><box size="0.03 0.04 0.0415"/></geometry></collision>
  </link>
  <joint name="storz_endoscope_joint_1" type="fixed">
    <parent link="storz_endoscope_link_0"/><child link="storz_endoscope_link_1"/>
    <origin xyz="-0.015 0 0.0415" rpy="0 0 0"/>
  </joint>
  <link name="storz_endoscope_link_1">
    <inertial><origin xyz="-0.08765 0 0" rpy="0 1.5707963267948966 0"/><mass value="0.2"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.000003"/></inertial>
    <visual><origin xyz="-0.08765 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.005" length="0.1753"/></geometry><material name="steel"/></visual>
    <collision><origin xyz="-0.08765 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.005" length="0.1753"/></geometry></collision>
  </link>
  <joint name="storz_endoscope_joint_cm" type="fixed">
    <parent link="storz_endoscope_link_1"/><child link="storz_endoscope_link_cm"/>
    <origin xyz="-0.1753 0 0" rpy="1.5707963267948966 0 3.141592653589793"/>
  </joint>
  <link name="storz_endoscope_link_cm"/>
  <joint name="storz_endoscope_joint_cm_optical" type="fixed">
    <parent link="storz_endoscope_link_cm"/><child link="storz_endoscope_link_cm_optical"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 -1.5707963267948966"/>
  </joint>
  <link name="storz_endoscope_link_cm_optical"/>
</robot>