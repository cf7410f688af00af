# The fault campaign (issue 19, label faults): processes killed, frozen and cut off in flight.
flowindi_add_test(faults_recorder_kill_test LABEL faults EXTRA_LABELS integration
  SOURCES recorder_kill_test.cpp
  DEPS flowindi_gs_log flowindi_test_support TIMEOUT 120)
add_dependencies(faults_recorder_kill_test flowindi_recorder flowindi_gs_traffic)

# The vision, the estimator and the console killed (SIGKILL) in a lockstep landing (minutes each).
flowindi_add_test(faults_pipeline_kill_test LABEL faults EXTRA_LABELS integration simulation
  SOURCES pipeline_kill_test.cpp
  DEPS flowindi_test_support TIMEOUT 1500)
add_dependencies(faults_pipeline_kill_test flowindi_launch flowindi_simulation flowindi_vision
  flowindi_estimator flowindi_controller flowindi_recorder flowindi_console flowindi_log_export
  flowindi_share)

# Bad values sent to the vision, the estimator and the controller, each a process over DDS.
flowindi_add_test(faults_bad_values_nodes_test LABEL faults EXTRA_LABELS integration
  SOURCES bad_values_nodes_test.cpp
  DEPS flowindi_test_support flowindi_runtime TIMEOUT 300)
add_dependencies(faults_bad_values_nodes_test flowindi_vision flowindi_estimator
  flowindi_controller)

# The simulator's link to the vehicle cut and restored in a lockstep landing across network
# namespaces (root; skipped where namespaces cannot be made).
flowindi_add_test(faults_sim_link_test LABEL faults EXTRA_LABELS integration simulation
  SOURCES sim_link_test.cpp
  DEPS flowindi_test_support TIMEOUT 900)
set_tests_properties(faults_sim_link_test PROPERTIES SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
add_dependencies(faults_sim_link_test flowindi_launch flowindi_simulation flowindi_vision
  flowindi_estimator flowindi_controller flowindi_recorder flowindi_console flowindi_log_export
  flowindi_share)

# A console restarted in flight does not replay its mission from the start.
flowindi_add_test(faults_console_restart_test LABEL faults EXTRA_LABELS integration ground_station
  SOURCES console_restart_test.cpp
  DEPS flowindi_test_support flowindi_runtime TIMEOUT 300)
add_dependencies(faults_console_restart_test flowindi_console)
