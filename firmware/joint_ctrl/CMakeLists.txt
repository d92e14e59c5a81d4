# firmware/joint_ctrl: the youBot joint application (jc_): jc.c the joint,
# jc_dispatch.c what frames do, jc_tmcl.c the pure wire codec (on the
# generated DBC codec, hil_proto), jc_params.c, jc_profile.c (which joint:
# data), jc_store.c. Freestanding,
# against hal.h only.
add_library(jc_app STATIC jc.c jc_dispatch.c jc_params.c jc_profile.c jc_tmcl.c jc_store.c)
target_include_directories(jc_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/firmware/hal/include)
target_link_libraries(jc_app PUBLIC fx_core hil_proto)
target_compile_options(jc_app PRIVATE ${HIL_C_WARNINGS})
set_target_properties(jc_app PROPERTIES POSITION_INDEPENDENT_CODE ON)
