# teleskill — CMake package for C and C++ users.
#
# Builds the Rust C ABI (rust/teleskill-ffi) through cargo and exposes
#   teleskill::teleskill          shared library + C header + C++17 Eigen wrapper
#   teleskill::teleskill_static   static library (link only ONE Rust static library per binary:
#                                 two would bring two copies of Rust's std and clash)
# Installs headers, libraries, teleskillConfig.cmake (+ version file) and teleskill.pc.
cmake_minimum_required(VERSION 3.16)
project(teleskill VERSION 0.1.0 LANGUAGES C CXX)

option(TELESKILL_BUILD_TESTS "Build and register the C/C++ tests" ON)
option(TELESKILL_BUILD_EXAMPLES "Build the C/C++ examples" ON)
option(TELESKILL_BUILD_DRIVERS "Build the device drivers (cpp/franka, cpp/haptics, cpp/spacemouse) and the HD device simulator" ON)
# In CI (environment CI set, as CI services do) a peer test or adapter whose dependency is
# missing is a configure error, never a quietly dropped target; scripts/test-cmake.sh also turns
# this on. Locally it defaults to OFF: missing optional peers are then reported and skipped.
if(DEFINED ENV{CI} AND NOT "$ENV{CI}" MATCHES "^(|0|[Ff][Aa][Ll][Ss][Ee]|[Nn][Oo]|[Oo][Ff][Ff])$")
  set(_require_peers_default ON)
else()
  set(_require_peers_default OFF)
endif()
option(TELESKILL_REQUIRE_PEERS "Fail at configure time when a peer test or optional adapter cannot be built" ${_require_peers_default})
# Reports a missing optional dependency: FATAL_ERROR when TELESKILL_REQUIRE_PEERS, else a WARNING.
function(teleskill_optional_missing what)
  if(TELESKILL_REQUIRE_PEERS)
    message(FATAL_ERROR "teleskill: ${what} (TELESKILL_REQUIRE_PEERS is ON: install it with scripts/install-deps.sh, or configure with -DTELESKILL_REQUIRE_PEERS=OFF to skip it)")
  else()
    message(WARNING "teleskill: ${what}; skipped because TELESKILL_REQUIRE_PEERS is OFF")
  endif()
endfunction()

include(GNUInstallDirs)
find_program(CARGO cargo REQUIRED)

set(TELESKILL_ABI_VERSION "${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR}")
set(TELESKILL_CARGO_TARGET_DIR "${CMAKE_CURRENT_SOURCE_DIR}/target" CACHE PATH "cargo target directory")
set(_cargo_out "${TELESKILL_CARGO_TARGET_DIR}/release")
set(_lib_dir "${CMAKE_CURRENT_BINARY_DIR}/lib")
set(_so_real "${_lib_dir}/libteleskill.so.${PROJECT_VERSION}")
set(_so_abi "libteleskill.so.${TELESKILL_ABI_VERSION}")
set(_a "${_lib_dir}/libteleskill.a")

# cargo names the files after the crate's lib target (teleskill_ffi, distinct from the core
# crate `teleskill` so their rlibs do not collide); the SONAME set in build.rs is libteleskill.
# A custom target always runs: cargo decides what is stale (it is incremental), and the
# copies below refresh the libraries CMake links. The whole workspace is built, as
# scripts/test.sh does: `-p teleskill-ffi` alone unifies the dependencies' features differently
# (tract's above all), so it would rebuild them and replace the library the other tests use.
add_custom_target(teleskill_cargo ALL
  COMMAND ${CMAKE_COMMAND} -E env CARGO_TARGET_DIR=${TELESKILL_CARGO_TARGET_DIR}
          ${CARGO} build --release --workspace --manifest-path ${CMAKE_CURRENT_SOURCE_DIR}/Cargo.toml
  COMMAND ${CMAKE_COMMAND} -E make_directory "${_lib_dir}"
  COMMAND ${CMAKE_COMMAND} -E copy "${_cargo_out}/libteleskill_ffi.so" "${_so_real}"
  COMMAND ${CMAKE_COMMAND} -E copy "${_cargo_out}/libteleskill_ffi.a" "${_a}"
  COMMAND ${CMAKE_COMMAND} -E create_symlink "libteleskill.so.${PROJECT_VERSION}" "${_lib_dir}/${_so_abi}"
  COMMAND ${CMAKE_COMMAND} -E create_symlink "${_so_abi}" "${_lib_dir}/libteleskill.so"
  BYPRODUCTS "${_so_real}" "${_a}"
  WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}"
  COMMENT "cargo build --workspace (the C ABI: teleskill-ffi)"
  USES_TERMINAL
  VERBATIM)

