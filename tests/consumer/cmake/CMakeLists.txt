# A downstream project using the *installed* teleskill package.
cmake_minimum_required(VERSION 3.16)
project(teleskill_consumer LANGUAGES C CXX)
find_package(teleskill 0.1 CONFIG REQUIRED)
add_executable(consumer_shared main.cpp)
target_compile_features(consumer_shared PRIVATE cxx_std_17)
# lcm-gen's C++ types of teleskill's messages, installed with the package
target_link_libraries(consumer_shared PRIVATE teleskill::teleskill teleskill::lcmtypes_cpp)
add_executable(consumer_static main.cpp)
target_compile_features(consumer_static PRIVATE cxx_std_17)
target_link_libraries(consumer_static PRIVATE teleskill::teleskill_static teleskill::lcmtypes_cpp)
