flowindi_add_test(integration_launcher_test LABEL integration EXTRA_LABELS runtime
  SOURCES launcher_test.cpp
  DEPS flowindi_test_support TIMEOUT 300)
add_dependencies(integration_launcher_test flowindi_launch flowindi_test_peer flowindi_health
  flowindi_share)

# The main job per scenario, vision in the loop (minutes each: lockstep with rendered images).
flowindi_add_test(integration_flight_scenarios_test LABEL integration EXTRA_LABELS simulation
  SOURCES flight_scenarios_test.cpp
  DEPS flowindi_test_support TIMEOUT 1500)
add_dependencies(integration_flight_scenarios_test flowindi_launch flowindi_simulation
  flowindi_vision flowindi_estimator flowindi_controller flowindi_recorder flowindi_console
  flowindi_log_export flowindi_share)

# Every node stops within 1 s of SIGTERM or SIGINT, whatever it waits on.
flowindi_add_test(integration_shutdown_test LABEL integration EXTRA_LABELS runtime
  SOURCES shutdown_test.cpp
  DEPS flowindi_test_support flowindi_runtime flowindi_msgs TIMEOUT 400)
add_dependencies(integration_shutdown_test flowindi_simulation flowindi_vision flowindi_estimator
  flowindi_controller flowindi_hal flowindi_recorder flowindi_console flowindi_health
  flowindi_bridge flowindi_launch flowindi_share)

# The flight launch file's setup: scenario files from any folder, ideal flow, scenarios refused.
flowindi_add_test(integration_flight_setup_test LABEL integration EXTRA_LABELS simulation
  SOURCES flight_setup_test.cpp
  DEPS flowindi_test_support TIMEOUT 300)
add_dependencies(integration_flight_setup_test flowindi_launch flowindi_simulation
  flowindi_vision flowindi_estimator flowindi_controller flowindi_recorder flowindi_console
  flowindi_share)

# A node on the wrong time base says so on its log, its health and the console.
flowindi_add_test(integration_time_base_test LABEL integration EXTRA_LABELS runtime
  SOURCES time_base_test.cpp
  DEPS flowindi_test_support flowindi_runtime flowindi_msgs TIMEOUT 300)
add_dependencies(integration_time_base_test flowindi_simulation flowindi_controller
  flowindi_console flowindi_share)

# The flight scenarios with a composed vehicle process against a process each: the same flights.
flowindi_add_test(integration_composed_flights_test LABEL integration EXTRA_LABELS simulation
  SOURCES composed_flights_test.cpp
  DEPS flowindi_test_support TIMEOUT 1500)
add_dependencies(integration_composed_flights_test flowindi_launch flowindi_simulation
  flowindi_vision flowindi_estimator flowindi_controller flowindi_container flowindi_recorder
  flowindi_console flowindi_log_export flowindi_share)
