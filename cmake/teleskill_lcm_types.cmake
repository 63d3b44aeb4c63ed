# lcm-gen's C and C++ bindings of lcm_types/*.lcm, generated at build time with `lcm_wrap_types`
# from LCM's own CMake package (the pip `lcm` wheel ships it at <site-packages>/lib/lcm/cmake), and
# installed with the teleskill package so existing C/C++ lab code includes them unchanged:
#   C++: #include <teleskill/robot_state_t.hpp>      target teleskill::lcmtypes_cpp (header-only)
#   C:   #include <lcmtypes/teleskill_robot_state_t.h> target teleskill::lcmtypes_c (encode/decode,
#        generated with --c-no-pubsub, so it needs no liblcm: publish the bytes with your own lcm_t)
# Both need LCM's lcm/lcm_coretypes.h (target lcm-coretypes of LCM's package).
#
# lcm's package is found with find_package(lcm CONFIG) (set lcm_DIR, or CMAKE_PREFIX_PATH), else
# next to the Python `lcm` module the wheel installs.
set(TELESKILL_HAVE_LCMTYPES OFF)
if(NOT lcm_FOUND)
  find_package(lcm CONFIG QUIET)
endif()
if(NOT lcm_FOUND)
  find_package(Python3 COMPONENTS Interpreter QUIET)
  if(Python3_Interpreter_FOUND)
    execute_process(COMMAND ${Python3_EXECUTABLE} -c
      "import lcm, os; print(os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(lcm.__file__))), 'lib', 'lcm', 'cmake'))"
      OUTPUT_VARIABLE _tsk_lcm_dir OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE _tsk_lcm_rc)
    if(_tsk_lcm_rc EQUAL 0 AND EXISTS "${_tsk_lcm_dir}/lcmConfig.cmake")
      find_package(lcm CONFIG QUIET PATHS "${_tsk_lcm_dir}" NO_DEFAULT_PATH)
    endif()
  endif()
endif()

if(lcm_FOUND AND TARGET lcm-gen AND TARGET lcm-coretypes)
  include(${LCM_USE_FILE})
  file(GLOB _tsk_lcm_files "${CMAKE_CURRENT_SOURCE_DIR}/lcm_types/*.lcm")
  list(SORT _tsk_lcm_files)
  set(_tsk_lcm_out "${CMAKE_CURRENT_BINARY_DIR}/lcmtypes")
  file(MAKE_DIRECTORY "${_tsk_lcm_out}/c/lcmtypes" "${_tsk_lcm_out}/cpp")
  lcm_wrap_types(C_HEADERS _tsk_lcm_c_headers C_SOURCES _tsk_lcm_c_sources C_INCLUDE lcmtypes C_NOPUBSUB
                 DESTINATION "${_tsk_lcm_out}/c/lcmtypes" ${_tsk_lcm_files})
  lcm_wrap_types(CPP_HEADERS _tsk_lcm_cpp_headers DESTINATION "${_tsk_lcm_out}/cpp" ${_tsk_lcm_files})

  add_library(teleskill_lcmtypes_c STATIC ${_tsk_lcm_c_sources})
  set_target_properties(teleskill_lcmtypes_c PROPERTIES POSITION_INDEPENDENT_CODE ON OUTPUT_NAME teleskill_lcmtypes)
  target_include_directories(teleskill_lcmtypes_c PUBLIC "$<BUILD_INTERFACE:${_tsk_lcm_out}/c>")
  target_link_libraries(teleskill_lcmtypes_c PUBLIC lcm-coretypes)

  add_custom_target(teleskill_lcmtypes_cpp_headers ALL DEPENDS ${_tsk_lcm_cpp_headers})
  add_library(teleskill_lcmtypes_cpp INTERFACE)
  add_dependencies(teleskill_lcmtypes_cpp teleskill_lcmtypes_cpp_headers)
  target_include_directories(teleskill_lcmtypes_cpp INTERFACE "$<BUILD_INTERFACE:${_tsk_lcm_out}/cpp>")
  target_link_libraries(teleskill_lcmtypes_cpp INTERFACE lcm-coretypes)
  add_library(teleskill::lcmtypes_c ALIAS teleskill_lcmtypes_c)
  add_library(teleskill::lcmtypes_cpp ALIAS teleskill_lcmtypes_cpp)

  install(FILES ${_tsk_lcm_c_headers} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/lcmtypes)
  install(FILES ${_tsk_lcm_cpp_headers} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/teleskill)
  install(TARGETS teleskill_lcmtypes_c ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  set(TELESKILL_HAVE_LCMTYPES ON)
  message(STATUS "teleskill: lcm-gen C/C++ types of lcm_types/ (LCM ${LCM_VERSION} from ${lcm_DIR})")
else()
  teleskill_optional_missing("LCM's CMake package (lcmConfig.cmake, with lcm-gen; pip install lcm) not found: the lcm-gen C/C++ types of lcm_types/ are not generated or installed")
endif()
