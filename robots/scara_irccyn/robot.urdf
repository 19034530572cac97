<?xml version="1.0"?>
<!--
  The direct-drive two-axis SCARA of IRCCyN (Nantes), as identified by Pressé (1994) and used by
  Chettibi & Lemoine (2007), eqs. (16)-(17) and Table 1.

  Both joint axes are vertical, so gravity does no work. The paper gives the identified inertia
  matrix of eq. (16):
      M11 = 3.78 + 0.272 cos q2 + 0.022 sin q2      [kg m^2]
      M12 = 0.08 + 0.136 cos q2 + 0.011 sin q2
      M22 = 0.08
  A 2R planar arm with link-1 length l1, link-2 mass m2 and centre of mass (x2, y2), and ZZ_j the
  inertia of link j about its own joint axis, has
      M11 = ZZ1 + ZZ2 + m2 l1^2 + 2 l1 m2 (x2 cos q2 - y2 sin q2)
      M12 = ZZ2 + l1 m2 (x2 cos q2 - y2 sin q2)
      M22 = ZZ2
  so the identified model fixes ZZ2 = 0.08, l1 m2 x2 = 0.136, l1 m2 y2 = -0.011 and
  ZZ1 + m2 l1^2 = 3.70. The paper does not give l1 or the masses; we chose l1 = 0.5 m, m2 = 2 kg,
  m1 = 12 kg (link 1 carries the elbow motor), which gives
      link 2: centre of mass (0.136, -0.011, 0) m, Izz about it 0.08 - 2 (0.136^2 + 0.011^2)
              = 0.042766 kg m^2
      link 1: centre of mass (0.40, 0, 0) m, Izz about it 3.70 - 0.5 - 12 * 0.40^2 = 1.28 kg m^2
  The rotor inertias of the two direct-drive motors are inside the identified ZZ1 and ZZ2, so the
  motor table gives rotor_inertia = 0 (M12 and M22 share the constant 0.08: motor 2 adds nothing
  to M22 alone). Ixx, Iyy are chosen so each inertia tensor satisfies the triangle inequalities;
  they do not enter the dynamics of vertical-axis joints. The 0.4 m tool link only places the
  end-effector frame for pictures.

  Friction (eq. 16) is given here as <dynamics> and again in motors.toml; limits are Table 1's
  (velocity = the motor-speed bound, direct drive; effort = K * I_bar).
-->
<robot name="scara_irccyn">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.2"/>
      <mass value="30.0"/>
      <inertia ixx="0.5" iyy="0.5" izz="0.3" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <link name="link1">
    <inertial>
      <origin xyz="0.40 0 0"/>
      <mass value="12.0"/>
      <inertia ixx="0.08" iyy="1.25" izz="1.28" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <link name="link2">
    <inertial>
      <origin xyz="0.136 -0.011 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.004" iyy="0.040" izz="0.042766" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <link name="tool"/>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.4" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="7.0" effort="17.13248"/>
    <dynamics damping="0.07" friction="0.62"/>
  </joint>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="21.0" effort="6.9462"/>
    <dynamics damping="0.013" friction="0.17"/>
  </joint>

  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
  </joint>

  <transmission name="joint1_drive">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor1"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="joint2_drive">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint2"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor2"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
</robot>
