# The Python extension freewrist._core: one module, one file per area.
find_package(Python 3.8 REQUIRED COMPONENTS Interpreter Development.Module)
if(NOT pybind11_DIR)
  # Debian's pybind11 2.10 segfaults with NumPy 2 (docs/build.md): use PyPI's.
  execute_process(COMMAND "${Python_EXECUTABLE}" -m pybind11 --cmakedir
    OUTPUT_VARIABLE _freewrist_pybind11_dir OUTPUT_STRIP_TRAILING_WHITESPACE
    RESULT_VARIABLE _freewrist_pybind11_rc ERROR_QUIET)
  if(_freewrist_pybind11_rc EQUAL 0)
    set(pybind11_DIR "${_freewrist_pybind11_dir}")
  endif()
endif()
find_package(pybind11 2.12 CONFIG REQUIRED)

pybind11_add_module(_core
  module.cpp
  common.cpp
  model.cpp
  kinematics.cpp
  hal.cpp
  control.cpp
  sim.cpp
  rt.cpp
  estimation.cpp
  tissue.cpp
  cia402.cpp
  config.cpp
  rt_runner.cpp)
target_link_libraries(_core PRIVATE freewrist::freewrist freewrist_rt_plants freewrist_warnings)
target_compile_definitions(_core PRIVATE FREEWRIST_VERSION="${PROJECT_VERSION}")

if(SKBUILD)
  install(TARGETS _core LIBRARY DESTINATION .)
endif()
