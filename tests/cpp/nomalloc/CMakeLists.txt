# The second proof that the real-time path does not allocate (the first is
# tests/cpp/alloc, which counts every malloc): Eigen's own check. The sources
# of every layer (FREEWRIST_LAYERS) are compiled again into a static
# library with EIGEN_RUNTIME_NO_MALLOC, and with assertions on (the check is
# an eigen_assert, compiled out under NDEBUG); the test executable runs the
# tick in every mode and every estimator update between
# Eigen::internal::set_is_malloc_allowed(false) and (true): an Eigen heap
# allocation there aborts the test.
# The library's layers are compiled again whole (no selection of files):
# the test drives the tick through the simulated arm and the CiA 402 stack.
set(_sources "")
foreach(layer IN LISTS FREEWRIST_LAYERS)
  get_target_property(_layer_sources freewrist_${layer} SOURCES)
  list(APPEND _sources ${_layer_sources})
endforeach()
add_library(freewrist_nomalloc STATIC ${_sources})
target_include_directories(freewrist_nomalloc PUBLIC "${PROJECT_SOURCE_DIR}/include")
target_link_libraries(freewrist_nomalloc PUBLIC Eigen3::Eigen
  PRIVATE freewrist_kdl_chains freewrist_toml_reader Threads::Threads freewrist_warnings)
target_compile_definitions(freewrist_nomalloc PUBLIC EIGEN_RUNTIME_NO_MALLOC)
target_compile_options(freewrist_nomalloc PUBLIC -UNDEBUG)

add_executable(freewrist_nomalloc_tests test_eigen_no_malloc.cpp)
target_link_libraries(freewrist_nomalloc_tests PRIVATE freewrist_nomalloc GTest::gtest_main freewrist_warnings)
gtest_discover_tests(freewrist_nomalloc_tests DISCOVERY_MODE PRE_TEST)
