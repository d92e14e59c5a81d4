# sim_node: the sim node runtime every node main links (sim_node.h), and what
# the application nodes' mains share (sn_app_node.h).
add_library(sim_node STATIC sim_node.c sn_app_node.c)
target_include_directories(sim_node PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(sim_node PRIVATE ${HIL_C_WARNINGS})
target_compile_definitions(sim_node PRIVATE _GNU_SOURCE)
target_link_libraries(sim_node PUBLIC hcan hil_cli hil_proto)
