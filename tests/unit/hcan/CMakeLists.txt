# hcan: channel parser, derivation and the udp_multicast codec (no sockets).
add_executable(test_hcan test_hcan.c)
target_compile_options(test_hcan PRIVATE ${HIL_C_WARNINGS})
target_compile_definitions(test_hcan PRIVATE _GNU_SOURCE)
target_link_libraries(test_hcan PRIVATE hcan)
add_test(NAME hcan_unit COMMAND test_hcan)
# batched ports over real sockets: udp_multicast only inside the private netns
add_test(NAME hcan_batch_sockets
         COMMAND ${CMAKE_SOURCE_DIR}/tools/in_netns $<TARGET_FILE:test_hcan> --sockets)
set_tests_properties(hcan_batch_sockets PROPERTIES TIMEOUT 30)
# the one corpus of datagram rules the Python host is held to as well
add_executable(hcan_wire_rules wire_rules.c)
target_compile_options(hcan_wire_rules PRIVATE ${HIL_C_WARNINGS})
target_link_libraries(hcan_wire_rules PRIVATE hcan)
add_test(NAME hcan_wire_rules
         COMMAND hcan_wire_rules ${CMAKE_SOURCE_DIR}/tests/fuzz/corpus/wire_rules.txt)
# shm ports: rings, doorbells, stale and dead plants (/dev/shm, no network)
add_executable(test_hcan_shm test_hcan_shm.c)
target_compile_options(test_hcan_shm PRIVATE ${HIL_C_WARNINGS})
target_compile_definitions(test_hcan_shm PRIVATE _GNU_SOURCE)
target_link_libraries(test_hcan_shm PRIVATE hcan)
add_test(NAME hcan_shm COMMAND test_hcan_shm)
set_tests_properties(hcan_shm PROPERTIES TIMEOUT 30)
