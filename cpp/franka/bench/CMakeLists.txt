# The loop core's 1 kHz timing harness (SCHED_FIFO where permitted, else it says so and falls
# back). Needs no libfranka, so it is always built; the 60 s measurement is run by hand
# (BENCHMARKS.md), ctest runs a 2 s smoke pass only.
if(NOT TARGET Eigen3::Eigen)
  teleskill_optional_missing("Eigen3 not found: the robot loop timing harness (bench_robot_loop_rt) cannot be built")
  return()
endif()
add_executable(bench_robot_loop_rt robot_loop_rt.cpp)
target_compile_features(bench_robot_loop_rt PRIVATE cxx_std_17)
target_link_libraries(bench_robot_loop_rt PRIVATE teleskill::teleskill Eigen3::Eigen)
if(TELESKILL_BUILD_TESTS)
  add_test(NAME bench_robot_loop_rt_smoke COMMAND bench_robot_loop_rt --seconds 2 --no-burner)
endif()
