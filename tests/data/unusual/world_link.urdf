<?xml version="1.0"?>
<!-- Comments, a processing instruction and odd whitespace are fine. -->
<?some-tool keep?>
<robot name="w">
  <link name="link"><inertial><mass value="1"/><origin xyz=" 0.1   0 0 "/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j" type="revolute">
    <parent link="base_link"/>
    <child link="link"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1"/>
  </joint>
  <link name="base_link"><inertial><mass value="20"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="world_joint" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <origin xyz="0 0 1"/>
  </joint>
  <link name="world"/>
</robot>
