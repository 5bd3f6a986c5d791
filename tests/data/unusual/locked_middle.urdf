<?xml version="1.0"?>
<robot name="locked_middle">
  <link name="base"/>
  <link name="upper">
    <inertial>
      <origin xyz="0 0 0.2" rpy="0 0 0.4"/>
      <mass value="2"/>
      <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="fore">
    <inertial>
      <origin xyz="0.05 0 0.15" rpy="0.2 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.012" ixy="0.001" ixz="0" iyy="0.01" iyz="0" izz="0.004"/>
    </inertial>
  </link>
  <link name="fore_plate">
    <inertial>
      <mass value="0.3"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0008"/>
    </inertial>
  </link>
  <link name="hand">
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="0.6"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <origin xyz="0 0 0.3"/>
    <parent link="base"/>
    <child link="upper"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2"/>
  </joint>
  <joint name="elbow" type="revolute">
    <origin xyz="0 0 0.4" rpy="0 0 0.3"/>
    <parent link="upper"/>
    <child link="fore"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5"/>
    <dynamics damping="0.2"/>
  </joint>
  <joint name="plate" type="fixed">
    <origin xyz="0 0.02 0.3" rpy="0.1 0 0"/>
    <parent link="fore"/>
    <child link="fore_plate"/>
  </joint>
  <joint name="wrist" type="revolute">
    <origin xyz="0 0 0.35"/>
    <parent link="fore_plate"/>
    <child link="hand"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2" upper="2"/>
  </joint>
</robot>
