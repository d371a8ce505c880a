<?xml version="1.0"?>
<!-- cart-pole of thesis 4.10-4.11: M=1.0, m=0.1, l=0.5, I=0.008333333333333333, b=0.1 -->
<robot name="cartpole">
  <link name="base_link"/>
  <joint name="cart" type="prismatic">
    <parent link="base_link"/><child link="cart_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit lower="-10.0" upper="10.0" effort="1000.0" velocity="100.0"/>
    <dynamics damping="0.1" friction="0.0"/>
  </joint>
  <link name="cart_link">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><mass value="1.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/></inertial>
    <visual><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><box size="0.3 0.15 0.1"/></geometry></visual>
  </link>
  <joint name="pole" type="revolute">
    <parent link="cart_link"/><child link="pole_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1000.0" velocity="100.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="pole_link">
    <inertial><origin xyz="0.0 0.0 0.5" rpy="0.0 0.0 0.0"/><mass value="0.1"/>
      <inertia ixx="0.008333333333333333" ixy="0.0" ixz="0.0" iyy="0.008333333333333333" iyz="0.0" izz="0.0"/></inertial>
    <visual><origin xyz="0.0 0.0 0.5" rpy="0.0 0.0 0.0"/><geometry><cylinder length="1.0" radius="0.01"/></geometry></visual>
  </link>
</robot>
