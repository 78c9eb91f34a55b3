#include "freewrist/rt/tick_timing.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

namespace freewrist {

void time_ticks(Supervisor& supervisor, double t0_s, double dt_s, Eigen::Ref<Eigen::VectorXd> durations_ns) noexcept {
  using Clock = std::chrono::steady_clock;
  for (Eigen::Index k = 0; k < durations_ns.size(); ++k) {
    const double t = t0_s + static_cast<double>(k + 1) * dt_s;
    const Clock::time_point start = Clock::now();
    supervisor.tick(t);
    const Clock::time_point stop = Clock::now();
    durations_ns(k) = static_cast<double>(std::chrono::duration_cast<std::chrono::nanoseconds>(stop - start).count());
  }
}

TimingSummary summarize_durations(const Eigen::Ref<const Eigen::VectorXd>& durations_ns) {
  TimingSummary summary;
  const Eigen::Index n = durations_ns.size();
  if (n == 0) return summary;
  std::vector<double> sorted(durations_ns.data(), durations_ns.data() + n);
  std::sort(sorted.begin(), sorted.end());
  const auto quantile = [&](double p) {
    const double index = p * static_cast<double>(n - 1);
    const std::size_t lo = static_cast<std::size_t>(std::floor(index));
    const std::size_t hi = std::min<std::size_t>(lo + 1, static_cast<std::size_t>(n - 1));
    return sorted[lo] + (index - static_cast<double>(lo)) * (sorted[hi] - sorted[lo]);
  };
  summary.median_ns = quantile(0.5);
  summary.p99_ns = quantile(0.99);
  summary.p999_ns = quantile(0.999);
  summary.max_ns = sorted.back();
  summary.mean_ns = durations_ns.mean();
  return summary;
}

}  // namespace freewrist
