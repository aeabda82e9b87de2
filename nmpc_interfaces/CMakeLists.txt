cmake_minimum_required(VERSION 3.8)
project(nmpc_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(trajectory_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "srv/PlanTrajectory.srv"
  "action/PlanTrajectory.action"
  DEPENDENCIES trajectory_msgs action_msgs
)

# The PyPI ROS wheels export include paths of the machine that built them
# (e.g. /opt/python/cp311-cp311/include/python3.11). CMake refuses imported
# targets whose include directories do not exist, so drop those entries.
# On a regular ROS install every path exists and nothing changes.
get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _imported)
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(_dirs)
    set(_kept "")
    foreach(_dir IN LISTS _dirs)
      if(_dir MATCHES "^\\$<" OR EXISTS "${_dir}")
        list(APPEND _kept "${_dir}")
      endif()
    endforeach()
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
