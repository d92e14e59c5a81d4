# arm_node: a board image (build/arm/*.elf) on an emulated STM32F407 as a
# participant of the run (docs/board.md "The image in the loop").
#
# Unicorn: the C library of PyPI's `unicorn` wheel (requirements.lock, in
# .venv: headers and libunicorn.a), linked statically; else Debian's
# libunicorn-dev 2.0.1 (tools/debian-packages.txt), on which every store to
# RAM takes Unicorn's slow path (its issue #1970): about 20 % slower
# (docs/board.md "Speed").
file(GLOB _hil_unicorn_a "${CMAKE_SOURCE_DIR}/.venv/lib/python3*/site-packages/unicorn/lib/libunicorn.a")
if(_hil_unicorn_a)
  list(GET _hil_unicorn_a 0 _hil_unicorn_a)
  get_filename_component(_hil_unicorn_dir "${_hil_unicorn_a}" DIRECTORY)
  get_filename_component(_hil_unicorn_dir "${_hil_unicorn_dir}" DIRECTORY)
  find_package(Threads REQUIRED)
  add_library(hil_unicorn STATIC IMPORTED)
  set_target_properties(hil_unicorn PROPERTIES IMPORTED_LOCATION "${_hil_unicorn_a}"
    INTERFACE_INCLUDE_DIRECTORIES "${_hil_unicorn_dir}/include"
    INTERFACE_LINK_LIBRARIES "Threads::Threads;m")
  message(STATUS "arm_node: Unicorn from ${_hil_unicorn_dir} (PyPI wheel, static)")
else()
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(UNICORN IMPORTED_TARGET unicorn)
  if(NOT UNICORN_FOUND)
    message(WARNING "Unicorn not found (.venv's unicorn wheel or libunicorn-dev): arm_node is not built (tools/bootstrap.sh installs them)")
    return()
  endif()
  add_library(hil_unicorn INTERFACE)
  target_link_libraries(hil_unicorn INTERFACE PkgConfig::UNICORN)
  message(STATUS "arm_node: Unicorn ${UNICORN_VERSION} from libunicorn-dev (slower, see docs/board.md \"Speed\")")
endif()
# arm_jointio.c models the joint board behind TIM1/ADC1 with the sim node's
# board model (jbm.c), the wiring from the board's joint_board_io.h and the
# motor from the joint profiles (jc_app's jc_profile.c).
add_executable(arm_node arm_node.c arm_mcu.c arm_jointio.c ${CMAKE_SOURCE_DIR}/firmware/hal/joint_board/jbm.c)
target_compile_options(arm_node PRIVATE ${HIL_C_WARNINGS})
target_compile_definitions(arm_node PRIVATE _GNU_SOURCE)
target_include_directories(arm_node PRIVATE ${CMAKE_SOURCE_DIR}/firmware/hal/joint_board
                           ${CMAKE_SOURCE_DIR}/firmware/hal/stm32f4)
target_link_libraries(arm_node PRIVATE sim_node hil_cli hil_proto jc_app hil_unicorn m)
# The same program under the names the heli kind's and the youBot's PIL
# Programs run (the kinds name their executable by program name).
add_custom_command(TARGET arm_node POST_BUILD
  COMMAND ${CMAKE_COMMAND} -E create_symlink arm_node $<TARGET_FILE_DIR:arm_node>/arm_flight
  COMMAND ${CMAKE_COMMAND} -E create_symlink arm_node $<TARGET_FILE_DIR:arm_node>/arm_joint_pil VERBATIM)
