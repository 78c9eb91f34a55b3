# ctest script: install freewrist, build two downstream projects against it
# and run them: one linking freewrist::freewrist (the simulated arm), one
# linking freewrist::core alone, whose executable must hold no tissue, TOML,
# CAN or runner code (the layers link only downward: docs/architecture.md).
cmake_minimum_required(VERSION 3.16)
file(REMOVE_RECURSE "${WORK_DIR}")
set(prefix "${WORK_DIR}/prefix")

function(run_step)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "step failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  set(step_output "${out}" PARENT_SCOPE)
endfunction()

run_step("${CMAKE_COMMAND}" --install "${FREEWRIST_BINARY_DIR}" --prefix "${prefix}")
if(NOT EXISTS "${prefix}/lib/cmake/freewrist/freewristConfig.cmake" AND
   NOT EXISTS "${prefix}/lib/x86_64-linux-gnu/cmake/freewrist/freewristConfig.cmake")
  file(GLOB_RECURSE found "${prefix}/*freewristConfig.cmake")
  if(NOT found)
    message(FATAL_ERROR "no freewristConfig.cmake was installed under ${prefix}")
  endif()
endif()
function(build_and_run source build exe success)
  run_step("${CMAKE_COMMAND}" -S "${source}" -B "${build}" -G "${CMAKE_GENERATOR}"
           "-DCMAKE_PREFIX_PATH=${prefix}" -DCMAKE_BUILD_TYPE=Release)
  run_step("${CMAKE_COMMAND}" --build "${build}")
  run_step("${build}/${exe}")
  if(NOT step_output MATCHES "${success}")
    message(FATAL_ERROR "${exe} did not report success:\n${step_output}")
  endif()
  message(STATUS "${step_output}")
endfunction()

# The library's code of the layers above core, by symbol (demangled).
set(above_core "freewrist::(Tissue|RingElement|PointContactElement|Scenario|load_scenario|SimBackend|SimSession|"
               "Cia40[26]|Can(Frame|Transport)|SocketCan|InProcessCan|SimulatedC|LogWriter|run_session|SpscRing|"
               "LatencyHistogram|load_controller_config|toml_schema)|cpptoml|toml::")
string(REPLACE ";" "" above_core "${above_core}")
function(symbols_above_core exe out)
  execute_process(COMMAND nm -C "${exe}" RESULT_VARIABLE rc OUTPUT_VARIABLE symbols ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "nm -C ${exe} failed (${rc}): ${err}")
  endif()
  string(REGEX MATCHALL "[^\n]*(${above_core})[^\n]*" found "${symbols}")
  set(${out} "${found}" PARENT_SCOPE)
endfunction()

build_and_run("${DOWNSTREAM_SOURCE_DIR}" "${WORK_DIR}/build" downstream_rt_process "downstream OK")
symbols_above_core("${WORK_DIR}/build/downstream_rt_process" found)
if(NOT found)  # the check below must be able to see these symbols
  message(FATAL_ERROR "nm found none of the simulator's symbols in downstream_rt_process: the core-only check would be blind")
endif()

build_and_run("${DOWNSTREAM_SOURCE_DIR}/core_only" "${WORK_DIR}/build-core" downstream_core_process "core-only OK")
symbols_above_core("${WORK_DIR}/build-core/downstream_core_process" found)
if(found)
  string(REPLACE ";" "\n  " found "${found}")
  message(FATAL_ERROR "a consumer of freewrist::core alone holds code of the layers above it:\n  ${found}")
endif()
message(STATUS "freewrist::core alone: no tissue, TOML, CAN or runner code in downstream_core_process")
