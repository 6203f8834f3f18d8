# Fallback build of the ROS 2 Jazzy tf2_msgs interfaces, for environments (the ros-jazzy-* wheels)
# that lack them. The definitions in msg/, srv/ and action/ are upstream's, byte for byte, so the
# generated types carry upstream's RIHS01 type hashes. scripts/common.sh skips this package when
# an underlay already provides tf2_msgs; the guard below does the same for a plain colcon build.
cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(tf2_msgs QUIET CONFIG)
if(tf2_msgs_FOUND)
  message(STATUS "tf2_msgs is provided by an underlay (${tf2_msgs_DIR}); not building a copy")
  return()
endif()

find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TF2Error.msg"
  "msg/TFMessage.msg"
  "srv/FrameGraph.srv"
  "action/LookupTransform.action"
  DEPENDENCIES builtin_interfaces geometry_msgs
)

ament_package()
