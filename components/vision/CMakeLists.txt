# The vision component: FAST corners, pyramidal Lucas-Kanade, derotation, lateral flow and size
# divergence (core, OpenCV + Eigen), and the node that runs it on camera/bottom/image.
flowindi_add_library(flowindi_vision_core
  SOURCES
    src/camera.cpp
    src/corner_detector.cpp
    src/feature_tracker.cpp
    src/flow_geometry.cpp
    src/imu_history.cpp
    src/size_divergence.cpp
    src/vision_params.cpp
    src/vision_pipeline.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/include
  DEPS flowindi_estimator_core Eigen3::Eigen opencv_core opencv_imgproc opencv_features2d
    opencv_video)

# The node: config conversion (a library, so tests check it) and the binary.
flowindi_add_library(flowindi_vision_config
  SOURCES node/vision_config.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/node
  DEPS flowindi_vision_core flowindi_proto)
flowindi_add_library(flowindi_vision_component
  SOURCES node/vision_component.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/node
  DEPS flowindi_vision_config flowindi_runtime)
flowindi_add_executable(flowindi_vision
  SOURCES node/vision_main.cpp
  DEPS flowindi_vision_component)
