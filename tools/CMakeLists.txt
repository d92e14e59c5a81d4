# C tools over the hcan library: hcan_tool (send/recv/echo/ping, used by the
# transport tests and `hil bench transport`) and lockstep_probe (the bare
# transport limit of a lockstep run's shape; see docs/transport.md). The
# libraries in tools/lib are added by the top level before every user.
foreach(t hcan_tool lockstep_probe)
  add_executable(${t} ${t}.c)
  target_compile_options(${t} PRIVATE ${HIL_C_WARNINGS})
  target_compile_definitions(${t} PRIVATE _GNU_SOURCE)
  target_link_libraries(${t} PRIVATE hcan hil_cli hil_proto)
endforeach()

# The ARM participant (needs libunicorn-dev).
add_subdirectory(arm_node)
