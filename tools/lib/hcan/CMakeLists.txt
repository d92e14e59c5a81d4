# hcan: one CAN API over SocketCAN, python-can's udp_multicast and shm ports (hcan.h).
pkg_check_modules(MSGPACK REQUIRED IMPORTED_TARGET msgpack)
set(HCAN_SOURCES hcan.c hcan_udp.c hcan_socketcan.c hcan_shm.c hcan_wire.c)
add_library(hcan STATIC ${HCAN_SOURCES})
target_include_directories(hcan PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/firmware/hal/include)
target_compile_options(hcan PRIVATE ${HIL_C_WARNINGS})
target_compile_definitions(hcan PRIVATE _GNU_SOURCE)
target_link_libraries(hcan PUBLIC PkgConfig::MSGPACK)
# The same code as a shared library for the Python host's ctypes binding
# (hil_bridge/shm.py): build/lib/libhcan.so.
add_library(hcan_shared SHARED ${HCAN_SOURCES})
set_target_properties(hcan_shared PROPERTIES OUTPUT_NAME hcan
                      LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
target_include_directories(hcan_shared PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/firmware/hal/include)
target_compile_options(hcan_shared PRIVATE ${HIL_C_WARNINGS})
target_compile_definitions(hcan_shared PRIVATE _GNU_SOURCE)
target_link_libraries(hcan_shared PRIVATE PkgConfig::MSGPACK)
