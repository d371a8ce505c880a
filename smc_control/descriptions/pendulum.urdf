<?xml version="1.0"?>
<!-- reduced inverted pendulum of thesis 4.1-4.2 (display only: the cart it eliminates is fixed here) -->
<robot name="pendulum">
  <link name="base_link"/>
  <joint name="pole" type="revolute">
    <parent link="base_link"/><child link="pole_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 -1.0 0.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1000.0" velocity="100.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="pole_link">
    <inertial><origin xyz="0.0 0.0 0.5" rpy="0.0 0.0 0.0"/><mass value="0.1"/>
      <inertia ixx="0.004166666666666667" ixy="0.0" ixz="0.0" iyy="0.008333333333333333" iyz="0.0" izz="0.004166666666666667"/></inertial>
    <visual><origin xyz="0.0 0.0 0.5" rpy="0.0 0.0 0.0"/><geometry><cylinder length="1.0" radius="0.01"/></geometry></visual>
  </link>
</robot>
