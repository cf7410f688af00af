# The hardware interface: the real vehicle's side of the system (DESIGN.md §1, §9).
#   flowindi_failsafe     the autopilot-side failsafe, shared with the simulated autopilot
#   flowindi_hal_core     interfaces, thrust calibration, command arbitration (no DDS, no I/O)
#   flowindi_pprzlink     PPRZLINK v2 codec and the Paparazzi UDP link
#   flowindi_hal_cameras  V4L2, video-file and image-sequence camera sources (OpenCV)
#   flowindi_px4_msgs     px4_msgs types of the targeted PX4 release (fastddsgen, build tree)
#   flowindi_hal_px4      the PX4 uXRCE-DDS offboard link
#   flowindi_hal          the node binary

flowindi_add_library(flowindi_failsafe
  SOURCES failsafe/src/failsafe.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/failsafe/include)

flowindi_add_library(flowindi_hal_core
  SOURCES
    core/src/command_arbiter.cpp
    core/src/thrust_calibration.cpp
    core/src/vehicle_clock.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/core/include
  DEPS flowindi_failsafe flowindi_modes opencv_core)

flowindi_add_library(flowindi_pprzlink
  SOURCES
    pprzlink/src/pprzlink.cpp
    pprzlink/src/paparazzi_link.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/pprzlink/include
  DEPS flowindi_hal_core)

flowindi_add_library(flowindi_hal_cameras
  SOURCES camera/src/cameras.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/camera/include
  DEPS flowindi_hal_core opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio)

set(FLOWINDI_PX4_IDLS
  px4_msgs/msg/OffboardControlMode.idl
  px4_msgs/msg/SensorCombined.idl
  px4_msgs/msg/VehicleAttitude.idl
  px4_msgs/msg/VehicleAttitudeSetpoint.idl
  px4_msgs/msg/VehicleCommand.idl
  px4_msgs/msg/VehicleControlMode.idl
  px4_msgs/msg/VehicleLandDetected.idl
  px4_msgs/msg/VehicleOdometry.idl)
set(px4_idl_out ${CMAKE_CURRENT_BINARY_DIR}/px4_idl_gen)
flowindi_generate_idl(px4_msg_sources ${px4_idl_out} ${CMAKE_CURRENT_SOURCE_DIR}/px4/idl
  ${FLOWINDI_PX4_IDLS})
add_library(flowindi_px4_msgs STATIC ${px4_msg_sources})
target_include_directories(flowindi_px4_msgs SYSTEM PUBLIC ${px4_idl_out})
target_link_libraries(flowindi_px4_msgs PUBLIC fastrtps fastcdr)
flowindi_generated_code(flowindi_px4_msgs)

flowindi_add_library(flowindi_hal_px4
  SOURCES px4/src/px4_link.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/px4/include
  DEPS flowindi_hal_core flowindi_runtime flowindi_px4_msgs)

flowindi_add_executable(flowindi_hal
  SOURCES node/hal_node.cpp node/hal_config.cpp
  DEPS flowindi_hal_core flowindi_pprzlink flowindi_hal_cameras flowindi_hal_px4 flowindi_runtime)
