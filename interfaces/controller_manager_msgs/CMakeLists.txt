# Ours, not upstream's: builds the interfaces of controller_manager_msgs the plant serves
# (list_controllers, switch_controller), from ros2_control's jazzy files; their type hashes
# are the ones Jazzy's controller_manager_msgs has.
cmake_minimum_required(VERSION 3.16)
project(controller_manager_msgs)
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
rosidl_generate_interfaces(${PROJECT_NAME}
  msg/ChainConnection.msg msg/ControllerState.msg srv/ListControllers.srv srv/SwitchController.srv
  DEPENDENCIES builtin_interfaces)
ament_package()
