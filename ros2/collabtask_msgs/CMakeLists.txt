cmake_minimum_required(VERSION 3.8)
project(collabtask_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Alert.msg"
  "msg/CommandResult.msg"
  "msg/Mission.msg"
  "msg/Part.msg"
  "msg/TaskCommand.msg"
  "msg/TeamState.msg"
  "msg/Vehicle.msg"
  DEPENDENCIES builtin_interfaces std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
