// What the runner's tests (tests/cpp/rt) and the plants' tests
// (tests/cpp/test_rt_plants.cpp) both set up: a watchdog that a shared test
// machine does not trip, a quiet non-real-time run, per-process scratch files.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <string>

#include "freewrist/control/controller_config.hpp"
#include "freewrist/rt/rt_runner.hpp"

namespace freewrist::rt_test {

inline ControllerConfig tolerant() {
  ControllerConfig c;
  c.watchdog.max_tick_interval_periods = 500.0;
  c.watchdog.max_consecutive_overruns = 1000000;
  return c;
}

inline RtRunnerOptions quiet(double duration_s) {
  RtRunnerOptions o;
  o.duration_s = duration_s;
  o.realtime.enabled = false;
  o.console = nullptr;
  return o;
}

/// A file of this process alone (other test runs may share /tmp at the same time).
inline std::string temp_path(const std::string& name) {
  return (::testing::TempDir().empty() ? std::string("/tmp/") : ::testing::TempDir()) + std::to_string(::getpid()) +
         "_" + name;
}

inline int count_columns(const std::string& line) {
  int n = 1;
  for (char c : line) n += c == ',';
  return n;
}

}  // namespace freewrist::rt_test
