<?xml version="1.0"?>
<robot name="mimic">
  <link name="base"/>
  <link name="palm">
    <inertial>
      <mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <link name="finger_a">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>
  <link name="finger_b">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>
  <link name="finger_c">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>
  <link name="finger_d">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>
  <joint name="wrist" type="revolute">
    <parent link="base"/>
    <child link="palm"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3"/>
  </joint>
  <joint name="gripper_a" type="prismatic">
    <origin xyz="0 0 0.1"/>
    <parent link="palm"/>
    <child link="finger_a"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04"/>
  </joint>
  <joint name="gripper_b" type="prismatic">
    <origin xyz="0 0 0.1"/>
    <parent link="palm"/>
    <child link="finger_b"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04"/>
    <mimic joint="gripper_a" multiplier="2" offset="0.01"/>
  </joint>
  <joint name="gripper_c" type="prismatic">
    <origin xyz="0 0 0.12"/>
    <parent link="palm"/>
    <child link="finger_c"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.04"/>
    <mimic joint="gripper_b" multiplier="0.5" offset="-0.002"/>
  </joint>
  <joint name="twin" type="prismatic">
    <origin xyz="0 0 0.12"/>
    <parent link="palm"/>
    <child link="finger_d"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.04"/>
    <mimic joint="gripper_a"/>
  </joint>
</robot>
