# arm_node: a board image (build/arm/*.elf) on an emulated STM32F407 as a
# participant of the run (docs/board.md "The image in the loop"). Links
# Debian's libunicorn-dev (tools/debian-packages.txt).
find_package(PkgConfig REQUIRED)
pkg_check_modules(UNICORN IMPORTED_TARGET unicorn)
if(NOT UNICORN_FOUND)
  message(WARNING "libunicorn-dev not found: arm_node is not built (tools/bootstrap.sh installs it)")
  return()
endif()
# arm_jointio.c models the joint board behind TIM1/ADC1 with the sim node's
# board model (jbm.c), the wiring from the board's joint_board_io.h and the
# motor from the joint profiles (jc_app's jc_profile.c).
add_executable(arm_node arm_node.c arm_mcu.c arm_jointio.c ${CMAKE_SOURCE_DIR}/firmware/hal/joint_board/jbm.c)
target_compile_options(arm_node PRIVATE ${HIL_C_WARNINGS})
target_compile_definitions(arm_node PRIVATE _GNU_SOURCE)
target_include_directories(arm_node PRIVATE ${CMAKE_SOURCE_DIR}/firmware/hal/joint_board
                           ${CMAKE_SOURCE_DIR}/firmware/hal/stm32f4)
target_link_libraries(arm_node PRIVATE sim_node hil_cli hil_proto jc_app PkgConfig::UNICORN m)
# The same program under the names the heli kind's and the youBot's PIL
# Programs run (the kinds name their executable by program name).
add_custom_command(TARGET arm_node POST_BUILD
  COMMAND ${CMAKE_COMMAND} -E create_symlink arm_node $<TARGET_FILE_DIR:arm_node>/arm_flight
  COMMAND ${CMAKE_COMMAND} -E create_symlink arm_node $<TARGET_FILE_DIR:arm_node>/arm_joint_pil VERBATIM)
