# The ground station (issue 6): setpoint console, recorder, log export, analysis and plots.

# Flight-log file format, IDL-driven CDR decoding, CSV and MCAP export (no DDS).
flowindi_add_library(flowindi_gs_log
  SOURCES
    log/src/log_file.cpp
    log/src/idl_schema.cpp
    log/src/csv_export.cpp
    log/src/mcap_writer.cpp
    log/src/foxglove_channels.cpp
    log/src/flight_mcap.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/log/include
  DEPS flowindi_proto
  PRIVATE_DEPS PkgConfig::ZSTD)

# The console's command language, status model and session (no DDS).
flowindi_add_library(flowindi_gs_console
  SOURCES
    console/src/console_commands.cpp
    console/src/console_status.cpp
    console/src/console_session.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/console/include
  DEPS flowindi_modes)

# The parts that meet the bus: the recorder and this build's topic/type catalogue.
flowindi_add_library(flowindi_gs_bus
  SOURCES
    bus/src/log_catalog.cpp
    bus/src/recorder.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/bus/include
  DEPS flowindi_gs_log flowindi_runtime flowindi_msgs)
target_compile_definitions(flowindi_gs_bus PRIVATE FLOWINDI_VERSION="${PROJECT_VERSION}")

# The live bridge to Foxglove: a small RFC 6455 server of our own (SHA-1 and base64 of the
# handshake from OpenSSL's libcrypto), the Foxglove WebSocket protocol (JSON by nlohmann-json),
# and the DDS side.
flowindi_add_library(flowindi_gs_bridge
  SOURCES
    bridge/src/websocket.cpp
    bridge/src/ws_server.cpp
    bridge/src/foxglove_protocol.cpp
    bridge/src/foxglove_bridge.cpp
  INCLUDE ${CMAKE_CURRENT_SOURCE_DIR}/bridge/include
  DEPS flowindi_gs_bus
  PRIVATE_DEPS OpenSSL::Crypto nlohmann_json::nlohmann_json)

find_path(LIBEDIT_INCLUDE_DIR histedit.h REQUIRED)
find_library(LIBEDIT_LIBRARY edit REQUIRED)

flowindi_add_executable(flowindi_console
  SOURCES nodes/console_main.cpp
  DEPS flowindi_gs_console flowindi_runtime ${LIBEDIT_LIBRARY})
target_include_directories(flowindi_console SYSTEM PRIVATE ${LIBEDIT_INCLUDE_DIR})

flowindi_add_executable(flowindi_recorder
  SOURCES nodes/recorder_main.cpp
  DEPS flowindi_gs_bus)

flowindi_add_executable(flowindi_bridge
  SOURCES nodes/bridge_main.cpp
  DEPS flowindi_gs_bridge)

flowindi_add_executable(flowindi_log_export
  SOURCES nodes/log_export_main.cpp
  DEPS flowindi_gs_bus)

# Analysis (Python 3 + numpy + matplotlib, Debian's /usr/bin/python3): the package goes to
# share/flowindi/python, the two commands to bin/ next to the other binaries.
set(gs_python_dir ${FLOWINDI_STAGE_DIR}/share/flowindi/python)
set(gs_python_sources
  analysis/flowindi_analysis/__init__.py
  analysis/flowindi_analysis/flight_data.py
  analysis/flowindi_analysis/report.py
  analysis/flowindi_analysis/plots.py
  analysis/flowindi_analysis/success.py)
set(gs_python_outputs)
foreach(source IN LISTS gs_python_sources)
  get_filename_component(name ${source} NAME)
  add_custom_command(OUTPUT ${gs_python_dir}/flowindi_analysis/${name}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/${source}
      ${gs_python_dir}/flowindi_analysis/${name}
    DEPENDS ${source} VERBATIM)
  list(APPEND gs_python_outputs ${gs_python_dir}/flowindi_analysis/${name})
endforeach()
foreach(tool flowindi_report flowindi_plot)
  add_custom_command(OUTPUT ${FLOWINDI_STAGE_DIR}/bin/${tool}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/analysis/${tool}
      ${FLOWINDI_STAGE_DIR}/bin/${tool}
    DEPENDS analysis/${tool} VERBATIM)
  list(APPEND gs_python_outputs ${FLOWINDI_STAGE_DIR}/bin/${tool})
endforeach()
add_custom_target(flowindi_analysis ALL DEPENDS ${gs_python_outputs})
install(DIRECTORY analysis/flowindi_analysis DESTINATION share/flowindi/python
  FILES_MATCHING PATTERN "*.py")
install(PROGRAMS analysis/flowindi_report analysis/flowindi_plot DESTINATION bin)
