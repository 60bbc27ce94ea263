<?xml version="1.0"?>
<!--
  The 2-link arm of the FTBCESO paper (IEEE Access 9, 2021), Table 1 / Appendix A.

  * Point masses at the distal end of each link: m1 = 1.5 kg at 0.5 m from joint 1,
    m2 = 1.0 kg at 0.4 m from joint 2 (zero rotational inertia).
  * The arm moves in the world x-z plane (vertical), with gravity (0, 0, -9.81).
    Joint axes are -y, so a positive angle turns +x towards +z: q1 is measured from
    the horizontal, and Pinocchio's G(q) equals Appendix A's
    G = [(m1+m2) L1 g c1 + m2 g L2 c12, m2 g L2 c12] exactly.
  * The paper's planar end-effector coordinates (x, y) are world (x, z).
  * Effort limit 100 N·m per joint (u_m in Table 1).
-->
<robot name="two_link_point_mass">
  <link name="base_link"/>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="100" velocity="10"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="100" velocity="10"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>

  <joint name="ee_joint" type="fixed">
    <parent link="link2"/>
    <child link="end_effector"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
  </joint>

  <link name="end_effector"/>
</robot>
