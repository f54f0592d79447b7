<?xml version="1.0"?>
<!-- ffm free-floating 6-DOF arm. The one robot description: the simulator, the reference dynamics,
     the reachability analysis and any standard URDF tool read this file. See sim_ode/robot/README.md.
     Table 4 (Al Ali and Zhu 2024) masses and inertias; the small moment is about each link's long axis,
     which is the link frame's z axis (the arm points straight up, along inertial z, at zero joint angles).
     Joint layout z-y-x-y-y-y (yaw, pitch, roll, pitch, pitch, pitch), chosen by the reachability analysis.
     Collision <cylinder> elements are read by the simulator as capsules (segment plus radius) along link z. -->
<robot name="ffm_arm">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1700"/>
      <inertia ixx="1434" ixy="0" ixz="0" iyy="1434" iyz="0" izz="1735"/>
    </inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.75 0.75 0.75"/></geometry></collision>
  </link>
  <joint name="joint1" type="continuous">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0.375" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="6" velocity="10"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.125" rpy="0 0 0"/>
      <mass value="5"/>
      <inertia ixx="0.0292" ixy="0" ixz="0" iyy="0.0292" iyz="0" izz="0.0063"/>
    </inertial>
    <collision><origin xyz="0 0 0.125" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.25"/></geometry></collision>
  </link>
  <joint name="joint2" type="continuous">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="6" velocity="10"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="5"/>
      <inertia ixx="0.0292" ixy="0" ixz="0" iyy="0.0292" iyz="0" izz="0.0063"/>
    </inertial>
    <collision><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.2"/></geometry></collision>
  </link>
  <joint name="joint3" type="continuous">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="6" velocity="10"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0 0 0.375" rpy="0 0 0"/>
      <mass value="50"/>
      <inertia ixx="26.1" ixy="0" ixz="0" iyy="26.1" iyz="0" izz="0.0625"/>
    </inertial>
    <collision><origin xyz="0 0 0.375" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.75"/></geometry></collision>
  </link>
  <joint name="joint4" type="continuous">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0 0 0.75" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="3" velocity="10"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="10"/>
      <inertia ixx="0.215" ixy="0" ixz="0" iyy="0.215" iyz="0" izz="0.0125"/>
    </inertial>
    <collision><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.2"/></geometry></collision>
  </link>
  <joint name="joint5" type="continuous">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="3" velocity="10"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0 0 0.375" rpy="0 0 0"/>
      <mass value="50"/>
      <inertia ixx="26.1" ixy="0" ixz="0" iyy="26.1" iyz="0" izz="0.0625"/>
    </inertial>
    <collision><origin xyz="0 0 0.375" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.75"/></geometry></collision>
  </link>
  <joint name="joint6" type="continuous">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0 0 0.75" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="3" velocity="10"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="5"/>
      <inertia ixx="0.0292" ixy="0" ixz="0" iyy="0.0292" iyz="0" izz="0.0063"/>
    </inertial>
    <collision><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.2"/></geometry></collision>
  </link>
  <!-- tool centre point: 0.15 m along link 6, so the EE starts at (0, 0, 2.675) as in the paper -->
  <joint name="tcp_joint" type="fixed">
    <parent link="link6"/><child link="tcp"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/>
  </joint>
  <link name="tcp"/>
</robot>
