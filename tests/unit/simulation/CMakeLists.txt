flowindi_add_test(simulation_camera_renderer_test LABEL simulation
  SOURCES camera_renderer_test.cpp
  DEPS flowindi_sim_render opencv_imgproc opencv_features2d opencv_video)
flowindi_add_test(simulation_surface_test LABEL simulation
  SOURCES surface_test.cpp
  DEPS flowindi_sim_render opencv_imgproc)
flowindi_add_test(simulation_physics_test LABEL simulation
  SOURCES physics_test.cpp
  DEPS flowindi_sim_core)
flowindi_add_test(simulation_simulator_test LABEL simulation
  SOURCES simulator_test.cpp
  DEPS flowindi_sim_core)
flowindi_add_test(simulation_simd_kernels_test LABEL simulation
  SOURCES simd_kernels_test.cpp
  DEPS flowindi_sim_render)
target_include_directories(simulation_simd_kernels_test PRIVATE ${PROJECT_SOURCE_DIR}/simulation/src)
# The kernels as a host without AVX2 builds them (an ARM machine; the Bebop's armhf): the file
# compiled with its x86 path left out, and the same test run against what remains.
add_library(flowindi_simd_kernels_portable STATIC
  ${PROJECT_SOURCE_DIR}/simulation/src/simd_kernels.cpp ${PROJECT_SOURCE_DIR}/simulation/src/random.cpp)
target_compile_definitions(flowindi_simd_kernels_portable PUBLIC FLOWINDI_PORTABLE_KERNELS)
target_include_directories(flowindi_simd_kernels_portable
  PUBLIC ${PROJECT_SOURCE_DIR}/simulation/src ${PROJECT_SOURCE_DIR}/simulation/include)
flowindi_warnings(flowindi_simd_kernels_portable)
flowindi_add_test(simulation_simd_kernels_portable_test LABEL simulation
  SOURCES simd_kernels_test.cpp
  DEPS flowindi_simd_kernels_portable)
flowindi_add_test(simulation_scenario_test LABEL simulation
  SOURCES scenario_test.cpp
  DEPS flowindi_sim_scenario flowindi_test_support TIMEOUT 900)
# It replaces malloc to count, and a sanitizer's runtime owns malloc: the normal build only.
if(NOT FLOWINDI_SANITIZE)
  flowindi_add_test(simulation_allocation_test LABEL simulation
    SOURCES allocation_test.cpp
    DEPS flowindi_sim_core)
endif()
flowindi_add_test(simulation_random_test LABEL simulation
  SOURCES random_test.cpp
  DEPS flowindi_sim_render)
