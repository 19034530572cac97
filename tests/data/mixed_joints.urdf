<?xml version="1.0"?>
<!--
  A fixed-base tree made to exercise every joint type emtraj.model.dynamics supports, as Pinocchio 4.1 parses
  them (the Pinocchio joint model each joint becomes is noted on it):

  base_link
  └─ rail (prismatic, x: PX) ─ carriage
     └─ turntable (continuous, z: RUBZ) ─ turret
        └─ turret_to_mount (fixed: merged into the turret body) ─ mount        <- mount has two children
           ├─ shoulder (revolute, 0.3 -0.5 0.81: RevoluteUnaligned) ─ upper_arm <- two children
           │  ├─ telescope (prismatic, 1 1 0 not normalized: PrismaticUnaligned) ─ forearm
           │  │  └─ wrist (revolute, 0 -1 0: RevoluteUnaligned) ─ hand
           │  │     └─ hand_to_tool (fixed, merged) ─ tool
           │  └─ finger (revolute, y: RY) ─ finger_link
           └─ spinner (continuous, 0.2 0.4 -0.9: RevoluteUnboundedUnaligned) ─ rotor
              └─ lift (prismatic, z: PZ) ─ slider
                 └─ roll (revolute, x: RX) ─ paddle

  Inertias have off-diagonal terms, are positive definite and satisfy the triangle inequality on their
  principal moments; the inertial frames are offset and rotated.
