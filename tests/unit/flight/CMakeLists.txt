# Flight controller: codec unit tests (no plant), closed loop with the ODE model (no bus).
add_executable(test_fc_codecs test_fc_codecs.c)
target_compile_options(test_fc_codecs PRIVATE ${HIL_C_WARNINGS})
target_link_libraries(test_fc_codecs PRIVATE flight_ctrl m)
add_test(NAME flight_codecs COMMAND test_fc_codecs)

add_executable(heli_loop heli_loop.c)
target_compile_options(heli_loop PRIVATE ${HIL_C_WARNINGS})
target_link_libraries(heli_loop PRIVATE flight_ctrl plant_core m)
set(_p ${CMAKE_SOURCE_DIR}/plant/params/helicopter.params)
add_executable(test_heli_model test_heli_model.c)
target_compile_options(test_heli_model PRIVATE ${HIL_C_WARNINGS})
target_link_libraries(test_heli_model PRIVATE plant_core m)
add_test(NAME heli_model_closed_form COMMAND test_heli_model ${_p})
set(_e ${CMAKE_SOURCE_DIR}/examples)
add_test(NAME flight_loop_square COMMAND heli_loop --params ${_p} --mission ${_e}/square.fcl --expect success)
add_test(NAME flight_loop_square_gusts_load COMMAND heli_loop --params ${_p} --mission ${_e}/square.fcl
         --opt wind=gusts --opt load=on --expect success)
# navigation sensors lost at 20 s: hover, land upright
add_test(NAME flight_loop_sensor_loss COMMAND heli_loop --params ${_p} --mission ${_e}/square.fcl
         --opt sensor_loss_at_s=20 --duration-s 90 --expect landed)
# host silent from 20 s: finish the command, hover, land
add_test(NAME flight_loop_link_loss COMMAND heli_loop --params ${_p} --mission ${_e}/square.fcl
         --link-loss-at-s 20 --duration-s 90 --expect landed)
# the trajectory log's number formatting (plant/ode_models/fmt_fixed.h) against snprintf
add_executable(test_fmt_fixed test_fmt_fixed.c)
target_compile_options(test_fmt_fixed PRIVATE ${HIL_C_WARNINGS})
target_include_directories(test_fmt_fixed PRIVATE ${CMAKE_SOURCE_DIR}/plant/ode_models)
target_link_libraries(test_fmt_fixed PRIVATE m)
add_test(NAME fmt_fixed COMMAND test_fmt_fixed)
# the %g fields of the trajectory logs (fmt_general, fmt_row_*: youbot_arm.c, service_robot.c)
add_executable(test_fmt_general test_fmt_general.c)
target_compile_options(test_fmt_general PRIVATE ${HIL_C_WARNINGS})
target_include_directories(test_fmt_general PRIVATE ${CMAKE_SOURCE_DIR}/plant/ode_models)
target_link_libraries(test_fmt_general PRIVATE m)
add_test(NAME fmt_general COMMAND test_fmt_general)
