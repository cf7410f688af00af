# The simulator (DESIGN.md §1, §7): it takes the place of the vehicle and its hal.

# Surfaces, textures and the bottom-camera renderer: Eigen and OpenCV only, so vision and
# estimator tests can render sequences without ODE or DDS.
flowindi_add_library(flowindi_sim_render
  SOURCES
    src/camera_renderer.cpp
    src/pose.cpp
    src/random.cpp
    src/simd_kernels.cpp
    src/surface.cpp
    src/texture.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/include
  DEPS Eigen3::Eigen opencv_core
  PRIVATE_DEPS opencv_imgproc opencv_imgcodecs)

# The simulated vehicle: ODE dynamics, surfaces' contact, sensors, simulated autopilot (with
# the failsafe shared with the hal), and the Simulator that advances them with the camera.
flowindi_add_library(flowindi_sim_core
  SOURCES
    src/autopilot.cpp
    src/physics.cpp
    src/sensors.cpp
    src/simulator.cpp
    src/truth_log.cpp
    src/vehicle.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/include
  DEPS flowindi_sim_render flowindi_failsafe flowindi_modes Eigen3::Eigen
  PRIVATE_DEPS PkgConfig::ODE)

# Scenario files (SimulationConfig) to the Simulator's params: the node, tests and benchmarks.
flowindi_add_library(flowindi_sim_scenario
  SOURCES scenario/scenario.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/scenario
  DEPS flowindi_sim_core flowindi_proto flowindi_config)

# The node: the simulator on DDS in place of the vehicle and its hal.
flowindi_add_executable(flowindi_simulation
  SOURCES node/simulation_node.cpp
  DEPS flowindi_sim_scenario flowindi_runtime flowindi_msgs)
add_subdirectory(campaign)
