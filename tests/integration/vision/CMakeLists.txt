# The vision and estimator nodes as processes over DDS, fed by a rendering camera process.
if(TARGET flowindi_sim_render)
  flowindi_add_executable(flowindi_test_camera
    SOURCES camera_peer.cpp
    DEPS flowindi_runtime flowindi_vision_rendered_sequence)
  flowindi_add_test(integration_vision_estimator_test LABEL integration
    EXTRA_LABELS vision estimator
    SOURCES vision_pipeline_integration_test.cpp
    DEPS flowindi_test_support flowindi_runtime TIMEOUT 600)
  add_dependencies(integration_vision_estimator_test
    flowindi_test_camera flowindi_vision flowindi_estimator flowindi_share)
  # A frame 0 whose IMU sample was lost changes no frame of a lockstep run (the start race).
  flowindi_add_test(integration_vision_lockstep_start_test LABEL integration
    EXTRA_LABELS vision
    SOURCES lockstep_start_test.cpp
    DEPS flowindi_test_support flowindi_runtime TIMEOUT 300)
  add_dependencies(integration_vision_lockstep_start_test
    flowindi_test_camera flowindi_vision flowindi_estimator flowindi_share)
endif()
