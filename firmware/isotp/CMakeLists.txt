# ISO-TP (ISO 15765-2) receive/transmit state machines (isotp_), shared by the
# applications that take text over CAN: flight_ctrl (FCL), robot_ctrl (RCL).
# Freestanding; its errno values are hal.h's.
add_library(isotp STATIC isotp.c)
target_include_directories(isotp PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/firmware/hal/include)
target_compile_options(isotp PRIVATE ${HIL_C_WARNINGS} -ffreestanding)
