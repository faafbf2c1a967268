cmake_minimum_required(VERSION 3.8)
project(pg_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(shape_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)
find_package(rcl_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Error.msg"
  "msg/ContactPoint.msg"
  "msg/GraspCandidate.msg"
  "msg/Skeleton.msg"
  "msg/CostTerms.msg"
  "msg/GripperDesign.msg"
  "msg/ObjectSpec.msg"
  "msg/DesignParameters.msg"
  "srv/GenerateGraspCandidates.srv"
  "srv/LoadScene.srv"
  "action/OptimizeTrajectory.action"
  "action/OptimizeTopology.action"
  "action/ExecutePick.action"
  "action/DesignGripper.action"
  DEPENDENCIES geometry_msgs shape_msgs trajectory_msgs rcl_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
