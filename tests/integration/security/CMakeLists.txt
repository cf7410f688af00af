# DDS Security (label security): keys from deploy/security/make-keys, real processes on the
# secure profile.
flowindi_add_test(security_integration_test LABEL security EXTRA_LABELS integration
  SOURCES security_test.cpp
  DEPS flowindi_test_support flowindi_runtime flowindi_msgs TIMEOUT 900)
add_dependencies(security_integration_test flowindi_launch flowindi_simulation
  flowindi_controller flowindi_console flowindi_recorder flowindi_log_export flowindi_analysis
  flowindi_share)
