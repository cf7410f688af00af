flowindi_add_test(runtime_topics_test LABEL runtime SOURCES topics_test.cpp
  DEPS flowindi_runtime)
flowindi_add_test(runtime_qos_test LABEL runtime SOURCES qos_test.cpp
  DEPS flowindi_runtime)
flowindi_add_test(runtime_clock_test LABEL runtime SOURCES clock_test.cpp
  DEPS flowindi_runtime)
flowindi_add_test(runtime_config_test LABEL runtime SOURCES config_test.cpp
  DEPS flowindi_runtime flowindi_test_support)
flowindi_add_test(runtime_logging_test LABEL runtime SOURCES logging_test.cpp
  DEPS flowindi_runtime)
flowindi_add_test(runtime_msgs_test LABEL runtime SOURCES msgs_test.cpp
  DEPS flowindi_runtime)
flowindi_add_test(runtime_process_test LABEL runtime SOURCES process_test.cpp
  DEPS flowindi_runtime flowindi_test_support)
flowindi_add_test(runtime_node_test LABEL runtime SOURCES node_test.cpp
  DEPS flowindi_runtime flowindi_test_support)
flowindi_add_test(runtime_composition_test LABEL runtime SOURCES composition_test.cpp
  DEPS flowindi_runtime flowindi_test_support)
flowindi_add_test(runtime_cli_test LABEL runtime SOURCES cli_test.cpp
  DEPS flowindi_runtime flowindi_test_support)
# The CLI test runs every binary of the project; build them first.
add_dependencies(runtime_cli_test flowindi_health flowindi_share)
flowindi_add_test(runtime_launch_plan_test LABEL runtime SOURCES launch_plan_test.cpp
  DEPS flowindi_runtime flowindi_test_support)
flowindi_add_test(runtime_time_base_test LABEL runtime SOURCES time_base_test.cpp
  DEPS flowindi_runtime)
flowindi_add_test(runtime_safe_type_test LABEL runtime EXTRA_LABELS faults
  SOURCES safe_type_test.cpp DEPS flowindi_runtime)

# A plain type aligned to 4 bytes, for the aligned path of the in-place sample test.
flowindi_generate_idl(test_idl_sources ${CMAKE_CURRENT_BINARY_DIR}/idl_gen
  ${CMAKE_CURRENT_SOURCE_DIR}/idl Words.idl)
add_library(flowindi_test_msgs STATIC ${test_idl_sources})
target_include_directories(flowindi_test_msgs SYSTEM PUBLIC ${CMAKE_CURRENT_BINARY_DIR}/idl_gen)
target_link_libraries(flowindi_test_msgs PUBLIC fastrtps fastcdr)
flowindi_generated_code(flowindi_test_msgs)
flowindi_add_test(runtime_in_place_sample_test LABEL runtime SOURCES in_place_sample_test.cpp
  DEPS flowindi_runtime flowindi_test_msgs flowindi_test_support)
