cmake_minimum_required(VERSION 3.8)
project(pi2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/DmpDefinition.msg"
  "msg/RolloutRequest.msg"
  "msg/RolloutResult.msg"
  "msg/ExecutorStatus.msg"
  "msg/PolicyUpdate.msg"
  "msg/RunInfo.msg"
  "msg/RolloutRequestBatch.msg"
  "msg/RolloutResultBatch.msg"
  DEPENDENCIES builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
