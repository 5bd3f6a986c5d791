<?xml version="1.0"?>
<robot name="continuous">
  <link name="frame"/>
  <link name="fork">
    <inertial>
      <mass value="0.3"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <link name="tyre">
    <inertial>
      <mass value="0.8"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/>
    </inertial>
  </link>
  <joint name="steer" type="revolute">
    <parent link="frame"/>
    <child link="fork"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6"/>
  </joint>
  <joint name="wheel" type="continuous">
    <origin xyz="0 0 -0.2"/>
    <parent link="fork"/>
    <child link="tyre"/>
  </joint>
</robot>
