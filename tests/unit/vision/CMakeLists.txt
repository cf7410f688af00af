# Heap allocation counting for the no-allocation tests of the vision and estimator cores.
add_library(flowindi_heap_counter STATIC heap_counter.cpp)
target_include_directories(flowindi_heap_counter PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(flowindi_heap_counter PUBLIC ${CMAKE_DL_LIBS})
# The classifier walks each allocation's stack up through the interposed malloc. glibc declares
# malloc and free nothrow, so on ARM (EHABI) GCC gives them EXIDX_CANTUNWIND entries unless unwind
# tables are asked for, and the walk would end in malloc: no caller would ever be seen as
# OpenCV. (x86-64 has asynchronous unwind tables by default; the flag changes nothing there.)
target_compile_options(flowindi_heap_counter PRIVATE -funwind-tables)
flowindi_warnings(flowindi_heap_counter)

flowindi_add_test(vision_size_divergence_test LABEL vision SOURCES size_divergence_test.cpp
  DEPS flowindi_vision_core)
flowindi_add_test(vision_imu_history_test LABEL vision SOURCES imu_history_test.cpp
  DEPS flowindi_vision_core)
flowindi_add_test(vision_corner_detector_test LABEL vision SOURCES corner_detector_test.cpp
  DEPS flowindi_vision_core)
flowindi_add_test(vision_feature_tracker_test LABEL vision SOURCES feature_tracker_test.cpp
  DEPS flowindi_vision_core)
flowindi_add_test(vision_pipeline_test LABEL vision SOURCES vision_pipeline_test.cpp
  DEPS flowindi_vision_core flowindi_heap_counter)
flowindi_add_test(vision_config_test LABEL vision SOURCES vision_config_test.cpp
  DEPS flowindi_vision_config flowindi_test_support)
add_dependencies(vision_config_test flowindi_vision)

# Rendered sequences with known truth, from the simulator's renderer (not in the onboard-only
# build, which has no simulator).
if(TARGET flowindi_sim_render)
  add_library(flowindi_vision_rendered_sequence STATIC rendered_sequence.cpp)
  target_include_directories(flowindi_vision_rendered_sequence PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(flowindi_vision_rendered_sequence
    PUBLIC flowindi_vision_core flowindi_estimator_core flowindi_sim_render)
  flowindi_warnings(flowindi_vision_rendered_sequence)
  flowindi_add_test(vision_rendered_sequences_test LABEL vision
    SOURCES rendered_sequences_test.cpp
    DEPS flowindi_vision_rendered_sequence TIMEOUT 900)
  # A minute of each lateral motion on two textures at 25 and 100 corners (issue 20).
  flowindi_add_test(vision_lateral_sequences_test LABEL vision
    SOURCES lateral_sequences_test.cpp
    DEPS flowindi_vision_rendered_sequence TIMEOUT 1800)
endif()
# Bad values at run time (issue 19): refused, counted, and changing no good frame's flow.
flowindi_add_test(vision_bad_values_test LABEL vision EXTRA_LABELS faults
  SOURCES bad_values_test.cpp DEPS flowindi_vision_core)
