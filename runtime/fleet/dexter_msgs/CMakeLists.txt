cmake_minimum_required(VERSION 3.8)
project(dexter_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Command.msg"
  "msg/Detection.msg"
  "msg/Plan.msg"
  "msg/Refusal.msg"
  "msg/Run.msg"
  "msg/Status.msg"
  "msg/SubtaskState.msg"
)

ament_package()
