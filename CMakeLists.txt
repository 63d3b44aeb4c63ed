# teleskill — CMake entry point for C and C++ users.
# Builds the Rust libraries through cargo and exports teleskill::teleskill (grows with the C ABI issue).
cmake_minimum_required(VERSION 3.16)
project(teleskill VERSION 0.1.0 LANGUAGES C CXX)
