cmake_minimum_required(VERSION 3.16)
project(freewrist VERSION 0.1.0 LANGUAGES CXX
  DESCRIPTION "Control software of a free-wrist comanipulator holding an endocavity ultrasound probe")

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)  # the static library also goes into the Python module
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

if(SKBUILD)
  set(_freewrist_python_default ON)
  set(_freewrist_tests_default OFF)
else()
  set(_freewrist_python_default OFF)
  set(_freewrist_tests_default ${PROJECT_IS_TOP_LEVEL})
endif()
option(FREEWRIST_BUILD_PYTHON "Build the Python extension freewrist._core" ${_freewrist_python_default})
option(FREEWRIST_BUILD_TESTS "Build the C++ tests (GoogleTest, through ctest)" ${_freewrist_tests_default})
option(FREEWRIST_BUILD_BENCHMARKS "Build the C++ benchmarks in bench/" OFF)
option(FREEWRIST_BUILD_RT "Build the real-time runner freewrist-rt" ON)
option(FREEWRIST_WARNINGS_AS_ERRORS "Treat compiler warnings as errors" OFF)
set(FREEWRIST_SANITIZE "" CACHE STRING "Sanitizers for a test build, e.g. address,undefined")

include(GNUInstallDirs)
list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(FreewristDependencies)

# cpptoml (Debian libcpptoml-dev): the header-only TOML parser of the
# scenario and gains files. Private to the config and sim layers: no public
# header includes it, so downstream projects do not need it.
find_path(FREEWRIST_CPPTOML_INCLUDE_DIR cpptoml.h)
if(NOT FREEWRIST_CPPTOML_INCLUDE_DIR)
  message(FATAL_ERROR "cpptoml.h not found: freewrist reads its scenario and gains files with cpptoml. "
    "Install it (Debian: apt-get install libcpptoml-dev; scripts/setup.sh does) or pass "
    "-DFREEWRIST_CPPTOML_INCLUDE_DIR=<folder holding cpptoml.h>.")
endif()

# Sanitizers apply to every target of the tree (set before any target exists:
# a library built without them beside instrumented tests gives false reports).
if(FREEWRIST_SANITIZE)
  string(REPLACE "," ";" _san_list "${FREEWRIST_SANITIZE}")
  foreach(_san IN LISTS _san_list)
    add_compile_options(-fsanitize=${_san})
    add_link_options(-fsanitize=${_san})
  endforeach()
  add_compile_options(-fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fno-sanitize-recover=all)
endif()

add_library(freewrist_warnings INTERFACE)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(freewrist_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor)
  if(FREEWRIST_WARNINGS_AS_ERRORS)
    target_compile_options(freewrist_warnings INTERFACE -Werror)
  endif()
endif()

# ---------------------------------------------------------------- the libraries
# One static library per layer, each linking only downward (docs/architecture.md):
#   freewrist::core    model, kinematics, hal (the backend interface), estimation,
#                      control: all a robot's process needs for the 1 kHz tick
#   freewrist::cia402  the CiA 402 / CANopen backend and its transports
#   freewrist::rt      the real-time runner: loop, SPSC rings, log writer, latency
#   freewrist::config  configuration files: the TOML reader, the gains file
#   freewrist::sim     the simulated arm, tissue, simulated drives and their rig,
#                      simulated sessions, scenario files
#   freewrist::freewrist  all of them
# A layer that includes a header above it fails tests/cpp/layers (ctest
# layering), and fails to link wherever that layer is used alone.
set(FREEWRIST_LAYERS core cia402 rt config sim)
foreach(layer IN LISTS FREEWRIST_LAYERS)
  add_library(freewrist_${layer} STATIC)
  add_library(freewrist::${layer} ALIAS freewrist_${layer})
  set_target_properties(freewrist_${layer} PROPERTIES EXPORT_NAME ${layer})
  target_compile_features(freewrist_${layer} PUBLIC cxx_std_17)
  target_link_libraries(freewrist_${layer} PRIVATE $<BUILD_INTERFACE:freewrist_warnings>)
