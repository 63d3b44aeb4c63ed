# A C-only downstream project: uses the installed package without Eigen (teleskill_C_ONLY).
cmake_minimum_required(VERSION 3.16)
project(teleskill_c_consumer LANGUAGES C)
set(teleskill_C_ONLY ON)
find_package(teleskill 0.1 CONFIG REQUIRED)
add_executable(consumer_c ../pkgconfig/main.c)
target_link_libraries(consumer_c PRIVATE teleskill::teleskill)
