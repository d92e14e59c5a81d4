# STM32F4 board build: entered from the top-level CMakeLists.txt when the
# toolchain file cmake/arm-none-eabi.cmake sets HIL_TARGET=stm32f4.
# The applications and the core come from their own CMakeLists (the same
# source lists as the sim build); this directory adds the board HAL, the
# node mains and the golden-vector image. Images land in build/arm/.
cmake_minimum_required(VERSION 3.20)

set(BOARD_DIR ${CMAKE_CURRENT_SOURCE_DIR})
set(BOARD_OUT ${CMAKE_BINARY_DIR})
set(BOARD_LD ${BOARD_DIR}/stm32f407.ld)

# Per-function stack frames and call graphs for the reports (also for the
# application subtrees added below).
add_compile_options(-fstack-usage -fcallgraph-info=su)

# The application and core subtrees, exactly as the host build adds them.
foreach(dir firmware/proto firmware/core firmware/isotp firmware/joint_ctrl firmware/flight_ctrl
            firmware/robot_ctrl)
  add_subdirectory(${CMAKE_SOURCE_DIR}/${dir} ${CMAKE_BINARY_DIR}/${dir})
endforeach()
# Static position-dependent code on the board (the host build makes some of
# these PIC for ctypes).
set_target_properties(fx_core hil_proto isotp jc_app flight_ctrl robot_ctrl PROPERTIES
                      POSITION_INDEPENDENT_CODE OFF)

add_library(board_hal STATIC board.c bxcan.c flash_nvm.c iwdg.c)
target_include_directories(board_hal PUBLIC ${BOARD_DIR} ${CMAKE_SOURCE_DIR}/firmware/hal/include)
target_compile_options(board_hal PRIVATE ${HIL_C_WARNINGS})

add_library(board_startup OBJECT startup.c)
target_include_directories(board_startup PRIVATE ${BOARD_DIR})
target_compile_options(board_startup PRIVATE ${HIL_C_WARNINGS})

set(BOARD_ELFS "")
# board_image(NAME SOURCES... LIBS ...): target board_NAME, image
# NAME.elf/.bin/.hex/.map in build/arm (the app libraries own the plain names).
function(board_image name)
  cmake_parse_arguments(BI "" "" "SOURCES;LIBS" ${ARGN})
  set(tgt board_${name})
  add_executable(${tgt} ${BI_SOURCES} $<TARGET_OBJECTS:board_startup>)
  set_target_properties(${tgt} PROPERTIES OUTPUT_NAME ${name} SUFFIX ".elf"
                        RUNTIME_OUTPUT_DIRECTORY ${BOARD_OUT} LINK_DEPENDS ${BOARD_LD})
  target_compile_options(${tgt} PRIVATE ${HIL_C_WARNINGS})
  target_link_libraries(${tgt} PRIVATE ${BI_LIBS})
  target_link_options(${tgt} PRIVATE -T${BOARD_LD} -nostartfiles -Wl,-Map=${BOARD_OUT}/${name}.map
                      -Wl,--print-memory-usage)
  add_custom_command(TARGET ${tgt} POST_BUILD
    COMMAND ${CMAKE_OBJCOPY} -O binary --gap-fill 0xFF $<TARGET_FILE:${tgt}> ${BOARD_OUT}/${name}.bin
    COMMAND ${CMAKE_OBJCOPY} -O ihex $<TARGET_FILE:${tgt}> ${BOARD_OUT}/${name}.hex
    VERBATIM)
  set(BOARD_ELFS ${BOARD_ELFS} ${BOARD_OUT}/${name}.elf PARENT_SCOPE)
  set(BOARD_IMAGE_TARGETS ${BOARD_IMAGE_TARGETS} ${tgt} PARENT_SCOPE)
endfunction()

