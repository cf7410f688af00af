flowindi_add_test(gs_log_file_test LABEL ground_station SOURCES log_file_test.cpp
  DEPS flowindi_gs_log flowindi_test_support)
flowindi_add_test(gs_idl_schema_test LABEL ground_station SOURCES idl_schema_test.cpp
  DEPS flowindi_gs_log flowindi_runtime flowindi_msgs)
flowindi_add_test(gs_console_test LABEL ground_station SOURCES console_test.cpp
  DEPS flowindi_gs_console)

# The analysis scripts (Debian's Python with numpy and matplotlib).
add_test(NAME gs_analysis_test COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/analysis_test.py)
set_tests_properties(gs_analysis_test PROPERTIES LABELS ground_station TIMEOUT 300
  ENVIRONMENT "FLOWINDI_BIN_DIR=${CMAKE_RUNTIME_OUTPUT_DIRECTORY};FLOWINDI_SOURCE_DIR=${PROJECT_SOURCE_DIR};MPLBACKEND=Agg")

# The bridge's WebSocket codec and server (RFC 6455), and the MCAP writer's file layout.
flowindi_add_test(gs_websocket_test LABEL ground_station SOURCES websocket_test.cpp
  DEPS flowindi_gs_bridge)
flowindi_add_test(gs_foxglove_channels_test LABEL ground_station SOURCES foxglove_channels_test.cpp
  DEPS flowindi_gs_bridge flowindi_msgs PkgConfig::ZSTD nlohmann_json::nlohmann_json)
# A console restarted in flight does not replay its mission (issue 19).
flowindi_add_test(gs_console_restart_test LABEL ground_station EXTRA_LABELS faults
  SOURCES console_restart_test.cpp DEPS flowindi_gs_console)
