# Service robot controller (firmware/robot_ctrl): kinematics, RCL parser, the step
# machine on fake joints with the cell of plant/params/service_robot.params.
foreach(t test_rc_kin test_rc_rcl)
  add_executable(${t} ${t}.c)
  target_compile_options(${t} PRIVATE ${HIL_C_WARNINGS})
  target_link_libraries(${t} PRIVATE robot_ctrl m)
endforeach()
add_executable(test_rc_app test_rc_app.c)
target_compile_options(test_rc_app PRIVATE ${HIL_C_WARNINGS})
target_link_libraries(test_rc_app PRIVATE rc_params m)
add_test(NAME robot_kin COMMAND test_rc_kin)
add_test(NAME robot_rcl COMMAND test_rc_rcl)
add_test(NAME robot_app COMMAND test_rc_app ${CMAKE_SOURCE_DIR}/plant/params/service_robot.params)
