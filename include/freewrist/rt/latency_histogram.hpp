// Order statistics of durations: LatencySummary, the one summary of the
// library's timings, filled two ways:
//   - inside a real-time loop, without storing the durations, by
//     LatencyHistogram: fixed-width bins allocated once, add() is O(1),
//     allocation-free and never throws. Quantiles are exact to one bin (1 us
//     by default); the minimum, maximum and mean are exact. Durations beyond
//     the last bin are counted in it (their maximum is still exact);
//   - from stored durations (benchmarks: time_ticks in rt/tick_timing.hpp),
//     exactly, by summarize_durations().
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace freewrist {

struct LatencySummary {
  std::uint64_t count = 0;
  double min_ns = 0.0, p50_ns = 0.0, p99_ns = 0.0, p999_ns = 0.0, max_ns = 0.0, mean_ns = 0.0;
};

/// The summary of stored durations (ns): exact order statistics, a quantile
/// interpolated linearly between the two nearest (as numpy.percentile).
/// Copies and sorts: not for the loop. All zero for no duration.
LatencySummary summarize_durations(const Eigen::Ref<const Eigen::VectorXd>& durations_ns);

class LatencyHistogram {
 public:
  /// Bins of bin_ns covering [0, range_ns); ConfigError for non-positive sizes.
  explicit LatencyHistogram(std::int64_t range_ns = 100'000'000, std::int64_t bin_ns = 1'000);

  /// One duration (negative durations count as 0 in the bins; min keeps the sign).
  void add(std::int64_t ns) noexcept;
  void clear() noexcept;

  std::uint64_t count() const noexcept { return count_; }
  /// The p-quantile (0 <= p <= 1): the centre of the bin holding it, clamped to [min, max].
  double quantile(double p) const noexcept;
  LatencySummary summary() const noexcept;

 private:
  std::int64_t bin_ns_;
  std::vector<std::uint64_t> bins_;
  std::uint64_t count_ = 0;
  std::int64_t min_ = 0, max_ = 0;
  long double sum_ = 0.0L;
};

}  // namespace freewrist
