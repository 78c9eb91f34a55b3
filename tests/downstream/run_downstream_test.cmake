# ctest script: install freewrist, build a downstream project against it, run it.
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
run_step("${CMAKE_COMMAND}" -S "${DOWNSTREAM_SOURCE_DIR}" -B "${WORK_DIR}/build" -G "${CMAKE_GENERATOR}"
         "-DCMAKE_PREFIX_PATH=${prefix}" -DCMAKE_BUILD_TYPE=Release)
run_step("${CMAKE_COMMAND}" --build "${WORK_DIR}/build")
run_step("${WORK_DIR}/build/downstream_rt_process")
if(NOT step_output MATCHES "downstream OK")
  message(FATAL_ERROR "the downstream program did not report success:\n${step_output}")
endif()
message(STATUS "${step_output}")
