# arm_node: a board image (build/arm/*.elf) on an emulated STM32F407 as a
# participant of the run (docs/board.md "The image in the loop"). Links
# Debian's libunicorn-dev (tools/debian-packages.txt).
find_package(PkgConfig REQUIRED)
pkg_check_modules(UNICORN IMPORTED_TARGET unicorn)
if(NOT UNICORN_FOUND)
  message(WARNING "libunicorn-dev not found: arm_node is not built (tools/bootstrap.sh installs it)")
  return()
endif()
add_executable(arm_node arm_node.c arm_mcu.c)
target_compile_options(arm_node PRIVATE ${HIL_C_WARNINGS})
target_compile_definitions(arm_node PRIVATE _GNU_SOURCE)
target_link_libraries(arm_node PRIVATE sim_node hil_cli hil_proto PkgConfig::UNICORN)
# The same program under the name the heli kind's Program runs (the kinds
# name their executable by program name).
add_custom_command(TARGET arm_node POST_BUILD
  COMMAND ${CMAKE_COMMAND} -E create_symlink arm_node $<TARGET_FILE_DIR:arm_node>/arm_flight VERBATIM)
