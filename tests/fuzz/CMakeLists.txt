# Fuzz targets (issue 19), one per decoder of bytes from outside. Each fuzz_<name>.cpp defines
# LLVMFuzzerTestOneInput and is built two ways:
#   FLOWINDI_FUZZ=ON (clang, deploy/fuzz.sh): fuzz_<name>, a libFuzzer binary with ASan + UBSan
#   regular build: fuzz_replay_<name>, which replays corpus/<name> and regressions/<name> as the
#                  ctest test fuzz_<name>_replay (label fuzz)
# corpus/<name>: committed seeds; regressions/<name>: inputs that once crashed the target.
set(FLOWINDI_FUZZ_DIR ${CMAKE_CURRENT_SOURCE_DIR})

function(flowindi_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  if(FLOWINDI_FUZZ)
    add_executable(fuzz_${name} fuzz_${name}.cpp)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
    set(target fuzz_${name})
    add_dependencies(flowindi_fuzzers ${target})
  else()
    add_executable(fuzz_replay_${name} fuzz_${name}.cpp replay_main.cpp)
    set(target fuzz_replay_${name})
    set(inputs ${FLOWINDI_FUZZ_DIR}/corpus/${name})
    if(EXISTS ${FLOWINDI_FUZZ_DIR}/regressions/${name})
      list(APPEND inputs ${FLOWINDI_FUZZ_DIR}/regressions/${name})
    endif()
    add_test(NAME fuzz_${name}_replay COMMAND ${target} ${inputs})
    set_tests_properties(fuzz_${name}_replay PROPERTIES LABELS "fuzz" TIMEOUT 120)
  endif()
  target_link_libraries(${target} PRIVATE ${ARG_DEPS})
  flowindi_warnings(${target})
endfunction()

if(FLOWINDI_FUZZ)
  add_custom_target(flowindi_fuzzers)
endif()

flowindi_add_fuzzer(pprzlink DEPS flowindi_pprzlink)
flowindi_add_fuzzer(px4_msgs DEPS flowindi_hal_px4)
flowindi_add_fuzzer(config DEPS flowindi_config flowindi_controller_config flowindi_estimator_config
  flowindi_vision_config)
flowindi_add_fuzzer(flog DEPS flowindi_gs_log)
flowindi_add_fuzzer(idl_schema DEPS flowindi_gs_log)
flowindi_add_fuzzer(cdr DEPS flowindi_gs_log flowindi_msgs)
flowindi_add_fuzzer(console DEPS flowindi_gs_console)

# The generator of the binary seeds (run by hand when a format changes; its output is committed).
if(NOT FLOWINDI_FUZZ)
  add_executable(fuzz_make_seeds make_seeds.cpp)
  target_link_libraries(fuzz_make_seeds PRIVATE flowindi_pprzlink flowindi_hal_px4 flowindi_gs_log
    flowindi_msgs)
  flowindi_warnings(fuzz_make_seeds)
endif()
