<?xml version="1.0"?>
<!-- UR5e from Universal Robots' published DH parameters, link masses, centres of mass, inertias and joint ratings (ur_description's physical_parameters and joint_limits of the ur5e); drawn as rods between its joints -->
<robot name="ur5e">
  <link name="base_link"/>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/><child link="shoulder_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.141592653589793"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="shoulder_link">
    <inertial><origin xyz="0.0 -0.0019300000000000016 0.13689" rpy="0.0 0.0 0.0"/><mass value="3.761"/>
      <inertia ixx="0.0070021" ixy="1.053e-05" ixz="7.299999999999994e-07" iyy="0.00657286" iyz="-0.00049994" izz="0.00648091"/></inertial>
    <visual><origin xyz="0.0 0.0 0.08125" rpy="0.0 0.0 0.0"/><geometry><cylinder length="0.1625" radius="0.06"/></geometry></visual>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin xyz="0.0 0.0 0.1625" rpy="1.5707963267948966 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.141592653589793"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="upper_arm_link">
    <inertial><origin xyz="-0.2125 0.0 0.11336" rpy="0.0 0.0 0.0"/><mass value="8.058"/>
      <inertia ixx="0.01505885" ixy="-5.4e-05" ixz="5.63e-06" iyy="0.33388086" iyz="-1.81e-06" izz="0.33247207"/></inertial>
    <visual><origin xyz="-0.2125 0.0 0.0" rpy="0.0 -1.5707963267948966 0.0"/><geometry><cylinder length="0.425" radius="0.05"/></geometry></visual>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="-0.425 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.141592653589793"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="forearm_link">
    <inertial><origin xyz="-0.2422 0.0 0.0265" rpy="0.0 0.0 0.0"/><mass value="2.846"/>
      <inertia ixx="0.00399632" ixy="-1.365e-05" ixz="0.00137272" iyy="0.07879254" iyz="-6.6e-06" izz="0.0784851"/></inertial>
    <visual><origin xyz="-0.1961 0.0 0.0" rpy="0.0 -1.5707963267948966 0.0"/><geometry><cylinder length="0.3922" radius="0.04"/></geometry></visual>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/><child link="wrist_1_link"/>
    <origin xyz="-0.3922 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.141592653589793"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="wrist_1_link">
    <inertial><origin xyz="0.0 -0.01634 0.1315" rpy="0.0 0.0 0.0"/><mass value="1.37"/>
      <inertia ixx="0.00165491" ixy="4.38e-06" ixz="-2.8200000000000005e-06" iyy="0.00126279" iyz="-0.00010157" izz="0.00135962"/></inertial>
    <visual><origin xyz="0.0 0.0 0.06665" rpy="0.0 0.0 0.0"/><geometry><cylinder length="0.1333" radius="0.035"/></geometry></visual>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin xyz="0.0 0.0 0.1333" rpy="1.5707963267948966 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.141592653589793"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="wrist_2_link">
    <inertial><origin xyz="0.0 0.01634 0.0979" rpy="0.0 0.0 0.0"/><mass value="1.3"/>
      <inertia ixx="0.00135617" ixy="4.44e-06" ixz="2.7400000000000004e-06" iyy="0.00096614" iyz="5.047999999999998e-05" izz="0.00127827"/></inertial>
    <visual><origin xyz="0.0 0.0 0.04985" rpy="0.0 0.0 0.0"/><geometry><cylinder length="0.0997" radius="0.035"/></geometry></visual>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin xyz="0.0 0.0 0.0997" rpy="-1.5707963267948966 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.141592653589793"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="wrist_3_link">
    <inertial><origin xyz="0.0 0.0 0.098441" rpy="0.0 0.0 0.0"/><mass value="0.365"/>
      <inertia ixx="0.00018694" ixy="6e-08" ixz="-1.7e-07" iyy="0.00018908" iyz="-9.2e-07" izz="0.00025756"/></inertial>
    <visual><origin xyz="0.0 0.0 0.0498" rpy="0.0 0.0 0.0"/><geometry><cylinder length="0.0996" radius="0.03"/></geometry></visual>
  </link>
  <joint name="tool0_joint" type="fixed">
    <parent link="wrist_3_link"/><child link="tool0"/>
    <origin xyz="0.0 0.0 0.0996" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="tool0"/>
</robot>
