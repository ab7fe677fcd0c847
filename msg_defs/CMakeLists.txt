cmake_minimum_required(VERSION 3.16)
project(gear_dynamics_msgs)

if(NOT CMAKE_C_STANDARD)
  set(CMAKE_C_STANDARD 99)
endif()
if(NOT CMAKE_CXX_STANDARD)
  set(CMAKE_CXX_STANDARD 17)
endif()

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

set(msg_files
  "msg/DriveState.msg"
  "msg/MeshStateBlock.msg"
  "msg/MeshAnalysis.msg"
  "msg/DampingCommand.msg"
  "msg/CanFrame.msg"
  "msg/GearCondition.msg"
)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${msg_files}
  DEPENDENCIES builtin_interfaces std_msgs
)

ament_export_dependencies(rosidl_default_runtime)

# --- pip-installed ROS (ros-python-wheels) quirk ---------------------------------
# The exported CMake targets of the wheel-built packages (std_msgs,
# builtin_interfaces, ...) list include directories of the machine they were built
# on (/opt/python/cp311-...). CMake's generate step stops on imported targets whose
# INTERFACE_INCLUDE_DIRECTORIES do not exist. Drop exactly those non-existent
# absolute entries; generator expressions and existing paths are kept. On an
# apt-installed Jazzy every listed path exists, so this changes nothing there.
# (The IMPORTED_TARGETS directory property needs CMake >= 3.21; older CMake, which
# no Jazzy platform ships, simply skips the filter.)
if(NOT CMAKE_VERSION VERSION_LESS 3.21)
  get_property(_gd_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
  foreach(_gd_target IN LISTS _gd_imported)
    get_target_property(_gd_aliased ${_gd_target} ALIASED_TARGET)
    if(_gd_aliased)
      continue()
    endif()
    get_target_property(_gd_dirs ${_gd_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _gd_dirs)
      continue()
    endif()
    set(_gd_kept "")
    set(_gd_dropped "")
    foreach(_gd_dir IN LISTS _gd_dirs)
      if(IS_ABSOLUTE "${_gd_dir}" AND NOT "${_gd_dir}" MATCHES "\\$<" AND NOT EXISTS "${_gd_dir}")
        list(APPEND _gd_dropped "${_gd_dir}")
      else()
        list(APPEND _gd_kept "${_gd_dir}")
      endif()
    endforeach()
    if(_gd_dropped)
      message(STATUS "gear_dynamics_msgs: ${_gd_target}: ignoring missing include dirs ${_gd_dropped}")
      set_property(TARGET ${_gd_target} PROPERTY INTERFACE_INCLUDE_DIRECTORIES "${_gd_kept}")
    endif()
  endforeach()
endif()

ament_package()
