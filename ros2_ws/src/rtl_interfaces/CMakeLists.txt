cmake_minimum_required(VERSION 3.16)
project(rtl_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/FootContacts.msg"
  "msg/JointCommands.msg"
  "msg/TrackingError.msg"
  "msg/CoordinatorStatus.msg"
  "msg/Transition.msg"
  "msg/SimStatus.msg"
  "msg/NavStatus.msg"
  "msg/TeacherPatch.msg"
  "srv/ResetSim.srv"
  "srv/StepSim.srv"
  DEPENDENCIES std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
