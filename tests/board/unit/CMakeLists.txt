# Board port tests on the host: bxCAN and flash drivers against register-
# level models, the store's power-loss cases over the flash driver, and the
# host half of the golden-vector runner (tests/board/qemu; the board half is
# build/arm/board_vectors.elf, compared by tests/board/test_board.py).
set(BOARD_SRC ${CMAKE_SOURCE_DIR}/firmware/hal/stm32f4)
set(BOARD_INC ${CMAKE_CURRENT_SOURCE_DIR} ${BOARD_SRC} ${CMAKE_SOURCE_DIR}/firmware/hal/include)

add_executable(test_board_bxcan test_bxcan.c fake_bxcan.c ${BOARD_SRC}/bxcan.c)
target_include_directories(test_board_bxcan PRIVATE ${BOARD_INC})
target_compile_options(test_board_bxcan PRIVATE ${HIL_C_WARNINGS})
add_test(NAME board_bxcan COMMAND test_board_bxcan)
set_tests_properties(board_bxcan PROPERTIES TIMEOUT 30)

add_executable(test_board_iwdg test_iwdg.c ${BOARD_SRC}/iwdg.c)
target_include_directories(test_board_iwdg PRIVATE ${BOARD_INC})
target_compile_options(test_board_iwdg PRIVATE ${HIL_C_WARNINGS})
add_test(NAME board_iwdg COMMAND test_board_iwdg)
set_tests_properties(board_iwdg PROPERTIES TIMEOUT 30)

set(JC_STORE_SRC ${CMAKE_SOURCE_DIR}/firmware/joint_ctrl/jc_store.c)
add_executable(test_board_flash test_flash_nvm.c fake_flash.c ${BOARD_SRC}/flash_nvm.c ${JC_STORE_SRC})
target_include_directories(test_board_flash PRIVATE ${BOARD_INC} ${CMAKE_SOURCE_DIR}/firmware/joint_ctrl)
target_compile_options(test_board_flash PRIVATE ${HIL_C_WARNINGS})
target_link_libraries(test_board_flash PRIVATE fx_core)
add_test(NAME board_flash COMMAND test_board_flash)
set_tests_properties(board_flash PROPERTIES TIMEOUT 60)

# Host golden-vector runner: the same vectors.c as the board image.
set(VEC_DIR ${CMAKE_SOURCE_DIR}/tests/board/qemu)
add_executable(board_vectors ${VEC_DIR}/vectors.c ${VEC_DIR}/main_host.c)
target_include_directories(board_vectors PRIVATE ${VEC_DIR})
target_compile_options(board_vectors PRIVATE ${HIL_C_WARNINGS})
target_link_libraries(board_vectors PRIVATE fx_core jc_app flight_ctrl)

# The joint board's drivers (TIM1 PWM, TIM2 encoder, ADC1 injected) on RAM
# register blocks, and the emulator's model of those blocks with the board
# model behind them (tools/arm_node/arm_jointio.c, jbm.c).
add_executable(test_board_jointio test_jointio.c ${BOARD_SRC}/tim_pwm3.c ${BOARD_SRC}/tim_enc.c
               ${BOARD_SRC}/adc_inj.c ${CMAKE_SOURCE_DIR}/tools/arm_node/arm_jointio.c
               ${CMAKE_SOURCE_DIR}/firmware/hal/joint_board/jbm.c)
target_include_directories(test_board_jointio PRIVATE ${BOARD_INC} ${CMAKE_SOURCE_DIR}/tools/arm_node
                           ${CMAKE_SOURCE_DIR}/firmware/hal/joint_board)
target_compile_options(test_board_jointio PRIVATE ${HIL_C_WARNINGS})
target_link_libraries(test_board_jointio PRIVATE m)
add_test(NAME board_jointio COMMAND test_board_jointio)
set_tests_properties(board_jointio PROPERTIES TIMEOUT 30)
