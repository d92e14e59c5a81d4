# build/bin/robot_ctrl: the service robot's cell controller on the Linux sim HAL.
# rc_params: the cell's parameter file read with the plant's own reader
# (plant/params.c, the same source the plant links) into the app's
# rc_config_t (also used by tests/unit/robot).
add_library(rc_params STATIC rc_params.c ${CMAKE_SOURCE_DIR}/plant/params.c)
target_include_directories(rc_params PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} PRIVATE ${CMAKE_SOURCE_DIR}/plant)
target_link_libraries(rc_params PUBLIC robot_ctrl hil_cli m)
target_compile_options(rc_params PRIVATE ${HIL_C_WARNINGS})
target_compile_definitions(rc_params PRIVATE _GNU_SOURCE)

add_executable(robot_ctrl_node robot_main.c)
set_target_properties(robot_ctrl_node PROPERTIES OUTPUT_NAME robot_ctrl)
target_link_libraries(robot_ctrl_node PRIVATE rc_params sim_node)
target_compile_options(robot_ctrl_node PRIVATE ${HIL_C_WARNINGS})
target_compile_definitions(robot_ctrl_node PRIVATE _GNU_SOURCE)
