find_package(GTest REQUIRED)
include(GoogleTest)

# Every tests/cpp/test_*.cpp goes into one GoogleTest executable.
file(GLOB FREEWRIST_TEST_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp")
add_executable(freewrist_tests ${FREEWRIST_TEST_SOURCES})
target_include_directories(freewrist_tests PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
# test_rt_dynamics runs KDL's solvers on the library's private chains; test_rt_plants uses freewrist-rt's plants.
target_link_libraries(freewrist_tests PRIVATE freewrist::freewrist freewrist_rt_plants freewrist_kdl_chains
                                              GTest::gtest_main freewrist_warnings)
# The scenario and gains file tests read the shipped files from the source tree.
target_compile_definitions(freewrist_tests PRIVATE FREEWRIST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(freewrist_tests DISCOVERY_MODE PRE_TEST)

# The real-time runner and its rings (rt/) link core and rt alone: the runner
# needs nothing else. CI runs this executable under ThreadSanitizer (.ci/run).
file(GLOB FREEWRIST_RT_TEST_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/rt/test_*.cpp")
add_executable(freewrist_rt_tests ${FREEWRIST_RT_TEST_SOURCES})
target_link_libraries(freewrist_rt_tests PRIVATE freewrist::core freewrist::rt GTest::gtest_main freewrist_warnings)
gtest_discover_tests(freewrist_rt_tests DISCOVERY_MODE PRE_TEST)

# What each area may include (docs/architecture.md), and a planted leak that the check must refuse.
set(_layers "${CMAKE_CURRENT_SOURCE_DIR}/layers")
add_test(NAME layering COMMAND "${CMAKE_COMMAND}" -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -P "${_layers}/check_layers.cmake")
add_test(NAME layering_detects_a_leak
  COMMAND "${CMAKE_COMMAND}" -DSOURCE_DIR=${_layers}/leak -P "${_layers}/check_layers.cmake")
set_tests_properties(layering_detects_a_leak PROPERTIES PASS_REGULAR_EXPRESSION
  "leaky.hpp \\(estimation\\): #include \"freewrist/sim/sim_backend.hpp\" \\(sim\\): estimation may include base, estimation.*leaky.cpp: #include \"../sim/toml_schema.hpp\": a relative path")

# The allocation-counting tests replace the malloc family, so they live in
# their own executable; not in a sanitizer build, whose malloc is the sanitizer's.
if(NOT FREEWRIST_SANITIZE)
  file(GLOB FREEWRIST_ALLOC_TEST_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/alloc/*.cpp")
  add_executable(freewrist_alloc_tests ${FREEWRIST_ALLOC_TEST_SOURCES})
  target_include_directories(freewrist_alloc_tests PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
  target_link_libraries(freewrist_alloc_tests PRIVATE freewrist::freewrist GTest::gtest_main freewrist_warnings)
  gtest_discover_tests(freewrist_alloc_tests DISCOVERY_MODE PRE_TEST)
endif()

# The library's real-time path again, compiled with EIGEN_RUNTIME_NO_MALLOC
# (nomalloc/); the sanitizer build has its own checks and skips it.
if(NOT FREEWRIST_SANITIZE)
  add_subdirectory(nomalloc)
endif()

# Tests that need real hardware: only when an interface is named at configure
# time (e.g. FREEWRIST_TEST_CAN_INTERFACE=vcan0 cmake ...); otherwise they are
# not part of the suite at all (nothing is skipped).
if(NOT "$ENV{FREEWRIST_TEST_CAN_INTERFACE}" STREQUAL "")
  add_executable(freewrist_hardware_tests hardware/test_socketcan_interface.cpp)
  target_link_libraries(freewrist_hardware_tests PRIVATE freewrist::freewrist GTest::gtest_main freewrist_warnings)
  gtest_discover_tests(freewrist_hardware_tests DISCOVERY_MODE PRE_TEST
    PROPERTIES ENVIRONMENT "FREEWRIST_TEST_CAN_INTERFACE=$ENV{FREEWRIST_TEST_CAN_INTERFACE}")
endif()

# A downstream real-time process: install the package into a scratch prefix,
# then configure, build and run tests/downstream against it with find_package.
if(NOT SKBUILD)
  add_test(NAME downstream_find_package
    COMMAND "${CMAKE_COMMAND}"
      -DFREEWRIST_BINARY_DIR=${PROJECT_BINARY_DIR}
      -DDOWNSTREAM_SOURCE_DIR=${PROJECT_SOURCE_DIR}/tests/downstream
      -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/downstream
      -DCMAKE_GENERATOR=${CMAKE_GENERATOR}
      -P "${PROJECT_SOURCE_DIR}/tests/downstream/run_downstream_test.cmake")
  set_tests_properties(downstream_find_package PROPERTIES TIMEOUT 600)
endif()
