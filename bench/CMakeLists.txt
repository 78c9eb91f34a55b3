# Every bench/bench_*.cpp is one Google Benchmark executable; scripts/bench.sh
# runs them all through bench/report.py, which prints one table.
find_package(benchmark REQUIRED)
file(GLOB FREEWRIST_BENCH_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp")
foreach(source IN LISTS FREEWRIST_BENCH_SOURCES)
  get_filename_component(name "${source}" NAME_WE)
  add_executable(${name} "${source}")
  target_link_libraries(${name} PRIVATE freewrist::freewrist benchmark::benchmark freewrist_warnings)
  # bench_rt times KDL's own solvers on the library's private chains.
  target_link_libraries(${name} PRIVATE freewrist_kdl_chains)
  target_compile_definitions(${name} PRIVATE
    FREEWRIST_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/python/freewrist/scenarios/data")
endforeach()

# The Pinocchio comparator in C++ (dev/bench only): header-only, from the cmeel
# prefix of the `pin` wheel of the virtual environment (site-packages/cmeel.prefix),
# which scripts/bench.sh passes when pin is installed. Off otherwise.
set(FREEWRIST_PINOCCHIO_PREFIX "" CACHE PATH "cmeel prefix of the pin wheel: builds bench_pinocchio")
if(FREEWRIST_PINOCCHIO_PREFIX AND NOT EXISTS "${FREEWRIST_PINOCCHIO_PREFIX}/include/pinocchio/multibody.hpp")
  message(WARNING "FREEWRIST_PINOCCHIO_PREFIX=${FREEWRIST_PINOCCHIO_PREFIX}: no include/pinocchio/multibody.hpp "
    "there (was the virtual environment rebuilt?): bench_pinocchio is not built")
elseif(FREEWRIST_PINOCCHIO_PREFIX)
  add_executable(bench_pinocchio pinocchio/bench_pinocchio.cpp)
  target_include_directories(bench_pinocchio SYSTEM PRIVATE "${FREEWRIST_PINOCCHIO_PREFIX}/include")
  # What pinocchio::pinocchio_headers would define (its CMake config wants the whole cmeel tree).
  target_compile_definitions(bench_pinocchio PRIVATE BOOST_MPL_LIMIT_LIST_SIZE=30 BOOST_MPL_LIMIT_VECTOR_SIZE=30
                                                     BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS BOOST_FUSION_INVOKE_MAX_ARITY=12)
  target_link_libraries(bench_pinocchio PRIVATE freewrist::freewrist benchmark::benchmark freewrist_warnings)
endif()
