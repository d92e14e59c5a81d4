# Service robot cell controller (freestanding C11, no heap; single-precision
# float on the STM32F407's FPU, no double, no libm: rc_math.c). -fno-math-errno
# lets __builtin_sqrtf be the FPU's square root instead of a libm call.
# Its ISO-TP is firmware/isotp's, its TMCL numbers joint_ctrl's (jc_tmcl.h,
# jc_params.h, jc.h status bits: headers only), its errno values hal.h's.
add_library(robot_ctrl STATIC rc_math.c rc_kin.c rc_rcl.c rc_app.c)
target_include_directories(robot_ctrl PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/firmware/hal/include
                           PRIVATE ${CMAKE_SOURCE_DIR}/firmware/joint_ctrl ${CMAKE_SOURCE_DIR}/firmware/core)
target_compile_options(robot_ctrl PRIVATE ${HIL_C_WARNINGS} -ffreestanding -fno-math-errno -Wdouble-promotion
                       -fsingle-precision-constant)
target_link_libraries(robot_ctrl PUBLIC hil_proto isotp)
