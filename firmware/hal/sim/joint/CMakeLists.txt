# build/bin/joint_ctrl: the joint application on the Linux sim HAL.
if(TARGET hcan AND EXISTS ${CMAKE_SOURCE_DIR}/firmware/joint_ctrl/CMakeLists.txt)
  add_executable(joint_ctrl joint_main.c jbm.c nvm_file.c)
  target_include_directories(joint_ctrl PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(joint_ctrl PRIVATE jc_app hcan hil_proto m)
  target_compile_options(joint_ctrl PRIVATE ${HIL_C_WARNINGS})
  target_compile_definitions(joint_ctrl PRIVATE _GNU_SOURCE)
endif()

# build/bin/jc_bench: per-tick cost of the application (hil bench firmware).
if(EXISTS ${CMAKE_SOURCE_DIR}/firmware/joint_ctrl/CMakeLists.txt)
  add_executable(jc_bench jc_bench.c jbm.c)
  target_include_directories(jc_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(jc_bench PRIVATE jc_app m)
  target_compile_options(jc_bench PRIVATE ${HIL_C_WARNINGS})
  target_compile_definitions(jc_bench PRIVATE _GNU_SOURCE)
endif()
