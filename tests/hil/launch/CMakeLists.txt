# The link emulator the multi-host tests put on the ground-station link (netem in user space,
# for kernels without sch_netem).
flowindi_add_executable(flowindi_linkem
  SOURCES linkem.cpp
  DEPS flowindi_runtime)

# Records a namespace's interface through a raw packet socket: no payload in plaintext on the
# secure profile.
flowindi_add_executable(flowindi_wire_capture
  SOURCES wire_capture.cpp
  DEPS flowindi_runtime)

# The whole simulated flight across three network namespaces (simulation host, vehicle, ground
# station), with the UDP and the discovery-server profile, the ground station's link impaired.
# Run as root (ip netns); skipped, and reported skipped by ctest, where namespaces cannot be made.
if(TARGET flowindi_simulation AND TARGET flowindi_controller AND TARGET flowindi_console)
  flowindi_add_test(hil_multihost_test LABEL hil
    SOURCES multihost_test.cpp
    DEPS flowindi_runtime flowindi_test_support TIMEOUT 1200)
  set_tests_properties(hil_multihost_test PROPERTIES SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
  add_dependencies(hil_multihost_test flowindi_launch flowindi_linkem flowindi_simulation
    flowindi_controller flowindi_estimator flowindi_vision flowindi_recorder flowindi_console
    flowindi_log_export flowindi_analysis flowindi_test_peer flowindi_wire_capture flowindi_share)
endif()
