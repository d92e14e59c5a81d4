# Linux sim HAL. hcan: the host CAN library (socketcan + udp_multicast),
# shared by node mains, the plant and tools.
pkg_check_modules(MSGPACK REQUIRED IMPORTED_TARGET msgpack)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/hcan.c)
  add_library(hcan STATIC hcan.c)
  target_include_directories(hcan PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/firmware/hal/include)
  target_compile_options(hcan PRIVATE ${HIL_C_WARNINGS})
  target_compile_definitions(hcan PRIVATE _GNU_SOURCE)
  target_link_libraries(hcan PUBLIC PkgConfig::MSGPACK)
endif()
# Node mains and board models: one subdirectory per application.
foreach(sub joint flight)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()
