# The second proof that the real-time path does not allocate (the first is
# tests/cpp/alloc, which counts every malloc): Eigen's own check. Sources of
# the tick's and the estimators' code are compiled again into a static
# library with EIGEN_RUNTIME_NO_MALLOC, and with assertions on (the check is
# an eigen_assert, compiled out under NDEBUG); the test executable runs the
# tick in every mode and every estimator update between
# Eigen::internal::set_is_malloc_allowed(false) and (true): an Eigen heap
# allocation there aborts the test.
get_target_property(_freewrist_sources freewrist SOURCES)
set(_sources "")
foreach(_source IN LISTS _freewrist_sources)
  # Not needed by the tick and the estimators: the CiA 402 stack, the runner, the file loaders.
  if(NOT _source MATCHES "/hal/cia402/|/rt/|scenario_file|toml_schema")
    list(APPEND _sources "${_source}")
  endif()
endforeach()
add_library(freewrist_nomalloc STATIC ${_sources})
target_include_directories(freewrist_nomalloc PUBLIC "${PROJECT_SOURCE_DIR}/include")
target_link_libraries(freewrist_nomalloc PUBLIC Eigen3::Eigen freewrist::orocos_kdl PRIVATE freewrist_warnings)
target_compile_definitions(freewrist_nomalloc PUBLIC EIGEN_RUNTIME_NO_MALLOC)
target_compile_options(freewrist_nomalloc PUBLIC -UNDEBUG)

add_executable(freewrist_nomalloc_tests test_eigen_no_malloc.cpp)
target_link_libraries(freewrist_nomalloc_tests PRIVATE freewrist_nomalloc GTest::gtest_main freewrist_warnings)
gtest_discover_tests(freewrist_nomalloc_tests DISCOVERY_MODE PRE_TEST)
