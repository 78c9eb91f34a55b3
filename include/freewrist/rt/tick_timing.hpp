// Wall-clock cost of the control tick, measured in C++ (no binding overhead
// in the figures). For benchmarks and the runner's reports; never for tests
// that assert on time (the machines are shared and noisy).
#pragma once

#include <Eigen/Core>

#include "freewrist/control/supervisor.hpp"

namespace freewrist {

struct TimingSummary {
  double median_ns = 0.0;
  double p99_ns = 0.0;
  double p999_ns = 0.0;
  double max_ns = 0.0;
  double mean_ns = 0.0;
};

/// Runs durations_ns.size() ticks at t0 + k dt (k = 1, 2, ...) and stores the
/// steady_clock duration of each tick in nanoseconds.
void time_ticks(Supervisor& supervisor, double t0_s, double dt_s, Eigen::Ref<Eigen::VectorXd> durations_ns) noexcept;

/// Order statistics of a set of durations (copies and sorts: not for the loop).
TimingSummary summarize_durations(const Eigen::Ref<const Eigen::VectorXd>& durations_ns);

}  // namespace freewrist
