# SpaceMouse leader over libspnav (Debian libspnav-dev; the spacenavd daemon at run time).
# Built when libspnav is found. The end-to-end test with the real spacenavd fed by an emulated
# serial Magellan is tests/python/test_teleop_spacemouse.py.
find_path(SPNAV_INCLUDE_DIR spnav.h)
find_library(SPNAV_LIBRARY spnav)
if(SPNAV_INCLUDE_DIR AND SPNAV_LIBRARY)
  add_library(teleskill_spacemouse SHARED teleskill_spacemouse.c)
  target_include_directories(teleskill_spacemouse PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} PRIVATE ${SPNAV_INCLUDE_DIR})
  target_link_libraries(teleskill_spacemouse PRIVATE ${SPNAV_LIBRARY} m)
  add_executable(spacemouse_probe spacemouse_probe.c)
  target_link_libraries(spacemouse_probe PRIVATE teleskill_spacemouse)
  if(TELESKILL_BUILD_TESTS)
    add_executable(test_spacemouse_filter test_spacemouse_filter.c)
    target_link_libraries(test_spacemouse_filter PRIVATE teleskill_spacemouse m)
    add_test(NAME spacemouse_filter COMMAND test_spacemouse_filter)
  endif()
else()
  message(STATUS "teleskill: libspnav not found, SpaceMouse leader not built")
endif()