endforeach()
target_include_directories(freewrist_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# KDL builds the kinematic chains inside core's sources; no public header
# includes it. The chains' private header (src/kinematics/kdl_chains.hpp) is
# also for the tests and benchmarks that run KDL's solvers as the reference.
add_library(freewrist_kdl_chains INTERFACE)
target_include_directories(freewrist_kdl_chains INTERFACE "${CMAKE_CURRENT_SOURCE_DIR}/src/kinematics")
target_link_libraries(freewrist_kdl_chains INTERFACE freewrist::orocos_kdl)
target_link_libraries(freewrist_core PUBLIC Eigen3::Eigen PRIVATE $<BUILD_INTERFACE:freewrist_kdl_chains>
                                     $<INSTALL_INTERFACE:freewrist::orocos_kdl>)
target_link_libraries(freewrist_cia402 PUBLIC freewrist_core)
# The runner starts its loop and writer threads. Build tree only: with glibc
# >= 2.34 the installed library needs no pthread flag.
find_package(Threads REQUIRED)
target_link_libraries(freewrist_rt PUBLIC freewrist_core PRIVATE $<BUILD_INTERFACE:Threads::Threads>)
# The TOML reader (src/config/toml_schema.hpp) is private to config, and used
# by sim's scenario files through this build-tree-only target.
add_library(freewrist_toml_reader INTERFACE)
target_include_directories(freewrist_toml_reader INTERFACE "${CMAKE_CURRENT_SOURCE_DIR}/src/config")
target_include_directories(freewrist_toml_reader SYSTEM INTERFACE "${FREEWRIST_CPPTOML_INCLUDE_DIR}")
target_link_libraries(freewrist_config PUBLIC freewrist_core PRIVATE $<BUILD_INTERFACE:freewrist_toml_reader>)
target_link_libraries(freewrist_sim PUBLIC freewrist_core freewrist_cia402 freewrist_config
                                    PRIVATE $<BUILD_INTERFACE:freewrist_toml_reader>)

add_library(freewrist INTERFACE)
add_library(freewrist::freewrist ALIAS freewrist)
target_link_libraries(freewrist INTERFACE freewrist_core freewrist_cia402 freewrist_rt freewrist_config freewrist_sim)

# One folder per area; each lists its own sources into its layer's target.
foreach(area model kinematics hal control estimation sim rt config)
  add_subdirectory(src/${area})
endforeach()

# ---------------------------------------------------------------- install / export
include(CMakePackageConfigHelpers)
if(NOT SKBUILD)
  install(TARGETS freewrist_core freewrist_cia402 freewrist_rt freewrist_config freewrist_sim freewrist
    EXPORT freewristTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
    INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(DIRECTORY include/freewrist DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  set(_cfgdir ${CMAKE_INSTALL_LIBDIR}/cmake/freewrist)
  install(EXPORT freewristTargets NAMESPACE freewrist:: DESTINATION ${_cfgdir})
  configure_package_config_file(cmake/freewristConfig.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/freewristConfig.cmake INSTALL_DESTINATION ${_cfgdir})
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/freewristConfigVersion.cmake
    COMPATIBILITY SameMinorVersion)
  install(FILES
    ${CMAKE_CURRENT_BINARY_DIR}/freewristConfig.cmake
    ${CMAKE_CURRENT_BINARY_DIR}/freewristConfigVersion.cmake
    cmake/FreewristDependencies.cmake
    DESTINATION ${_cfgdir})
  install(FILES package.xml DESTINATION ${CMAKE_INSTALL_DATADIR}/freewrist)
endif()

# ---------------------------------------------------------------- executables, bindings, tests
if(FREEWRIST_BUILD_TESTS)
  enable_testing()  # before apps/: freewrist-rt registers tests of its own
endif()
# apps/ always: its plant factory is also the one of the Python run_rt_session.
add_subdirectory(apps)
if(FREEWRIST_BUILD_PYTHON)
  add_subdirectory(bindings)
endif()
if(FREEWRIST_BUILD_TESTS)
  add_subdirectory(tests/cpp)
endif()
if(FREEWRIST_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
