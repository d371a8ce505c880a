<?xml version="1.0"?>
<!-- point-mass arm of thesis 3.55: m1=1.0, m2=1.0, l1=1.0, l2=1.0 -->
<robot name="thesis_arm">
  <link name="base_link"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1000.0" velocity="100.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="1.0 0.0 0.0" rpy="0.0 0.0 0.0"/><mass value="1.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/></inertial>
    <visual><origin xyz="0.5 0.0 0.0" rpy="0.0 1.5707963267948966 0.0"/><geometry><cylinder length="1.0" radius="0.02"/></geometry></visual>
    <visual><origin xyz="1.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><sphere radius="0.05"/></geometry></visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="1.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1000.0" velocity="100.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="1.0 0.0 0.0" rpy="0.0 0.0 0.0"/><mass value="1.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/></inertial>
    <visual><origin xyz="0.5 0.0 0.0" rpy="0.0 1.5707963267948966 0.0"/><geometry><cylinder length="1.0" radius="0.02"/></geometry></visual>
    <visual><origin xyz="1.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><sphere radius="0.05"/></geometry></visual>
  </link>
</robot>