# ---- joint_ctrl ----
# Link exactly what the sim executables link (their libraries bring their
# own dependencies): the same-sources check compares the compiled sets.
set(JOINT_LIBS board_hal jc_app hil_proto)
# joint_ctrl.elf: the real joint board (main_joint.c: TIM1 PWM, ADC current
# sense, TIM2 encoder, halls). joint_ctrl_pil.elf: processor-in-the-loop, the
# sensors over CAN and the joint board model the sim node runs in the image
# (same source).
set(HIL_BOARD_JOINT 1 CACHE STRING "Joint number (1..5) of the joint_ctrl board images")
set(JBM_DIR ${CMAKE_SOURCE_DIR}/firmware/hal/joint_board)
add_library(board_jointio STATIC tim_pwm3.c tim_enc.c adc_inj.c)
target_include_directories(board_jointio PUBLIC ${BOARD_DIR})
target_compile_options(board_jointio PRIVATE ${HIL_C_WARNINGS})
board_image(joint_ctrl SOURCES main_joint.c joint_common.c LIBS ${JOINT_LIBS} board_jointio)
target_compile_definitions(board_joint_ctrl PRIVATE JOINT_NODE_ID=${HIL_BOARD_JOINT})
board_image(joint_ctrl_pil SOURCES main_joint_pil.c joint_common.c ${JBM_DIR}/jbm.c LIBS ${JOINT_LIBS} m)
target_include_directories(board_joint_ctrl_pil PRIVATE ${JBM_DIR})
target_compile_definitions(board_joint_ctrl_pil PRIVATE JOINT_NODE_ID=${HIL_BOARD_JOINT})

# ---- flight_ctrl ----
set(FLIGHT_LIBS board_hal flight_ctrl)
board_image(flight_ctrl SOURCES main_flight.c LIBS ${FLIGHT_LIBS})

# ---- robot_ctrl (the service robot's cell controller: float on the FPU; its
#      configuration compiled in, generated from the cell's parameter file) ----
set(ROBOT_LIBS board_hal robot_ctrl)
board_image(robot_ctrl SOURCES main_robot.c robot_config.c LIBS ${ROBOT_LIBS})

# ---- golden-vector image for qemu (netduinoplus2), same sources as the
#      host runner tests/board/qemu ----
set(VEC_DIR ${CMAKE_SOURCE_DIR}/tests/board/qemu)
board_image(board_vectors SOURCES ${VEC_DIR}/vectors.c ${VEC_DIR}/main_qemu.c semihost.c
            LIBS ${JOINT_LIBS} ${FLIGHT_LIBS} fx_core)
target_include_directories(board_board_vectors PRIVATE ${VEC_DIR} ${BOARD_DIR})

# Size and stack-usage reports (build/arm/size_report.txt, stack_usage.txt:
# every frame; stack_worst.txt: worst-case depth per image from the call
# graphs).
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_custom_target(board_reports ALL
  COMMAND ${CMAKE_COMMAND} -DBIN=${BOARD_OUT} -DSIZE=${CMAKE_SIZE} "-DELFS=${BOARD_ELFS}"
          -P ${BOARD_DIR}/report.cmake
  COMMAND ${Python3_EXECUTABLE} ${BOARD_DIR}/stack_report.py ${CMAKE_BINARY_DIR}
          ${BOARD_OUT}/stack_worst.txt 4096 ${BOARD_ELFS}   # 4096: _stack_size in stm32f407.ld
  COMMAND ${CMAKE_COMMAND} -E echo "board images (${BOARD_OUT}): size_report.txt stack_usage.txt stack_worst.txt"
  COMMAND ${CMAKE_SIZE} -B ${BOARD_ELFS}
  COMMAND grep "^image" ${BOARD_OUT}/stack_worst.txt
  DEPENDS ${BOARD_IMAGE_TARGETS} ${BOARD_DIR}/stack_report.py
  BYPRODUCTS ${BOARD_OUT}/size_report.txt ${BOARD_OUT}/stack_usage.txt ${BOARD_OUT}/stack_worst.txt
  COMMENT "Board size and stack reports"
  VERBATIM)
