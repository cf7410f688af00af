# Data the binaries read at run time, staged under share/flowindi in the build tree exactly as
# it is installed, so a binary finds it relative to itself (runtime/paths.h).
set(share ${FLOWINDI_STAGE_DIR}/share/flowindi)
add_custom_target(flowindi_share ALL
  COMMAND ${CMAKE_COMMAND} -E make_directory ${share}
  COMMAND ${CMAKE_COMMAND} -E copy_directory ${CMAKE_CURRENT_SOURCE_DIR}/profiles ${share}/profiles
  COMMAND ${CMAKE_COMMAND} -E copy_directory ${CMAKE_CURRENT_SOURCE_DIR}/config ${share}/config
  COMMAND ${CMAKE_COMMAND} -E copy_directory ${CMAKE_CURRENT_SOURCE_DIR}/launch ${share}/launch
  COMMAND ${CMAKE_COMMAND} -E copy_directory ${CMAKE_CURRENT_SOURCE_DIR}/missions ${share}/missions
  COMMAND ${CMAKE_COMMAND} -E copy_directory ${CMAKE_CURRENT_SOURCE_DIR}/systemd ${share}/systemd
  COMMAND ${CMAKE_COMMAND} -E copy_directory ${CMAKE_CURRENT_SOURCE_DIR}/security ${share}/security
  COMMENT "staging share/flowindi"
  VERBATIM)
install(DIRECTORY profiles config launch missions systemd DESTINATION share/flowindi)
install(PROGRAMS security/make-keys DESTINATION share/flowindi/security)
install(FILES security/roles.txt DESTINATION share/flowindi/security)
