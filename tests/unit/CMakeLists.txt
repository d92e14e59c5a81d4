# C unit tests, one subdirectory per area (core, joint, hcan, flight, faults, robot; the board's are in tests/board).
# Every test's assertions: check.h here.
include_directories(${CMAKE_CURRENT_SOURCE_DIR})
foreach(d core joint hcan flight faults robot)
  add_subdirectory(${d})
endforeach()
