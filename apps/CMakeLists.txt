# Executables that link the library the way a robot's real-time process does.
#
# freewrist-rt (docs/rt.md): the supervisor, controller and estimator on a
# backend at 1 kHz. A robot's own real-time process links the layers it uses
# (docs/architecture.md), e.g.
#   find_package(freewrist REQUIRED)
#   target_link_libraries(my_rt_process PRIVATE freewrist::core freewrist::cia402 freewrist::rt freewrist::config)
# freewrist-rt also runs the simulated plants, so it links freewrist::freewrist.
#
# The plant factory (freewrist_rt/plant.hpp) is a library of its own: the
# Python run_rt_session (bindings/rt_runner.cpp) and the C++ tests use it too.
add_library(freewrist_rt_plants STATIC freewrist_rt/plant.cpp)
target_include_directories(freewrist_rt_plants PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/freewrist_rt")
target_link_libraries(freewrist_rt_plants PUBLIC freewrist::rt freewrist::sim freewrist::cia402 PRIVATE freewrist_warnings)

if(NOT FREEWRIST_BUILD_RT OR SKBUILD)
  return()
endif()
find_package(Threads REQUIRED)
find_package(CLI11 CONFIG REQUIRED)          # the command line (Debian libcli11-dev)
find_package(nlohmann_json 3 CONFIG REQUIRED)  # --json (Debian nlohmann-json3-dev)
add_executable(freewrist-rt freewrist_rt/main.cpp)
target_link_libraries(freewrist-rt PRIVATE freewrist_rt_plants freewrist::freewrist Threads::Threads freewrist_warnings
  CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(freewrist-rt PRIVATE FREEWRIST_VERSION="${PROJECT_VERSION}")
# Built-in scenarios: from the source tree when run from the build tree; an
# installed freewrist-rt finds them in <prefix>/share/freewrist/scenarios.
target_compile_definitions(freewrist-rt PRIVATE
  FREEWRIST_SOURCE_SCENARIO_DIR="${PROJECT_SOURCE_DIR}/python/freewrist/scenarios/data")

install(TARGETS freewrist-rt RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY "${PROJECT_SOURCE_DIR}/python/freewrist/scenarios/data/"
  DESTINATION ${CMAKE_INSTALL_DATADIR}/freewrist/scenarios FILES_MATCHING PATTERN "*.toml")
install(FILES "${PROJECT_SOURCE_DIR}/config/controller.toml" "${PROJECT_SOURCE_DIR}/config/vm_gains.toml"
  DESTINATION ${CMAKE_INSTALL_DATADIR}/freewrist)

# The executable's own tests (ctest): short sessions on the simulated
# backends, the failures it must report clearly. No test asserts a timing:
# the sessions use gains whose watchdog tolerates these shared machines.
if(FREEWRIST_BUILD_TESTS)
  set(_rt_dir "${CMAKE_CURRENT_BINARY_DIR}/rt-tests")
  file(MAKE_DIRECTORY "${_rt_dir}")
  file(WRITE "${_rt_dir}/tolerant_gains.toml"
    "# Test gains: a watchdog that tolerates a stalled shared VM (the timings are reported, never asserted).\n"
    "[watchdog]\nmax_tick_interval_periods = 200.0\nmax_consecutive_overruns = 100000\n")
  file(WRITE "${_rt_dir}/bad_gains.toml" "[impedance]\nstiffness_n_m = 300.0\nstifness = 1.0\n")
  set(_check "${CMAKE_CURRENT_SOURCE_DIR}/freewrist_rt/check_run.cmake")
  set(_summary "period +p50 .* p99 .* p99.9 .* max .*wake-up latency .*tick compute .*overruns: [0-9]+ deadline misses"
               ".*log: [0-9]+ records written, [0-9]+ dropped.*[0-9]+ fallback events")
  function(freewrist_rt_test name expect_exit)
    cmake_parse_arguments(T "" "" "ARGS;MATCH" ${ARGN})
    string(REPLACE ";" "|" _args "${T_ARGS}")
    string(REPLACE ";" "|" _match "${T_MATCH}")
    add_test(NAME ${name} COMMAND "${CMAKE_COMMAND}" "-DEXE=$<TARGET_FILE:freewrist-rt>" "-DARGS=${_args}"
      "-DEXPECT_EXIT=${expect_exit}" "-DMATCH=${_match}" "-DWORK_DIR=${_rt_dir}" -P "${_check}")
    set_tests_properties(${name} PROPERTIES TIMEOUT 60)
  endfunction()
  freewrist_rt_test(freewrist_rt_help 0 ARGS --help MATCH "Usage: freewrist-rt" "--duration" "--json" "exit status: 0 ran")
  # 0, or 7 when the tip move (at 1.4 s, timeout 10 s) is still under way at 2 s: either is said.
  freewrist_rt_test(freewrist_rt_sim_demo "0|7"
    ARGS --duration 2 --scenario vagina --gains "${_rt_dir}/tolerant_gains.toml" --tip-move 0,1,0
         --log "${_rt_dir}/sim_demo.csv"
    MATCH "mode FREE" "script: FREE: the hand moves the probe 10 mm sideways and back \\(accepted\\)" "mode LOCKED" "script: open-loop tip move"
          "${_summary}" "end: mode [A-Z]+, fault none" "tip move: started at 1.400 s, [eC][nU][dT]")
  freewrist_rt_test(freewrist_rt_cia402_sim 0
    ARGS --backend cia402-sim --duration 1.5 --scenario foam_phantom --gains "${_rt_dir}/tolerant_gains.toml"
         --log "${_rt_dir}/cia402_sim.csv" --log-rate 1000
    MATCH "on cia402-sim in foam_phantom" "${_summary}" "end: mode [A-Z]+, fault none")
  freewrist_rt_test(freewrist_rt_socketcan_fails_clearly 2
    ARGS --backend cia402:freewrist-no-such-can0 --duration 1
    MATCH "freewrist-no-such-can0")
  freewrist_rt_test(freewrist_rt_bad_gains_name_the_field 2
    ARGS --gains "${_rt_dir}/bad_gains.toml"
    MATCH "bad_gains.toml: impedance.stifness: unknown key")
  freewrist_rt_test(freewrist_rt_unknown_scenario 2
    ARGS --scenario uterus MATCH "no built-in scenario 'uterus' \\(available: foam_phantom")
  freewrist_rt_test(freewrist_rt_unknown_option 2 ARGS --frobnicate MATCH "unknown option '--frobnicate'")
  # The command line (CLI11): --version, --opt=value, and every option's refusals at the parser.
  freewrist_rt_test(freewrist_rt_version 0 ARGS --version MATCH "freewrist-rt ${PROJECT_VERSION}")
  freewrist_rt_test(freewrist_rt_equals_syntax 0
    ARGS --duration=0.3 --script=hold --gains=${_rt_dir}/tolerant_gains.toml --estimator=rls --J0=-0.2,1,-0.2
         --log=${_rt_dir}/equals.csv --log-rate=50 --ring=1024 --no-rt --quiet --json=${_rt_dir}/equals.json
    MATCH "estimator rls, script hold, log .*equals.csv" "log: [0-9]+ records written" "end: mode [A-Z]+, fault none")
  foreach(_case
      "duration_zero|--duration|0|--duration"
      "duration_inf|--duration|inf|--duration"
      "duration_text|--duration|ten|--duration"
      "script_unknown|--script|dance|--script"
      "tip_move_two|--tip-move|1,2|--tip-move"
      "tip_move_nan|--tip-move|0,nan,0|--tip-move"
      "estimator_unknown|--estimator|guess|--estimator"
      "J0_four|--J0|1,2,3,4|--J0"
      "log_rate_tiny|--log-rate|1e-300|--log-rate"
      "log_rate_above_tick|--log-rate|5000|--log-rate"
      "ring_huge|--ring|1099511627776|--ring"
      "ring_overflow|--ring|9223372036854775808|--ring"
      "ring_float|--ring|1e300|--ring"
      "ring_not_pow2|--ring|1000|--ring"
      "priority_high|--priority|100|--priority"
      "cpu_overflow|--cpu|10000000000|--cpu"
      "cpu_negative|--cpu|-1|--cpu")
    string(REPLACE "|" ";" _parts "${_case}")
    list(GET _parts 0 _name)
    list(GET _parts 1 _option)
    list(GET _parts 2 _value)
    list(GET _parts 3 _match)
    freewrist_rt_test(freewrist_rt_refuses_${_name} 2 ARGS ${_option} ${_value} --duration 0.1 MATCH "${_match}")
  endforeach()
  freewrist_rt_test(freewrist_rt_require_rt_and_no_rt 2 ARGS --require-rt --no-rt MATCH "--require-rt|--no-rt")
  freewrist_rt_test(freewrist_rt_cia402_config_dev_zero 2 ARGS --duration 0.05 --cia402-config /dev/zero
    MATCH "/dev/zero: not a regular file")
  # The gains file is read bounded like the CiA 402 one: a directory is not "all defaults".
  freewrist_rt_test(freewrist_rt_gains_directory 2 ARGS --duration 0.05 --gains "${PROJECT_SOURCE_DIR}/config"
    MATCH "config: \\(file\\): is a directory, not a gains file")
  freewrist_rt_test(freewrist_rt_gains_dev_zero 2 ARGS --duration 0.05 --gains /dev/zero
    MATCH "/dev/zero: \\(file\\): not a regular file")
  freewrist_rt_test(freewrist_rt_log_dev_full 6
    ARGS --duration 0.05 --script hold --gains "${_rt_dir}/tolerant_gains.toml" --log /dev/full MATCH "/dev/full")
  freewrist_rt_test(freewrist_rt_json_unwritable 2 ARGS --duration 0.05 --json /nonexistent-dir/x.json MATCH "--json")
  # --require-rt: exit 0 when SCHED_FIFO and mlockall are granted, else exit 4 saying so.
  freewrist_rt_test(freewrist_rt_require_rt REQUIRE_RT
    ARGS --require-rt --duration 0.3 --script hold --gains "${_rt_dir}/tolerant_gains.toml" MATCH "real time: ")
endif()
