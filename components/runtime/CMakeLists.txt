# The shared node runtime (DESIGN.md §2), in two libraries.
#
# What a tool needs that is not DDS: configuration files, the project's data folder, the
# command line (CliApp), logging and shutdown. Protobuf and CLI11 only, so the cores' config
# conversions and the one-process campaign runner build without Fast DDS.
flowindi_add_library(flowindi_config
  SOURCES
    src/cli.cpp
    src/config.cpp
    src/logging.cpp
    src/paths.cpp
    src/shutdown.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/include
  DEPS flowindi_proto protobuf::libprotobuf CLI11::CLI11 Threads::Threads)
target_compile_definitions(flowindi_config PRIVATE FLOWINDI_VERSION="${PROJECT_VERSION}")

# The nodes' part: participant and QoS profiles, typed pub/sub, topic names, clock, health,
# the node command line, child processes and the launcher.
flowindi_add_library(flowindi_runtime
  SOURCES
    src/clock.cpp
    src/component.cpp
    src/launch.cpp
    src/local_bus.cpp
    src/node.cpp
    src/node_app.cpp
    src/participant.cpp
    src/process.cpp
    src/qos.cpp
    src/security.cpp
    src/time_base.cpp
    src/topics.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/include
  DEPS flowindi_config flowindi_msgs flowindi_proto fastrtps fastcdr CLI11::CLI11 Threads::Threads
  PRIVATE_DEPS OpenSSL::Crypto)
target_compile_definitions(flowindi_runtime PRIVATE FLOWINDI_VERSION="${PROJECT_VERSION}")

flowindi_add_executable(flowindi_health
  SOURCES tools/health_monitor.cpp
  DEPS flowindi_runtime)

flowindi_add_executable(flowindi_launch
  SOURCES tools/launch.cpp
  DEPS flowindi_runtime)
