# ctest helper: run freewrist-rt with ARGS ('|'-separated), check its exit
# status (EXPECT_EXIT, '|'-separated, or REQUIRE_RT: 0 when real time was granted, 4 when
# refused) and that its output matches every regex of MATCH ('|'-separated).
string(REPLACE "|" ";" args "${ARGS}")
execute_process(COMMAND "${EXE}" ${args} WORKING_DIRECTORY "${WORK_DIR}"
  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err TIMEOUT 50)
set(all "${out}\n${err}")
message(STATUS "freewrist-rt ${args}\n--- exit ${rc}\n${all}")
if(EXPECT_EXIT STREQUAL "REQUIRE_RT")
  if(all MATCHES "real time: SCHED_FIFO priority [0-9]+, memory locked")
    set(EXPECT_EXIT 0)
  else()
    set(EXPECT_EXIT 4)
    list(APPEND MATCH "real time was required \\(--require-rt\\) and not granted")
  endif()
endif()
# EXPECT_EXIT may list several ('0|7': a tip move that may still be under way at the end).
string(REPLACE "|" ";" expected "${EXPECT_EXIT}")
list(FIND expected "${rc}" found)
if(found EQUAL -1)
  message(FATAL_ERROR "expected exit status ${EXPECT_EXIT}, got ${rc}")
endif()
string(REPLACE "|" ";" patterns "${MATCH}")
string(REPLACE "\n" " " flat "${all}")
foreach(pattern IN LISTS patterns)
  if(NOT flat MATCHES "${pattern}")
    message(FATAL_ERROR "the output does not match: ${pattern}")
  endif()
endforeach()
