#include "freewrist/rt/latency_histogram.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "freewrist/config_error.hpp"

namespace freewrist {

LatencySummary summarize_durations(const Eigen::Ref<const Eigen::VectorXd>& durations_ns) {
  LatencySummary summary;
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
  summary.count = static_cast<std::uint64_t>(n);
  summary.min_ns = sorted.front();
  summary.p50_ns = quantile(0.5);
  summary.p99_ns = quantile(0.99);
  summary.p999_ns = quantile(0.999);
  summary.max_ns = sorted.back();
  summary.mean_ns = durations_ns.mean();
  return summary;
}

LatencyHistogram::LatencyHistogram(std::int64_t range_ns, std::int64_t bin_ns) : bin_ns_(bin_ns) {
  if (!(bin_ns > 0) || !(range_ns >= bin_ns))
    throw ConfigError("LatencyHistogram: need bin_ns > 0 and range_ns >= bin_ns (got " + std::to_string(range_ns) +
                      ", " + std::to_string(bin_ns) + ")");
  bins_.assign(static_cast<std::size_t>((range_ns + bin_ns - 1) / bin_ns), 0);
}

void LatencyHistogram::add(std::int64_t ns) noexcept {
  const std::int64_t clamped = ns < 0 ? 0 : ns;
  const std::size_t bin = std::min(static_cast<std::size_t>(clamped / bin_ns_), bins_.size() - 1);
  ++bins_[bin];
  if (count_ == 0) {
    min_ = max_ = ns;
  } else {
    min_ = std::min(min_, ns);
    max_ = std::max(max_, ns);
  }
  ++count_;
  sum_ += static_cast<long double>(ns);
}

void LatencyHistogram::clear() noexcept {
  std::fill(bins_.begin(), bins_.end(), 0);
  count_ = 0;
  min_ = max_ = 0;
  sum_ = 0.0L;
}

double LatencyHistogram::quantile(double p) const noexcept {
  if (count_ == 0) return 0.0;
  p = std::min(1.0, std::max(0.0, p));
  // The smallest bin whose cumulative count reaches ceil(p N) (at least 1).
  const auto rank = std::max<std::uint64_t>(1, static_cast<std::uint64_t>(std::ceil(p * static_cast<double>(count_))));
  std::uint64_t cumulative = 0;
  for (std::size_t i = 0; i < bins_.size(); ++i) {
    cumulative += bins_[i];
    if (cumulative >= rank) {
      const double centre = (static_cast<double>(i) + 0.5) * static_cast<double>(bin_ns_);
      return std::min(static_cast<double>(max_), std::max(static_cast<double>(min_), centre));
    }
  }
  return static_cast<double>(max_);
}

LatencySummary LatencyHistogram::summary() const noexcept {
  LatencySummary s;
  s.count = count_;
  if (count_ == 0) return s;
  s.min_ns = static_cast<double>(min_);
  s.max_ns = static_cast<double>(max_);
  s.mean_ns = static_cast<double>(sum_ / static_cast<long double>(count_));
  s.p50_ns = quantile(0.5);
  s.p99_ns = quantile(0.99);
  s.p999_ns = quantile(0.999);
  return s;
}

}  // namespace freewrist
