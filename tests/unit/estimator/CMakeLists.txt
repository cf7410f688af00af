flowindi_add_test(estimator_butterworth_test LABEL estimator SOURCES butterworth_test.cpp
  DEPS flowindi_estimator_core)
flowindi_add_test(estimator_flow_estimator_test LABEL estimator SOURCES flow_estimator_test.cpp
  DEPS flowindi_estimator_core flowindi_heap_counter)
flowindi_add_test(estimator_config_test LABEL estimator SOURCES estimator_config_test.cpp
  DEPS flowindi_estimator_config flowindi_test_support)
add_dependencies(estimator_config_test flowindi_estimator)
# Bad values at run time (issue 19): refused, counted, and changing nothing downstream.
flowindi_add_test(estimator_bad_values_test LABEL estimator EXTRA_LABELS faults
  SOURCES bad_values_test.cpp DEPS flowindi_estimator_core)
