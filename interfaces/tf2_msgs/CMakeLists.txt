# Ours, not upstream's: builds the one interface of tf2_msgs this package publishes (/tf,
# /tf_static), from geometry2's jazzy file; the type hash is the one Jazzy's tf2_msgs has.
cmake_minimum_required(VERSION 3.16)
project(tf2_msgs)
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)
rosidl_generate_interfaces(${PROJECT_NAME} msg/TFMessage.msg DEPENDENCIES geometry_msgs)
ament_package()
