include(FlowindiCodegen)

# ---- DDS topic types (DESIGN.md §6) -------------------------------------------------------
set(FLOWINDI_MSG_IDLS
  flowindi_msgs/msg/Clock.idl
  flowindi_msgs/msg/Command.idl
  flowindi_msgs/msg/DebugImage.idl
  flowindi_msgs/msg/FlowRaw.idl
  flowindi_msgs/msg/FlowState.idl
  flowindi_msgs/msg/Health.idl
  flowindi_msgs/msg/Image.idl
  flowindi_msgs/msg/Imu.idl
  flowindi_msgs/msg/Setpoint.idl
  flowindi_msgs/msg/Telemetry.idl
  flowindi_msgs/msg/Truth.idl
  flowindi_msgs/msg/VehicleStatus.idl)

set(idl_out ${CMAKE_CURRENT_BINARY_DIR}/idl_gen)
flowindi_generate_idl(msg_sources ${idl_out} ${CMAKE_CURRENT_SOURCE_DIR} ${FLOWINDI_MSG_IDLS})

# The IDL text of every type, compiled in, so the recorder can make each log self-describing.
set(idl_text_cpp ${idl_out}/idl_texts.cpp)
add_custom_command(
  OUTPUT ${idl_text_cpp}
  COMMAND ${CMAKE_COMMAND} -DOUT=${idl_text_cpp} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}
    "-DFILES=${FLOWINDI_MSG_IDLS}" -P ${PROJECT_SOURCE_DIR}/cmake/EmbedIdl.cmake
  DEPENDS ${FLOWINDI_MSG_IDLS} ${PROJECT_SOURCE_DIR}/cmake/EmbedIdl.cmake
  WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
  COMMENT "embedding IDL text"
  VERBATIM)

# The controller's modes (controller_mode.h): the values of Telemetry.idl's CONTROLLER_MODE_*,
# header only and without Fast DDS, for the cores that carry a mode.
add_library(flowindi_modes INTERFACE)
target_include_directories(flowindi_modes INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)

add_library(flowindi_msgs STATIC ${msg_sources} ${idl_text_cpp})
target_include_directories(flowindi_msgs SYSTEM PUBLIC ${idl_out})
target_include_directories(flowindi_msgs PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(flowindi_msgs PUBLIC fastrtps fastcdr)
flowindi_generated_code(flowindi_msgs)

# ---- Protobuf: component configuration and the flight-log container (DESIGN.md §8) -------
set(FLOWINDI_PROTOS
  flowindi/config/node.proto
  flowindi/config/controller.proto
  flowindi/config/vision.proto
  flowindi/config/estimator.proto
  flowindi/config/simulation.proto
  flowindi/config/hal.proto
  flowindi/config/ground_station.proto
  flowindi/config/launch.proto
  flowindi/config/tools.proto
  flowindi/config/campaign.proto
  flowindi/log/flight_log.proto)

set(proto_out ${CMAKE_CURRENT_BINARY_DIR}/proto_gen)
file(MAKE_DIRECTORY ${proto_out})
add_library(flowindi_proto STATIC)
target_sources(flowindi_proto PRIVATE ${FLOWINDI_PROTOS})
protobuf_generate(
  TARGET flowindi_proto
  LANGUAGE cpp
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${proto_out})
target_include_directories(flowindi_proto SYSTEM PUBLIC ${proto_out})
target_link_libraries(flowindi_proto PUBLIC protobuf::libprotobuf)
flowindi_generated_code(flowindi_proto)
