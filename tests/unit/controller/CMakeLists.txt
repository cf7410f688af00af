flowindi_add_test(controller_identification_test LABEL controller
  SOURCES identification_test.cpp
  DEPS flowindi_controller_reference)
flowindi_add_test(controller_baseline_laws_test LABEL controller
  SOURCES baseline_laws_test.cpp
  DEPS flowindi_controller_core)
flowindi_add_test(controller_baseline_paper_simulation_test LABEL controller
  SOURCES baseline_paper_simulation_test.cpp
  DEPS flowindi_controller_reference)
flowindi_add_test(controller_modes_test LABEL controller
  SOURCES modes_test.cpp
  DEPS flowindi_controller_core)
flowindi_add_test(controller_paper_simulation_test LABEL controller
  SOURCES paper_simulation_test.cpp
  DEPS flowindi_controller_reference)
flowindi_add_test(controller_reference_plant_test LABEL controller
  SOURCES reference_plant_test.cpp
  DEPS flowindi_controller_reference)
flowindi_add_test(controller_no_allocation_test LABEL controller
  SOURCES no_allocation_test.cpp
  DEPS flowindi_controller_reference)
flowindi_add_test(controller_config_test LABEL controller
  SOURCES config_test.cpp
  DEPS flowindi_controller_config flowindi_test_support)
add_dependencies(controller_config_test flowindi_controller flowindi_controller_sim flowindi_share)
flowindi_add_test(controller_messages_test LABEL controller
  SOURCES messages_test.cpp
  DEPS flowindi_controller_messages)
flowindi_add_test(controller_actuator_model_test LABEL controller
  SOURCES actuator_model_test.cpp
  DEPS flowindi_controller_core)
flowindi_add_test(controller_robustness_options_test LABEL controller
  SOURCES robustness_options_test.cpp
  DEPS flowindi_controller_core)
# Bad values at run time (issue 19): refused, counted, and reaching no command.
flowindi_add_test(controller_bad_values_test LABEL controller EXTRA_LABELS faults
  SOURCES bad_values_test.cpp DEPS flowindi_controller_core)
