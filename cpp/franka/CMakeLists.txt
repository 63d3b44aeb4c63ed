# libfranka adapter and the teleskill-franka app: built only when libfranka's CMake package is
# found (no registry ships libfranka's headers, so CI cannot build this directory; every
# decision lives in the loop core, tsk_robot_*, which CI tests).
# The loop core's timing harness needs no libfranka: always built.
add_subdirectory(bench)
find_package(Franka QUIET)
if(NOT Franka_FOUND)
  message(STATUS "teleskill: libfranka (find_package(Franka)) not found; cpp/franka is not built")
  return()
endif()
add_library(teleskill_franka STATIC teleskill_franka.cpp)
target_compile_features(teleskill_franka PUBLIC cxx_std_17)
target_include_directories(teleskill_franka PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(teleskill_franka PUBLIC teleskill::teleskill Franka::Franka)
add_executable(teleskill-franka teleskill_franka_app.cpp)
target_link_libraries(teleskill-franka PRIVATE teleskill_franka)
install(TARGETS teleskill-franka RUNTIME DESTINATION bin)
