# Unit tests of the hub's fault engine (plant/faults.c), built standalone so
# they do not depend on the rest of the plant.
add_executable(test_faults test_faults.c ${CMAKE_SOURCE_DIR}/plant/faults.c)
target_include_directories(test_faults PRIVATE ${CMAKE_SOURCE_DIR}/plant
  ${CMAKE_SOURCE_DIR}/firmware/hal/include)
target_compile_definitions(test_faults PRIVATE _GNU_SOURCE)
target_compile_options(test_faults PRIVATE ${HIL_C_WARNINGS})
target_link_libraries(test_faults PRIVATE m)
add_test(NAME faults_engine COMMAND test_faults)

# flt_check FILE: the loader as a command, for the Python tests.
add_executable(flt_check flt_check.c ${CMAKE_SOURCE_DIR}/plant/faults.c)
target_include_directories(flt_check PRIVATE ${CMAKE_SOURCE_DIR}/plant
  ${CMAKE_SOURCE_DIR}/firmware/hal/include)
target_compile_definitions(flt_check PRIVATE _GNU_SOURCE)
target_compile_options(flt_check PRIVATE ${HIL_C_WARNINGS})
target_link_libraries(flt_check PRIVATE m)
