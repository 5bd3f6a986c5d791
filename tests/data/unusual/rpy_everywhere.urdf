<?xml version="1.0"?>
<robot name="rpy">
  <link name="base"/>
  <link name="l1">
    <inertial>
      <origin xyz="0.1 0.2 0.3" rpy="0.3 -0.2 0.5"/>
      <mass value="2"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.04"/>
    </inertial>
  </link>
  <link name="l1_cover">
    <inertial>
      <origin xyz="0 0.05 0" rpy="1.0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.001" ixy="0.0002" ixz="0" iyy="0.002" iyz="0" izz="0.0025"/>
    </inertial>
  </link>
  <link name="l2">
    <inertial>
      <origin xyz="0 0 0.2" rpy="0 1.2 0"/>
      <mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.005"/>
    </inertial>
  </link>
  <joint name="j1" type="revolute">
    <origin xyz="0 0 0.4" rpy="0.1 0.2 0.3"/>
    <parent link="base"/>
    <child link="l1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3"/>
  </joint>
  <joint name="cover" type="fixed">
    <origin xyz="0.1 0 0" rpy="0 0 1.5707963267948966"/>
    <parent link="l1"/>
    <child link="l1_cover"/>
  </joint>
  <joint name="j2" type="revolute">
    <origin xyz="0.3 0 0.1" rpy="-1.5707963267948966 0 0.7"/>
    <parent link="l1"/>
    <child link="l2"/>
    <axis xyz="1 1 0"/>
    <limit lower="-2" upper="2"/>
  </joint>
</robot>
