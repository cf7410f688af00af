flowindi_add_executable(flowindi_test_peer
  SOURCES pubsub_peer.cpp
  DEPS flowindi_runtime)

flowindi_add_test(integration_two_process_test LABEL integration EXTRA_LABELS runtime
  SOURCES two_process_test.cpp
  DEPS flowindi_test_support TIMEOUT 400)
add_dependencies(integration_two_process_test flowindi_test_peer flowindi_share)

# The onboard systemd units: systemd-analyze verify, and a run under a user manager.
add_test(NAME integration_systemd_units_test
  COMMAND /bin/bash ${CMAKE_CURRENT_SOURCE_DIR}/systemd_units_test.sh)
set_tests_properties(integration_systemd_units_test PROPERTIES
  LABELS "integration;runtime" TIMEOUT 180 SKIP_RETURN_CODE 77
  ENVIRONMENT "FLOWINDI_BIN_DIR=${CMAKE_RUNTIME_OUTPUT_DIRECTORY};FLOWINDI_SOURCE_DIR=${PROJECT_SOURCE_DIR}")

# A client whose QoS cannot match is logged and counted by the node, not refused silently.
if(TARGET flowindi_controller)
  flowindi_add_test(integration_incompatible_qos_test LABEL integration EXTRA_LABELS runtime
    SOURCES incompatible_qos_test.cpp
    DEPS flowindi_test_support flowindi_runtime flowindi_msgs TIMEOUT 300)
  add_dependencies(integration_incompatible_qos_test flowindi_controller flowindi_share)
endif()
