flowindi_add_executable(flowindi_test_commander
  SOURCES commander_peer.cpp
  DEPS flowindi_runtime)

flowindi_add_test(integration_hal_failsafe_test LABEL hal EXTRA_LABELS integration faults
  SOURCES hal_failsafe_test.cpp
  DEPS flowindi_test_support flowindi_pprzlink TIMEOUT 120)
add_dependencies(integration_hal_failsafe_test flowindi_hal flowindi_test_commander flowindi_controller
  flowindi_share)

# A video file through the hal and the vision node (components/vision) to flow/raw.
flowindi_add_test(integration_hal_video_vision_test LABEL hal EXTRA_LABELS integration
  SOURCES hal_video_vision_test.cpp
  DEPS flowindi_test_support flowindi_pprzlink opencv_core opencv_imgproc opencv_videoio
  TIMEOUT 120)
add_dependencies(integration_hal_video_vision_test flowindi_hal flowindi_vision flowindi_share)

# The controller frozen (SIGSTOP) in flight for 0.5 s and 3 s (fault campaign, issue 19).
flowindi_add_test(faults_hal_freeze_test LABEL faults EXTRA_LABELS hal integration
  SOURCES hal_freeze_test.cpp
  DEPS flowindi_test_support flowindi_pprzlink TIMEOUT 120)
add_dependencies(faults_hal_freeze_test flowindi_hal flowindi_test_commander flowindi_share)
