# flowindi_container: the components of components/ in one process (composition).
flowindi_add_executable(flowindi_container
  SOURCES container_main.cpp
  DEPS flowindi_vision_component flowindi_estimator_component flowindi_controller_component)
