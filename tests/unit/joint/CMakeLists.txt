# joint_ctrl application against a fake HAL + the board model.
add_executable(test_jc test_jc.c ${CMAKE_SOURCE_DIR}/firmware/hal/joint_board/jbm.c)
target_include_directories(test_jc PRIVATE ${CMAKE_SOURCE_DIR}/firmware/hal/joint_board)
target_link_libraries(test_jc PRIVATE jc_app m)
target_compile_options(test_jc PRIVATE ${HIL_C_WARNINGS})
add_test(NAME joint_app COMMAND test_jc)

# Joint profiles: lookup, factory columns, ids, and the service robot's
# columns against the parameter file they are derived from.
add_executable(test_jc_profile test_jc_profile.c ${CMAKE_SOURCE_DIR}/plant/params.c)
target_include_directories(test_jc_profile PRIVATE ${CMAKE_SOURCE_DIR}/plant)
target_link_libraries(test_jc_profile PRIVATE jc_app m)
target_compile_options(test_jc_profile PRIVATE ${HIL_C_WARNINGS})
add_test(NAME joint_profiles COMMAND test_jc_profile ${CMAKE_SOURCE_DIR}/plant/params/service_robot.params)
# A bad profile name: exit 2 and one line naming it (and the known ones).
add_test(NAME joint_ctrl_bad_profile
         COMMAND sh -c "out=$($0 --profile puma.j9 2>&1 >/dev/null); rc=$?; echo \"$out\"; test $rc -eq 2 && test $(echo \"$out\" | wc -l) -eq 1 && echo \"$out\" | grep -q '^joint_ctrl: error: --profile puma.j9: unknown joint profile (known: youbot.j1, .*platform.y)$'"
                 $<TARGET_FILE:joint_ctrl>)
