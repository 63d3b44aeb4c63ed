# Haptic leader: the teleskill HD device SIMULATOR (libHD_teleskill_sim.so, same C entry points
# and enum values as OpenHaptics' HD API; no SDK needed) and the Touch driver. The driver is
# built against the real OpenHaptics SDK when found (OPENHAPTICS_ROOT or /usr), else against
# the simulator so CI exercises the same driver code.
add_library(HD_teleskill_sim SHARED hd_teleskill_sim.c)
find_package(Threads REQUIRED)
target_link_libraries(HD_teleskill_sim PRIVATE Threads::Threads m)
target_include_directories(HD_teleskill_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

find_path(OPENHAPTICS_INCLUDE_DIR HD/hd.h HINTS $ENV{OPENHAPTICS_ROOT}/include)
find_library(OPENHAPTICS_HD_LIBRARY HD HINTS $ENV{OPENHAPTICS_ROOT}/lib)
if(OPENHAPTICS_INCLUDE_DIR AND OPENHAPTICS_HD_LIBRARY AND NOT OPENHAPTICS_HD_LIBRARY MATCHES "teleskill_sim")
  message(STATUS "teleskill: OpenHaptics found, building the Touch driver against it")
  add_library(teleskill_touch SHARED teleskill_touch.c)
  target_compile_definitions(teleskill_touch PRIVATE TELESKILL_HAVE_OPENHAPTICS=1)
  target_include_directories(teleskill_touch PRIVATE ${OPENHAPTICS_INCLUDE_DIR} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(teleskill_touch PRIVATE ${OPENHAPTICS_HD_LIBRARY} Threads::Threads m)
endif()

# the driver on the simulator, tested in ctest
add_library(teleskill_touch_sim SHARED teleskill_touch.c)
target_link_libraries(teleskill_touch_sim PUBLIC HD_teleskill_sim PRIVATE Threads::Threads m)
if(TELESKILL_BUILD_TESTS)
  add_executable(test_touch_sim test_touch_sim.c)
  target_link_libraries(test_touch_sim PRIVATE teleskill_touch_sim HD_teleskill_sim m)
  add_test(NAME haptics_touch_on_simulator COMMAND test_touch_sim)
  add_executable(test_hd_sim_threads test_hd_sim_threads.c)
  target_link_libraries(test_hd_sim_threads PRIVATE HD_teleskill_sim Threads::Threads m)
  add_test(NAME haptics_simulator_lock_free_hand_off COMMAND test_hd_sim_threads)
endif()