set(_include_dir "${CMAKE_CURRENT_SOURCE_DIR}/include")
find_package(Eigen3 3.3 NO_MODULE)

add_library(teleskill SHARED IMPORTED GLOBAL)
set_target_properties(teleskill PROPERTIES
  IMPORTED_LOCATION "${_so_real}"
  IMPORTED_SONAME "${_so_abi}"
  INTERFACE_INCLUDE_DIRECTORIES "${_include_dir}")
add_library(teleskill_static STATIC IMPORTED GLOBAL)
set_target_properties(teleskill_static PROPERTIES
  IMPORTED_LOCATION "${_a}"
  INTERFACE_INCLUDE_DIRECTORIES "${_include_dir}"
  # liblcm (bundled in the archive) needs GLib at run time, by its runtime name (no -dev package)
  INTERFACE_LINK_LIBRARIES "pthread;dl;m;-l:libglib-2.0.so.0")
if(TARGET Eigen3::Eigen)
  set_property(TARGET teleskill APPEND PROPERTY INTERFACE_LINK_LIBRARIES Eigen3::Eigen)
  set_property(TARGET teleskill_static APPEND PROPERTY INTERFACE_LINK_LIBRARIES Eigen3::Eigen)
endif()
add_dependencies(teleskill teleskill_cargo)
add_dependencies(teleskill_static teleskill_cargo)
add_library(teleskill::teleskill ALIAS teleskill)
add_library(teleskill::teleskill_static ALIAS teleskill_static)

# lcm-gen's C/C++ types of lcm_types/ (lcm_wrap_types from LCM's CMake package), installed with the package
include(cmake/teleskill_lcm_types.cmake)

# ---- install ---------------------------------------------------------------------------
install(FILES "${_so_real}" "${_lib_dir}/${_so_abi}" "${_lib_dir}/libteleskill.so" "${_a}"
        DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/teleskill DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h" PATTERN "*.hpp")
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/teleskillConfig.cmake.in "${CMAKE_CURRENT_BINARY_DIR}/teleskillConfig.cmake"
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/teleskill
  PATH_VARS CMAKE_INSTALL_INCLUDEDIR CMAKE_INSTALL_LIBDIR)
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/teleskillConfigVersion.cmake"
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/teleskillConfig.cmake" "${CMAKE_CURRENT_BINARY_DIR}/teleskillConfigVersion.cmake"
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/teleskill)
# the .pc file lives in <prefix>/<libdir>/pkgconfig: its prefix is that many directories up
file(RELATIVE_PATH TELESKILL_PC_PREFIX_FROM_PCDIR "/prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/prefix")
configure_file(cmake/teleskill.pc.in "${CMAKE_CURRENT_BINARY_DIR}/teleskill.pc" @ONLY)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/teleskill.pc" DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

# ---- tests and examples ----------------------------------------------------------------
if(TELESKILL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/c)
  add_subdirectory(tests/cpp)
endif()
if(TELESKILL_BUILD_EXAMPLES)
  add_subdirectory(cpp/examples)
endif()
add_subdirectory(cpp/opencv)
if(TELESKILL_BUILD_DRIVERS)
  add_subdirectory(cpp/franka)      # libfranka adapter + teleskill-franka (when libfranka is found)
  add_subdirectory(cpp/haptics)     # HD device simulator + Touch driver (real SDK when found)
  add_subdirectory(cpp/spacemouse)  # SpaceMouse leader (libspnav when found)
endif()
