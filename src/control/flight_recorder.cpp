#include "freewrist/control/flight_recorder.hpp"

#include <utility>

#include "freewrist/config_error.hpp"

namespace freewrist {

FlightRecorder::FlightRecorder(std::size_t capacity) {
  if (capacity == 0) throw ConfigError("FlightRecorder.capacity: must be >= 1");
  ring_.resize(capacity);
  dump_.resize(capacity);
}

void FlightRecorder::push(const TickRecord& record) noexcept {
  ring_[next_] = record;
  next_ = (next_ + 1) % ring_.size();
  ++count_;
}

const TickRecord& FlightRecorder::at(std::size_t i) const noexcept {
  const std::size_t n = size();
  const std::size_t oldest = count_ < ring_.size() ? 0 : next_;
  return ring_[(oldest + (i < n ? i : n - 1)) % ring_.size()];
}

void FlightRecorder::freeze() noexcept {
  if (dump_size_ > 0) return;
  // O(1) whatever the capacity: the ring's buffer becomes the dump (no copy
  // in the faulting tick) and the live ring goes on, empty, in the other one.
  dump_oldest_ = count_ < ring_.size() ? 0 : next_;
  dump_size_ = size();
  std::swap(ring_, dump_);
  next_ = 0;
  count_ = 0;
}

const TickRecord& FlightRecorder::dump_at(std::size_t i) const noexcept {
  return dump_[(dump_oldest_ + (i < dump_size_ ? i : dump_size_ - 1)) % dump_.size()];
}

TickRecords FlightRecorder::columns(bool dump) const {
  const std::size_t n = dump ? dump_size_ : size();
  TickRecords out;
  out.resize(static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i) out.store(static_cast<Eigen::Index>(i), dump ? dump_at(i) : at(i));
  return out;
}

}  // namespace freewrist
