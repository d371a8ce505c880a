<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>smc_control</name>
  <version>0.1.0</version>
  <description>Sliding mode, RBF neural adaptive, backstepping and computed torque control of a two-link arm, an inverted pendulum and a cart-pole: plant simulators, controller and reference nodes, MCAP recording and offline analysis.</description>
  <maintainer email="maintainers@users.noreply.smccontrol.example">smc_control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <!-- built from interfaces/ by make install where the wheels lack them -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>controller_manager_msgs</exec_depend>
  <!-- URDF arms (robot_sim and the urdf system): rosdep key of ros-jazzy-pinocchio -->
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- rosbags (rosbag2 layout, bag reading) and mcap (the MCAP file, with chunk CRCs)
       have no rosdep key we rely on: they are installed from PyPI (requirements.txt;
       pip install rosbags mcap in a ROS workspace) -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
