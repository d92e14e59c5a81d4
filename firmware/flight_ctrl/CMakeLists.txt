# Flight controller application (freestanding: no OS headers, no heap, no float at run time).
# Its Q16.16 arithmetic is the core's (fx_q16), its ISO-TP firmware/isotp's, its errno values hal.h's.
add_library(flight_ctrl STATIC fc_fcl.c fc_ctrl.c fc_app.c)
target_include_directories(flight_ctrl PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/firmware/hal/include)
target_compile_options(flight_ctrl PRIVATE ${HIL_C_WARNINGS} -ffreestanding)
target_link_libraries(flight_ctrl PUBLIC fx_core hil_proto isotp)
