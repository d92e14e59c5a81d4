# The plant: bus hub + lockstep clock + ODE models, one executable (build/bin/plant).
# A model is its file in ode_models/ plus one line in ode_models/registry.c.
pkg_check_modules(ODE REQUIRED IMPORTED_TARGET ode)
file(GLOB PLANT_CORE_SRCS CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/params.c
  ${CMAKE_CURRENT_SOURCE_DIR}/faults.c
  ${CMAKE_CURRENT_SOURCE_DIR}/hub/*.c
  ${CMAKE_CURRENT_SOURCE_DIR}/ode_models/*.c
  ${CMAKE_CURRENT_SOURCE_DIR}/ode_models/*.cpp)
add_library(plant_core STATIC ${PLANT_CORE_SRCS})
target_include_directories(plant_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
  ${CMAKE_CURRENT_SOURCE_DIR}/ode_models ${CMAKE_CURRENT_SOURCE_DIR}/hub
  ${CMAKE_SOURCE_DIR}/firmware/hal/include)
target_compile_definitions(plant_core PUBLIC _GNU_SOURCE)
target_compile_options(plant_core PRIVATE $<$<COMPILE_LANGUAGE:C>:${HIL_C_WARNINGS}>)
target_link_libraries(plant_core PUBLIC hil_proto hcan PkgConfig::ODE m)

add_executable(plant main.c)
target_compile_options(plant PRIVATE ${HIL_C_WARNINGS})
target_link_libraries(plant PRIVATE plant_core hil_cli)

# Helper programs (validation probes, echo participant): one executable per file.
file(GLOB PLANT_TOOLS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tools/*.c)
foreach(src ${PLANT_TOOLS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_compile_options(${name} PRIVATE ${HIL_C_WARNINGS})
  target_link_libraries(${name} PRIVATE plant_core hil_cli)
endforeach()
# the validation probes' shared part (tools/lib/probe.c: command line, JSON
# vectors, the acceleration and gravity queries)
foreach(probe arm_probe robot_probe)
  target_sources(${probe} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/tools/lib/probe.c)
  target_include_directories(${probe} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/tools/lib)
endforeach()
# robot_loop: the service robot's joints in closed loop in one process (the
# joint application and board model against the model; no bus).
target_sources(robot_loop PRIVATE ${CMAKE_SOURCE_DIR}/firmware/hal/joint_board/jbm.c)
target_include_directories(robot_loop PRIVATE ${CMAKE_SOURCE_DIR}/firmware/hal/joint_board)
target_link_libraries(robot_loop PRIVATE jc_app)
