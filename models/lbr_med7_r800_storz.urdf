<?xml version="1.0"?>
<!--
  KUKA LBR Med 7 R800 with the two Storz endoscopes used by Huber et al. (pivot's one robot description,
  shared by the controller and the simulator).

  Written by the pivot project from published kinematic facts:
  - arm joint origins and axes: the KUKA Med 7 kinematics as given in the authors' med7.xacro
    (docs/method.md §models); equivalent standard DH d = [0.34, 0, 0.40, 0, 0.40, 0, 0.126];
  - joint limits: lbr_fri_ros2_stack joint_limits.yaml (KUKA data sheet): position +-170/120/170/120/170/120/175 deg,
    velocity 98/98/100/130/140/180/180 deg/s (values below in rad and rad/s);
  - endoscope mounts: storz_tilt_endoscope.xacro and storz_endoscope.xacro (docs/method.md §models).
  Geometry is deliberately simple (cylinders and spheres); inertials are coarse cylinder approximations,
  sufficient for the simulator's position-controlled arm.

  Both scopes hang from the flange (lbr_link_ee). A chain is chosen by its tip link:
  - tilt scope (default, the paper's Storz Endocameleon):
      x_i     = storz_tilt_endoscope_link_1,  x_{i+1} = storz_tilt_endoscope_link_cm_optical  (L = 0.2874 m)
  - straight scope (variant):
      x_i     = storz_endoscope_link_1,       x_{i+1} = storz_endoscope_link_cm_optical       (L = 0.1753 m)
  The simulator builds only the selected scope's subtree. Optical frames follow OpenCV: x right, y down, z out.
-->
<robot name="lbr_med7_r800_storz">
  <material name="kuka_grey"><color rgba="0.75 0.75 0.78 1"/></material>
  <material name="kuka_orange"><color rgba="0.95 0.45 0.10 1"/></material>
  <material name="steel"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="black"><color rgba="0.08 0.08 0.08 1"/></material>

  <link name="world"/>
  <joint name="lbr_world_joint" type="fixed">
    <parent link="world"/><child link="lbr_link_0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <link name="lbr_link_0">
    <inertial><origin xyz="0 0 0.07" rpy="0 0 0"/><mass value="4.0"/>
      <inertia ixx="0.0120" ixy="0" ixz="0" iyy="0.0120" iyz="0" izz="0.0128"/></inertial>
    <visual><origin xyz="0 0 0.07375" rpy="0 0 0"/><geometry><cylinder radius="0.08" length="0.1475"/></geometry><material name="kuka_grey"/></visual>
    <collision><origin xyz="0 0 0.07375" rpy="0 0 0"/><geometry><cylinder radius="0.08" length="0.1475"/></geometry></collision>
  </link>

  <joint name="lbr_A1" type="revolute">
    <parent link="lbr_link_0"/><child link="lbr_link_1"/>
    <origin xyz="0 0 0.1475" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" velocity="1.7104226669544429" effort="200"/>
  </joint>
  <link name="lbr_link_1">
    <inertial><origin xyz="0 -0.01 0.10" rpy="0 0 0"/><mass value="3.4"/>
      <inertia ixx="0.0155" ixy="0" ixz="0" iyy="0.0155" iyz="0" izz="0.0083"/></inertial>
    <visual><origin xyz="0 0 0.09625" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.1925"/></geometry><material name="kuka_grey"/></visual>
    <collision><origin xyz="0 0 0.09625" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.1925"/></geometry></collision>
  </link>

  <joint name="lbr_A2" type="revolute">
    <parent link="lbr_link_1"/><child link="lbr_link_2"/>
    <origin xyz="0 -0.0105 0.1925" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" velocity="1.7104226669544429" effort="200"/>
  </joint>
  <link name="lbr_link_2">
    <inertial><origin xyz="0 0.01 0.10" rpy="0 0 0"/><mass value="3.4"/>
      <inertia ixx="0.0160" ixy="0" ixz="0" iyy="0.0160" iyz="0" izz="0.0083"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><geometry><sphere radius="0.075"/></geometry><material name="kuka_orange"/></visual>
    <visual><origin xyz="0 0 0.10375" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.2075"/></geometry><material name="kuka_grey"/></visual>
    <collision><origin xyz="0 0 0.10375" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.2075"/></geometry></collision>
  </link>

  <joint name="lbr_A3" type="revolute">
    <parent link="lbr_link_2"/><child link="lbr_link_3"/>
    <origin xyz="0 0.0105 0.2075" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" velocity="1.7453292519943295" effort="200"/>
  </joint>
  <link name="lbr_link_3">
    <inertial><origin xyz="0 0.01 0.10" rpy="0 0 0"/><mass value="2.8"/>
      <inertia ixx="0.0120" ixy="0" ixz="0" iyy="0.0120" iyz="0" izz="0.0059"/></inertial>
    <visual><origin xyz="0 0 0.09625" rpy="0 0 0"/><geometry><cylinder radius="0.065" length="0.1925"/></geometry><material name="kuka_grey"/></visual>
    <collision><origin xyz="0 0 0.09625" rpy="0 0 0"/><geometry><cylinder radius="0.065" length="0.1925"/></geometry></collision>
  </link>

  <joint name="lbr_A4" type="revolute">
    <parent link="lbr_link_3"/><child link="lbr_link_4"/>
    <origin xyz="0 0.0105 0.1925" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" velocity="2.2689280275926285" effort="200"/>
  </joint>
  <link name="lbr_link_4">
    <inertial><origin xyz="0 -0.01 0.10" rpy="0 0 0"/><mass value="2.7"/>
      <inertia ixx="0.0119" ixy="0" ixz="0" iyy="0.0119" iyz="0" izz="0.0057"/></inertial>
    <visual><origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><geometry><sphere radius="0.07"/></geometry><material name="kuka_orange"/></visual>
    <visual><origin xyz="0 0 0.10375" rpy="0 0 0"/><geometry><cylinder radius="0.065" length="0.2075"/></geometry><material name="kuka_grey"/></visual>
    <collision><origin xyz="0 0 0.10375" rpy="0 0 0"/><geometry><cylinder radius="0.065" length="0.2075"/></geometry></collision>
  </link>

  <joint name="lbr_A5" type="revolute">
    <parent link="lbr_link_4"/><child link="lbr_link_5"/>
    <origin xyz="0 -0.0105 0.2075" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" velocity="2.443460952792061" effort="200"/>
  </joint>
  <link name="lbr_link_5">
    <inertial><origin xyz="0 -0.02 0.09" rpy="0 0 0"/><mass value="1.7"/>
      <inertia ixx="0.0070" ixy="0" ixz="0" iyy="0.0070" iyz="0" izz="0.0031"/></inertial>
    <visual><origin xyz="0 0 0.09625" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1925"/></geometry><material name="kuka_grey"/></visual>
    <collision><origin xyz="0 0 0.09625" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1925"/></geometry></collision>
  </link>

  <joint name="lbr_A6" type="revolute">
    <parent link="lbr_link_5"/><child link="lbr_link_6"/>
    <origin xyz="0 -0.0707 0.1925" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" velocity="3.141592653589793" effort="200"/>
  </joint>
  <link name="lbr_link_6">
    <inertial><origin xyz="0 0.06 0.0" rpy="0 0 0"/><mass value="1.8"/>
      <inertia ixx="0.0050" ixy="0" ixz="0" iyy="0.0050" iyz="0" izz="0.0032"/></inertial>
    <visual><origin xyz="0 0.0354 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.06" length="0.0707"/></geometry><material name="kuka_orange"/></visual>
    <visual><origin xyz="0 0.0707 0.0455" rpy="0 0 0"/><geometry><cylinder radius="0.055" length="0.091"/></geometry><material name="kuka_grey"/></visual>
    <collision><origin xyz="0 0.0707 0.0455" rpy="0 0 0"/><geometry><cylinder radius="0.055" length="0.091"/></geometry></collision>
  </link>

  <joint name="lbr_A7" type="revolute">
    <parent link="lbr_link_6"/><child link="lbr_link_7"/>
    <origin xyz="0 0.0707 0.091" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0543261909900763" upper="3.0543261909900763" velocity="3.141592653589793" effort="200"/>
  </joint>
  <link name="lbr_link_7">
    <inertial><origin xyz="0 0 0.015" rpy="0 0 0"/><mass value="0.3"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0003"/></inertial>
    <visual><origin xyz="0 0 0.0175" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.035"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0.0175" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.035"/></geometry></collision>
  </link>

  <joint name="lbr_joint_ee" type="fixed">
    <parent link="lbr_link_7"/><child link="lbr_link_ee"/>
    <origin xyz="0 0 0.035" rpy="0 0 0"/>
  </joint>
  <link name="lbr_link_ee"/>

  <!-- Storz Endocameleon tilt scope (the paper's), side-mounted: optical axis along -y of the flange. -->
  <joint name="lbr_link_ee_storz_tilt_endoscope_joint" type="fixed">
    <parent link="lbr_link_ee"/><child link="storz_tilt_endoscope_link_0"/>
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
  <joint name="lbr_link_ee_storz_endoscope_joint" type="fixed">
    <parent link="lbr_link_ee"/><child link="storz_endoscope_link_0"/>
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
