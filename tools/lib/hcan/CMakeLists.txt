# hcan: one CAN API over SocketCAN and python-can's udp_multicast (hcan.h).
pkg_check_modules(MSGPACK REQUIRED IMPORTED_TARGET msgpack)
add_library(hcan STATIC hcan.c hcan_udp.c hcan_socketcan.c hcan_shm.c hcan_wire.c)
target_include_directories(hcan PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/firmware/hal/include)
target_compile_options(hcan PRIVATE ${HIL_C_WARNINGS})
target_compile_definitions(hcan PRIVATE _GNU_SOURCE)
target_link_libraries(hcan PUBLIC PkgConfig::MSGPACK)
