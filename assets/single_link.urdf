<?xml version="1.0"?>
<!--
  robolab single link: one revolute joint driven by a DC motor through a gearbox
  (handbook chapter 176, Figure 176.2), drawn plainly with primitives.

  The joint axis is vertical (z), so gravity exerts no torque on the joint and the joint
  obeys exactly the linear single-joint model of sections 176.3-176.4: the link swings in
  the horizontal plane.  The motor rotor and gearbox are drawn on the fixed base; their
  rotor inertia and friction belong to robolab's drive model (robolab.arm.Drive), not to
  this file, which carries only the rigid-body (link) dynamics.

  Link inertia about the joint axis: 0.18725 kg m^2 (arm bar 0.5 kg, tip mass 1.0 kg,
  hub 0.1 kg).  All geometry is primitive: no meshes, nothing fetched from a network.
-->
<robot name="single_link">
  <material name="base_grey"><color rgba="0.35 0.36 0.38 1"/></material>
  <material name="motor_black"><color rgba="0.12 0.12 0.14 1"/></material>
  <material name="gearbox_steel"><color rgba="0.62 0.64 0.68 1"/></material>
  <material name="link_orange"><color rgba="0.95 0.55 0.12 1"/></material>
  <material name="tip_red"><color rgba="0.80 0.15 0.15 1"/></material>
  <material name="hub_blue"><color rgba="0.20 0.40 0.80 1"/></material>

  <link name="base_link">
    <visual name="base_plate">
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><box size="0.2 0.2 0.02"/></geometry>
      <material name="base_grey"/>
    </visual>
    <visual name="motor">
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.1"/></geometry>
      <material name="motor_black"/>
    </visual>
    <visual name="gearbox">
      <origin xyz="0 0 0.145" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.05"/></geometry>
      <material name="gearbox_steel"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><box size="0.2 0.2 0.02"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0.0433871" rpy="0 0 0"/>
      <mass value="3.1"/>
      <inertia ixx="0.0154894" ixy="0" ixz="0" iyy="0.0154894" iyz="0" izz="0.0140033"/>
    </inertial>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.17" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="20" velocity="3"/>
  </joint>

  <link name="link1">
    <visual name="hub">
      <origin xyz="0 0 0.015" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.03"/></geometry>
      <material name="hub_blue"/>
    </visual>
    <visual name="arm">
      <origin xyz="0.2 0 0.02" rpy="0 0 0"/>
      <geometry><box size="0.4 0.04 0.02"/></geometry>
      <material name="link_orange"/>
    </visual>
    <visual name="tip_mass">
      <origin xyz="0.4 0 0.02" rpy="0 0 0"/>
      <geometry><sphere radius="0.035"/></geometry>
      <material name="tip_red"/>
    </visual>
    <collision>
      <origin xyz="0.2 0 0.02" rpy="0 0 0"/>
      <geometry><box size="0.4 0.04 0.02"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0.3125 0 0.0196875" rpy="0 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="0.000598802" ixy="0" ixz="-0.00015625" iyy="0.0309488" iyz="0" izz="0.0310046"/>
    </inertial>
  </link>

  <joint name="tip_joint" type="fixed">
    <parent link="link1"/>
    <child link="tip"/>
    <origin xyz="0.4 0 0.02" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
