# The controller component (issue 3): the INDI core, the reference plant with the one-process
# batch runner, the config conversion, the node and the batch tool.

# Core: the control law, identification and mode machine. Eigen only, plus the estimator's
# Butterworth filter for INDI's input/output synchronisation.
flowindi_add_library(flowindi_controller_core
  SOURCES
    src/controller.cpp
    src/params.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/include
  DEPS Eigen3::Eigen flowindi_estimator_core flowindi_modes)

# The paper's model and the closed loop that flies the core on it (tests, benchmarks, batch).
flowindi_add_library(flowindi_controller_reference
  SOURCES
    src/closed_loop.cpp
    src/reference_plant.cpp
  DEPS flowindi_controller_core)

# ControllerConfig (protobuf) to the core's Params: shared by the node and the batch tool.
flowindi_add_library(flowindi_controller_config
  SOURCES node/controller_config.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/node
  DEPS flowindi_controller_reference flowindi_proto)

# The one-process batch runner: the paper's numerical simulation, CSV export, gamma sweep.
flowindi_add_executable(flowindi_controller_sim
  SOURCES tools/controller_sim.cpp
  DEPS flowindi_controller_config flowindi_runtime)

# The core's types to and from the DDS messages.
flowindi_add_library(flowindi_controller_messages
  SOURCES node/controller_messages.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/node
  DEPS flowindi_controller_core flowindi_msgs)

# The node: flow/state -> control/command + control/telemetry, one per flow state.
flowindi_add_library(flowindi_controller_component
  SOURCES node/controller_component.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/node
  DEPS flowindi_controller_config flowindi_controller_messages flowindi_runtime)
flowindi_add_executable(flowindi_controller
  SOURCES node/controller_main.cpp
  DEPS flowindi_controller_component)
# The per-step path is small fixed-size linear algebra: -O3 unrolls and vectorises it (about
# 15 % fewer instructions per step than -O2, measured with callgrind on bench_controller).
target_compile_options(flowindi_controller_core PRIVATE $<$<NOT:$<CONFIG:Debug>>:-O3>)
