<?xml version="1.0"?>
<robot name="gadget" version="1.0" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>
  <gazebo reference="arm"><material>Gazebo/Grey</material></gazebo>
  <link name="world"/>
  <link name="arm" colour="grey">
    <visual><geometry><box size="0.1 0.1 0.5"/></geometry></visual>
    <collision><geometry><box size="0.1 0.1 0.5"/></geometry></collision>
    <inertial>
      <origin xyz="0 0 0.25"/>
      <mass value="1.5"/>
      <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.002"/>
    </inertial>
    <sensor name="imu"/>
  </link>
  <link name="wheel">
    <inertial>
      <mass value="0.2"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0002"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute" damping_hint="yes">
    <parent link="world"/>
    <child link="arm"/>
    <origin xyz="0 0 0.1"/>
    <axis xyz="0 1 0"><note>tilted</note></axis>
    <limit lower="-1.5" upper="1.5" effort="20" velocity="3"/>
    <dynamics damping="0.05" friction="0.2" stiction="0.3"/>
    <safety_controller soft_lower_limit="-1.4" soft_upper_limit="1.4" k_position="10" k_velocity="1"/>
    <calibration rising="0.1"/>
  </joint>
  <joint name="spin" type="continuous">
    <parent link="arm"/>
    <child link="wheel"/>
    <origin xyz="0 0 0.5"/>
    <axis xyz="0 0 2"/>
    <limit lower="-10" upper="10" effort="1" velocity="50"/>
  </joint>
  <transmission name="shoulder_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="shoulder"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
  </transmission>
  <plugin name="controller"/>
</robot>
