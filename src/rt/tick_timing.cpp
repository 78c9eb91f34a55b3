#include "freewrist/rt/tick_timing.hpp"

#include <chrono>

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

}  // namespace freewrist
