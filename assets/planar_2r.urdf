<?xml version="1.0"?>
<!--
  robolab planar 2R arm: two revolute joints with parallel axes, moving in the vertical
  x-z plane under gravity (handbook chapter 176, sections 176.5-176.6).

  Both axes point along -y, so a positive joint angle lifts the link: at q = (0, 0) the
  arm is stretched out horizontally along +x (reach 0.9 m), the classic singular
  configuration (q2 = 0 or pi: the Jacobian loses rank).  Link 1: 0.5 m, 3.1 kg including
  the elbow motor; link 2: 0.4 m, 1.9 kg including the tip mass.  Link 2 runs 5 cm in front
  of link 1 so the arm can fold without passing through itself.  Primitives only.
-->
<robot name="planar_2r">
  <material name="base_grey"><color rgba="0.35 0.36 0.38 1"/></material>
  <material name="motor_black"><color rgba="0.12 0.12 0.14 1"/></material>
  <material name="link1_blue"><color rgba="0.20 0.45 0.85 1"/></material>
  <material name="link2_orange"><color rgba="0.95 0.55 0.12 1"/></material>
  <material name="tip_red"><color rgba="0.80 0.15 0.15 1"/></material>

  <link name="base_link">
    <visual name="base_plate">
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><box size="0.3 0.3 0.04"/></geometry>
      <material name="base_grey"/>
    </visual>
    <visual name="tower">
      <origin xyz="0 0 0.32" rpy="0 0 0"/>
      <geometry><box size="0.08 0.08 0.56"/></geometry>
      <material name="base_grey"/>
    </visual>
    <visual name="shoulder_motor">
      <origin xyz="0 0 0.6" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.045" length="0.08"/></geometry>
      <material name="motor_black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.32" rpy="0 0 0"/>
      <geometry><box size="0.08 0.08 0.56"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0.175" rpy="0 0 0"/>
      <mass value="8.8"/>
      <inertia ixx="0.446698" ixy="0" ixz="0" iyy="0.446677" iyz="0" izz="0.0790317"/>
    </inertial>
  </link>

  <joint name="shoulder" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0.07 0.6" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="60" velocity="3"/>
  </joint>

  <link name="link1">
    <visual name="shoulder_hub">
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.04" length="0.03"/></geometry>
      <material name="motor_black"/>
    </visual>
    <visual name="bar">
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <geometry><box size="0.5 0.04 0.03"/></geometry>
      <material name="link1_blue"/>
    </visual>
    <visual name="elbow_motor">
      <origin xyz="0.5 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.035" length="0.07"/></geometry>
      <material name="motor_black"/>
    </visual>
    <collision>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <geometry><box size="0.5 0.04 0.03"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0.290323 0 0" rpy="0 0 0"/>
      <mass value="3.1"/>
      <inertia ixx="0.00113083" ixy="0" ixz="0" iyy="0.106256" iyz="0" izz="0.106357"/>
    </inertial>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0.05 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.8" upper="2.8" effort="25" velocity="3"/>
  </joint>

  <link name="link2">
    <visual name="elbow_hub">
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.03" length="0.03"/></geometry>
      <material name="motor_black"/>
    </visual>
    <visual name="bar">
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <geometry><box size="0.4 0.04 0.03"/></geometry>
      <material name="link2_orange"/>
    </visual>
    <visual name="tip_mass">
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="tip_red"/>
    </visual>
    <collision>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <geometry><box size="0.4 0.04 0.03"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0.231579 0 0" rpy="0 0 0"/>
      <mass value="1.9"/>
      <inertia ixx="0.00063" ixy="0" ixz="0" iyy="0.0426053" iyz="0" izz="0.0426453"/>
    </inertial>
  </link>

  <joint name="ee_joint" type="fixed">
    <parent link="link2"/>
    <child link="ee"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
  </joint>
  <link name="ee"/>
</robot>
