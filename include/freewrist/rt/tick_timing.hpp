// Wall-clock cost of the control tick, measured in C++ (no binding overhead
// in the figures), summarised by summarize_durations (rt/latency_histogram.hpp).
// For benchmarks; never for tests that assert on time (the machines are
// shared and noisy).
#pragma once

#include <Eigen/Core>

#include "freewrist/control/supervisor.hpp"

namespace freewrist {

/// Runs durations_ns.size() ticks at t0 + k dt (k = 1, 2, ...) and stores the
/// steady_clock duration of each tick in nanoseconds.
void time_ticks(Supervisor& supervisor, double t0_s, double dt_s, Eigen::Ref<Eigen::VectorXd> durations_ns) noexcept;

}  // namespace freewrist
