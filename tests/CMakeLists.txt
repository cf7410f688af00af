# Tests and benchmarks (DESIGN.md §11). Each area lives in its own folder with its own
# CMakeLists.txt; ctest labels: runtime, controller, simulation, vision, estimator,
# ground_station, hal, integration, hil, campaign, fuzz, security.
if(FLOWINDI_FUZZ)
  add_subdirectory(fuzz)  # the fuzz build (deploy/fuzz.sh) builds the libFuzzer binaries only
  return()
endif()
set(FLOWINDI_TEST_SUPPORT_DIR ${CMAKE_CURRENT_SOURCE_DIR}/support)
add_library(flowindi_test_support STATIC support/test_support.cpp)
target_include_directories(flowindi_test_support PUBLIC ${FLOWINDI_TEST_SUPPORT_DIR})
target_link_libraries(flowindi_test_support PUBLIC flowindi_runtime GTest::gtest)
flowindi_warnings(flowindi_test_support)

# tests/<kind>/<area>/CMakeLists.txt, for every area that has one.
set(FLOWINDI_TEST_AREAS runtime controller simulation vision estimator ground_station hal launch
  campaign faults security)
if(FLOWINDI_ONBOARD_ONLY)
  # The onboard set only: no simulator, no ground station, no multi-process scenarios.
  set(FLOWINDI_TEST_AREAS runtime controller vision estimator hal)
endif()
if(FLOWINDI_BUILD_TESTS AND NOT FLOWINDI_ONBOARD_ONLY)
  add_subdirectory(fuzz)  # the fuzz targets' replay tests (label fuzz)
endif()
foreach(area IN LISTS FLOWINDI_TEST_AREAS)
  foreach(kind unit integration hil)
    if(FLOWINDI_BUILD_TESTS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${kind}/${area}/CMakeLists.txt)
      add_subdirectory(${kind}/${area})
    endif()
  endforeach()
  if(FLOWINDI_BUILD_BENCHMARKS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/${area}/CMakeLists.txt)
    add_subdirectory(bench/${area})
  endif()
endforeach()
