# Every bench/bench_*.cpp is one Google Benchmark executable.
find_package(benchmark REQUIRED)
file(GLOB FREEWRIST_BENCH_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp")
foreach(source IN LISTS FREEWRIST_BENCH_SOURCES)
  get_filename_component(name "${source}" NAME_WE)
  add_executable(${name} "${source}")
  target_link_libraries(${name} PRIVATE freewrist::freewrist benchmark::benchmark freewrist_warnings)
endforeach()
