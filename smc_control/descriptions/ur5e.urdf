<?xml version="1.0"?>
<!-- UR5e from Universal Robots' published DH parameters, link masses and centres of mass; rotational inertia of solid cylinders (dynamics only) -->
<robot name="ur5e">
  <link name="base_link"/>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/><child link="shoulder_link"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1000.0" velocity="100.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="shoulder_link">
    <inertial><origin xyz="0.0 -0.0019300000000000016 0.13689" rpy="0.0 0.0 0.0"/><mass value="3.761"/>
      <inertia ixx="0.010436775" ixy="0.0" ixz="0.0" iyy="0.0067698" iyz="0.0" izz="0.010436775"/></inertial>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin xyz="0.0 0.0 0.1625" rpy="1.5707963267948966 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1000.0" velocity="100.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="upper_arm_link">
    <inertial><origin xyz="-0.2125 0.0 0.11336" rpy="0.0 0.0 0.0"/><mass value="8.058"/>
      <inertia ixx="0.014504399999999999" ixy="0.0" ixz="0.0" iyy="0.12854188749999998" iyz="0.0" izz="0.12854188749999998"/></inertial>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="-0.425 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1000.0" velocity="100.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="forearm_link">
    <inertial><origin xyz="-0.2422 0.0 0.0265" rpy="0.0 0.0 0.0"/><mass value="2.846"/>
      <inertia ixx="0.0051228" ixy="0.0" ixz="0.0" iyy="0.03904257588666667" iyz="0.0" izz="0.03904257588666667"/></inertial>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/><child link="wrist_1_link"/>
    <origin xyz="-0.3922 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1000.0" velocity="100.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="wrist_1_link">
    <inertial><origin xyz="0.0 -0.01634 0.1315" rpy="0.0 0.0 0.0"/><mass value="1.37"/>
      <inertia ixx="0.0028770000000000007" ixy="0.0" ixz="0.0" iyy="0.0024660000000000003" iyz="0.0" izz="0.0028770000000000007"/></inertial>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin xyz="0.0 0.0 0.1333" rpy="1.5707963267948966 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1000.0" velocity="100.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="wrist_2_link">
    <inertial><origin xyz="0.0 0.01634 0.0979" rpy="0.0 0.0 0.0"/><mass value="1.3"/>
      <inertia ixx="0.0027300000000000002" ixy="0.0" ixz="0.0" iyy="0.00234" iyz="0.0" izz="0.0027300000000000002"/></inertial>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin xyz="0.0 0.0 0.0997" rpy="-1.5707963267948966 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1000.0" velocity="100.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="wrist_3_link">
    <inertial><origin xyz="0.0 0.0 0.098441" rpy="0.0 0.0 0.0"/><mass value="0.365"/>
      <inertia ixx="0.00016452375" ixy="0.0" ixz="0.0" iyy="0.00016452375" iyz="0.0" izz="0.000256640625"/></inertial>
  </link>
  <joint name="tool0_joint" type="fixed">
    <parent link="wrist_3_link"/><child link="tool0"/>
    <origin xyz="0.0 0.0 0.0996" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="tool0"/>
</robot>
