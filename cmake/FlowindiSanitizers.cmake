# Sanitizer builds (deploy/test.sh --sanitize address|thread): every target of the project,
# tests and nodes alike, is instrumented, so the processes an integration test starts are too.
#   address: AddressSanitizer + UndefinedBehaviorSanitizer (any UB report aborts the process)
#   thread:  ThreadSanitizer
# The Debian libraries (Fast DDS, Protobuf, OpenCV, ODE) are not instrumented; the runtime
# options and suppressions for what they do live in deploy/sanitizers/.
set(FLOWINDI_SANITIZE "" CACHE STRING "Sanitizer build: empty, address or thread")
set_property(CACHE FLOWINDI_SANITIZE PROPERTY STRINGS "" address thread)

if(FLOWINDI_SANITIZE STREQUAL "address")
  set(flowindi_sanitize_flags -fsanitize=address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer)
elseif(FLOWINDI_SANITIZE STREQUAL "thread")
  set(flowindi_sanitize_flags -fsanitize=thread -fno-omit-frame-pointer)
elseif(NOT FLOWINDI_SANITIZE STREQUAL "")
  message(FATAL_ERROR "FLOWINDI_SANITIZE must be empty, address or thread, got '${FLOWINDI_SANITIZE}'")
endif()
if(flowindi_sanitize_flags)
  add_compile_options(${flowindi_sanitize_flags})
  add_link_options(${flowindi_sanitize_flags})
endif()

# The fuzz build (deploy/fuzz.sh): clang's libFuzzer with ASan + UBSan. Everything is compiled
# with coverage instrumentation; only the fuzz targets of tests/fuzz are built and linked.
option(FLOWINDI_FUZZ "Build the libFuzzer targets of tests/fuzz (needs clang)" OFF)
if(FLOWINDI_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "FLOWINDI_FUZZ needs clang (CXX=clang++), got ${CMAKE_CXX_COMPILER_ID}")
  endif()
  if(FLOWINDI_SANITIZE)
    message(FATAL_ERROR "FLOWINDI_FUZZ brings its own sanitizers; leave FLOWINDI_SANITIZE empty")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