-->
<robot name="mixed_joints">
  <link name="base_link"/>

  <link name="carriage">
    <inertial>
      <origin xyz="0.01 -0.02 0.03" rpy="0.1 0.2 -0.1"/>
      <mass value="3.5"/>
      <inertia ixx="0.05" ixy="0.004" ixz="-0.003" iyy="0.04" iyz="0.002" izz="0.03"/>
    </inertial>
  </link>
  <joint name="rail" type="prismatic">
    <parent link="base_link"/>
    <child link="carriage"/>
    <origin xyz="0.05 -0.02 0.10" rpy="0.1 -0.2 0.3"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.3" upper="0.4" effort="200" velocity="0.5"/>
    <dynamics damping="2.0" friction="1.5"/>
  </joint>

  <link name="turret">
    <inertial>
      <origin xyz="0.02 0.01 0.06" rpy="-0.3 0.1 0.7"/>
      <mass value="2.0"/>
      <inertia ixx="0.012" ixy="-0.002" ixz="0.001" iyy="0.010" iyz="-0.0015" izz="0.006"/>
    </inertial>
  </link>
  <joint name="turntable" type="continuous">
    <parent link="carriage"/>
    <child link="turret"/>
    <origin xyz="0 0 0.08" rpy="0 0 0.4"/>
    <axis xyz="0 0 1"/>
    <limit effort="40" velocity="3.0"/>
    <dynamics damping="0.1" friction="0.2"/>
  </joint>

  <link name="mount">
    <inertial>
      <origin xyz="0.0 0.03 -0.01" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.004" ixy="0.0005" ixz="-0.0004" iyy="0.003" iyz="0.0003" izz="0.0025"/>
    </inertial>
  </link>
  <joint name="turret_to_mount" type="fixed">
    <parent link="turret"/>
    <child link="mount"/>
    <origin xyz="0.02 0.01 0.15" rpy="1.5707963267948966 0 0"/>
  </joint>

  <link name="upper_arm">
    <inertial>
      <origin xyz="0.15 0.0 0.01" rpy="0 0.3 0"/>
      <mass value="1.6"/>
      <inertia ixx="0.020" ixy="0.003" ixz="0.002" iyy="0.015" iyz="-0.001" izz="0.011"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="mount"/>
    <child link="upper_arm"/>
    <origin xyz="0.1 0 0.05" rpy="0.2 0.1 -0.3"/>
    <axis xyz="0.3 -0.5 0.81"/>
    <limit lower="-2.0" upper="2.1" effort="60" velocity="2.0"/>
    <dynamics damping="0.5" friction="0.8"/>
  </joint>

  <link name="forearm">
    <inertial>
      <origin xyz="0.08 0.01 -0.02" rpy="0.2 0 0.1"/>
      <mass value="0.9"/>
      <inertia ixx="0.008" ixy="-0.001" ixz="0.0006" iyy="0.009" iyz="0.0007" izz="0.004"/>
    </inertial>
  </link>
  <joint name="telescope" type="prismatic">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.3 0 0" rpy="0 0.5 0"/>
    <axis xyz="1 1 0"/>
    <limit lower="0.0" upper="0.2" effort="100" velocity="0.3"/>
    <dynamics damping="5.0"/>
  </joint>

  <link name="hand">
    <inertial>
      <origin xyz="0 0.02 0.03" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.004" ixy="0.0005" ixz="-0.0004" iyy="0.003" iyz="0.0003" izz="0.0025"/>
    </inertial>
  </link>
  <joint name="wrist" type="revolute">
    <parent link="forearm"/>
    <child link="hand"/>
    <origin xyz="0.12 0.0 0.01" rpy="1.5707963267948966 0 1.5707963267948966"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5" upper="1.5" effort="10" velocity="4.0"/>
  </joint>

  <link name="tool">
    <inertial>
      <origin xyz="0.01 0 0.02" rpy="0.5 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.008" ixy="-0.001" ixz="0.0006" iyy="0.009" iyz="0.0007" izz="0.004"/>
    </inertial>
  </link>
  <joint name="hand_to_tool" type="fixed">
    <parent link="hand"/>
    <child link="tool"/>
    <origin xyz="0 0 0.07" rpy="0 -0.6 0.2"/>
  </joint>

  <link name="finger_link">
    <inertial>
      <origin xyz="0.03 0 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.004" ixy="0.0005" ixz="-0.0004" iyy="0.003" iyz="0.0003" izz="0.0025"/>
    </inertial>
  </link>
  <joint name="finger" type="revolute">
    <parent link="upper_arm"/>
    <child link="finger_link"/>
    <origin xyz="0.1 0.05 0.0" rpy="0 0 -0.8"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="1.2" effort="5" velocity="3.0"/>
    <dynamics damping="0.01" friction="0.05"/>
  </joint>

  <link name="rotor">
    <inertial>
      <origin xyz="0.0 0.0 0.04" rpy="0.4 -0.2 0.9"/>
      <mass value="1.1"/>
      <inertia ixx="0.012" ixy="-0.002" ixz="0.001" iyy="0.010" iyz="-0.0015" izz="0.006"/>
    </inertial>
  </link>
  <joint name="spinner" type="continuous">
    <parent link="mount"/>
    <child link="rotor"/>
    <origin xyz="-0.1 0.05 0" rpy="0 -0.4 1.0"/>
    <axis xyz="0.2 0.4 -0.9"/>
    <limit effort="20" velocity="6.0"/>
  </joint>

  <link name="slider">
    <inertial>
      <origin xyz="0.01 0.01 0.05" rpy="0 0 0"/>
      <mass value="0.7"/>
      <inertia ixx="0.020" ixy="0.003" ixz="0.002" iyy="0.015" iyz="-0.001" izz="0.011"/>
    </inertial>
  </link>
  <joint name="lift" type="prismatic">
    <parent link="rotor"/>
    <child link="slider"/>
    <origin xyz="0.05 0 0.1" rpy="0.3 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.1" upper="0.15" effort="80" velocity="0.4"/>
    <dynamics damping="3.0" friction="2.0"/>
  </joint>

  <link name="paddle">
    <inertial>
      <origin xyz="0.0 0.06 0.0" rpy="0 0.2 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.008" ixy="-0.001" ixz="0.0006" iyy="0.009" iyz="0.0007" izz="0.004"/>
    </inertial>
  </link>
  <joint name="roll" type="revolute">
    <parent link="slider"/>
    <child link="paddle"/>
    <origin xyz="0 0 0.09" rpy="-0.2 0.1 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.0" upper="3.0" effort="8" velocity="5.0"/>
  </joint>
</robot>
