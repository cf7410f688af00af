# The estimator: filtering of the optical-flow observables and the derivative INDI needs.
# flowindi_estimator_core is the core (Eigen only); the controller also uses its Butterworth
# filter for INDI's input/output synchronisation.
flowindi_add_library(flowindi_estimator_core
  SOURCES src/flow_estimator.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/include
  DEPS Eigen3::Eigen)

# The node: config conversion (a library, so tests check it) and the binary.
flowindi_add_library(flowindi_estimator_config
  SOURCES node/estimator_config.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/node
  DEPS flowindi_estimator_core flowindi_proto)
flowindi_add_library(flowindi_estimator_component
  SOURCES node/estimator_component.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/node
  DEPS flowindi_estimator_config flowindi_runtime)
flowindi_add_executable(flowindi_estimator
  SOURCES node/estimator_main.cpp
  DEPS flowindi_estimator_component)
